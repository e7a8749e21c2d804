//! A plan is accepted in simulation only if it also ends within the acceptance with the
//! fingers' friction `[sim] robust_mu` lower and higher (`src/suite.rs`). Checked on the
//! primitives by executing the kept plan here, through the library, in copies of the scenario
//! whose object friction is scaled by 1 ∓ robust_mu, and against the loop with the check off
//! (`robust_mu = 0`), which never needs more plans.

use crate::common;

use dexplan::plan::policy::Uniform;
use dexplan::sim::Backend;
use dexplan::suite::{execute_plan, run_scenario};

#[test]
fn an_accepted_plan_ends_within_the_acceptance_at_both_frictions() {
    for name in ["SC", "R"] {
        let scenario = common::scenario(name);
        let path = common::repo(&format!("scenarios/primitives/{name}.toml"));
        let out = run_scenario(&scenario, &path, &Uniform, Backend::Rapier, None).unwrap();
        let plan = out.plan.as_ref().expect("a plan");
        let sim = &scenario.sim;
        let r = sim.robust_mu;
        assert!(r > 0.0);
        let mut once = scenario.clone();
        once.sim.robust_mu = 0.0;
        let plain = run_scenario(&once, &path, &Uniform, Backend::Rapier, None).unwrap();
        assert!(plain.result.plans_executed <= out.result.plans_executed);
        if !out.result.accepted {
            // Every plan was tried and none held at both frictions.
            assert_eq!(
                out.result.plans_executed,
                sim.max_plans.min(out.result.feasible_plans)
            );
            continue;
        }
        for factor in [1.0 - r, 1.0 + r] {
            let mut world = scenario.clone();
            world.problem.task.object.mu *= factor;
            let e = execute_plan(&world, plan, Backend::Rapier, None).unwrap();
            assert!(
                e.error_cm <= sim.accept_cm && e.error_deg <= sim.accept_deg,
                "{name} at {factor}·μ: {:.2} cm {:.2}°",
                e.error_cm,
                e.error_deg
            );
        }
    }
}
