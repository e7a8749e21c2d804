//! Pose-error regression: the primitive suite planned and executed on Rapier must not end
//! farther from its goals than the committed baseline (`reports/baseline_rapier.json`) plus
//! 0.5 cm and 2.5°. Re-bless with the command in the README.

use crate::common;

use dexplan::plan::policy::Uniform;
use dexplan::report::baseline::Baseline;
use dexplan::scenario::Scenario;
use dexplan::scenario::Suite;
use dexplan::sim::Backend;
use dexplan::suite::run_scenario;

#[test]
fn primitive_suite_pose_errors_stay_within_the_baseline() {
    let baseline = Baseline::load(&common::repo("reports/baseline_rapier.json")).unwrap();
    let suite = Suite::load(&common::repo("scenarios/primitives/suite.toml")).unwrap();
    let mut results = Vec::new();
    for path in &suite.scenarios {
        let scenario = Scenario::load(path).unwrap();
        let out = run_scenario(&scenario, path, &Uniform, Backend::Rapier, None).unwrap();
        let [cm, deg] = out.result.sim_error.expect("every primitive is executed");
        println!("{}: simulated {cm:.2} cm, {deg:.2} deg", out.result.task);
        results.push(out.result);
    }
    let bad = baseline.regressions(&results);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}
