//! Prints an execution of a scenario's plan every 0.2 s: object error, each finger's
//! reference error and contact forces. `cargo run --example trace_execution -- SCENARIO`.

use dexplan::plan::mcts::plan;
use dexplan::plan::policy::Uniform;
use dexplan::scenario::Scenario;
use dexplan::sim::execute::{ExecSample, ExecutionInputs, ExecutionObserver, execute};
use dexplan::sim::{Backend, ContactBody, Scene};

struct Trace {
    next: f64,
}

impl ExecutionObserver for Trace {
    fn sample(&mut self, s: &ExecSample) {
        if s.t + 1e-9 < self.next {
            return;
        }
        self.next += 0.2;
        let tips: Vec<String> = s
            .fingers
            .iter()
            .map(|f| {
                format!(
                    "{:5.1}mm |F|={:4.1}",
                    (f.reference.position - f.tip).norm() * 1e3,
                    f.reference.force.norm()
                )
            })
            .collect();
        let mut fingers = [0.0; 2];
        let mut ground = 0.0;
        for c in s.contacts {
            match c.with {
                ContactBody::Finger(i) => fingers[i] += c.force.norm(),
                ContactBody::Ground => ground += c.force.norm(),
            }
        }
        println!(
            "t={:5.2} err {:5.2} cm {:6.2} deg | tips {} | contact N: fingers {:.1} {:.1} ground {:.1} | z {:.3}",
            s.t,
            s.error.cm(),
            s.error.deg(),
            tips.join("  "),
            fingers[0],
            fingers[1],
            ground,
            s.object.pose.translation.vector.z
        );
    }
}

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: cargo run --example trace_execution -- SCENARIO"))?;
    let scenario = Scenario::load(std::path::Path::new(&path))?;
    let problem = &scenario.problem;
    let outcome = plan(problem, &Uniform, &problem.settings().mcts);
    let p = outcome
        .plan
        .ok_or_else(|| anyhow::anyhow!("{path}: the search found no plan to execute"))?;
    println!("sequence {}", p.contact_sequence().to_text());
    let scene = Scene::of(&problem.task);
    let mut sim = Backend::Rapier.build(&scene, &scenario.sim)?;
    let inputs = ExecutionInputs {
        plan: &p,
        fingers: &scene.fingers,
        settings: &scenario.sim,
        beta: problem.settings().score.beta,
    };
    let e = execute(&inputs, sim.as_mut(), &mut Trace { next: -1.0 });
    println!("final {:.2} cm {:.2} deg", e.error_cm, e.error_deg);
    Ok(())
}
