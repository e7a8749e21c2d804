//! Prints an execution of a scenario's plan every 0.2 s: object error, each finger's
//! reference error and contact forces, the first feasible plan of the untrained search, on
//! Rapier (`TRACE_BACKEND=mujoco`: on MuJoCo). `cargo run --example trace_execution -- SCENARIO`, or `-- CAMPAIGN INDEX` for a
//! campaign's variant (planned as believed, executed in its world). `TRACE_TIPS=1` adds each
//! tip's reference error and where it touches the object, `TRACE_CONTACTS=1` every contact
//! on the object with its normal force and friction (and the friction's share of the normal force),
//! `TRACE_PLAN=1` the plan's every step: each finger's region, location (object frame, mm) and force.

use dexplan::campaign::Campaign;
use dexplan::plan::policy::Uniform;
use dexplan::plan::stages::plan;
use dexplan::scenario::{Loaded, Scenario};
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
        if std::env::var("TRACE_TIPS").is_ok() {
            for (c, f) in s.fingers.iter().enumerate() {
                let e = f.reference.position - f.tip;
                let local_tip = s.object.pose.inverse_transform_point(&f.tip);
                let local_ref = s.desired.inverse_transform_point(&f.reference.position);
                let lf = s.desired.rotation.inverse() * f.reference.force;
                println!(
                    "    finger {c}: ref-tip world ({:6.2},{:6.2},{:6.2}) mm | tip in object ({:6.1},{:6.1},{:6.1}) mm, ref in desired ({:6.1},{:6.1},{:6.1}) mm | f_ref object axes ({:5.2},{:5.2},{:5.2})",
                    e.x * 1e3,
                    e.y * 1e3,
                    e.z * 1e3,
                    local_tip.x * 1e3,
                    local_tip.y * 1e3,
                    local_tip.z * 1e3,
                    local_ref.x * 1e3,
                    local_ref.y * 1e3,
                    local_ref.z * 1e3,
                    lf.x,
                    lf.y,
                    lf.z
                );
            }
        }
        if std::env::var("TRACE_CONTACTS").is_ok() {
            for c in s.contacts {
                let local = s.object.pose.inverse_transform_point(&c.point);
                println!(
                    "    {:?} at obj ({:6.3},{:6.3},{:6.3}) N {:5.2} friction {:5.2} ({:.2} of N)",
                    c.with,
                    local.x,
                    local.y,
                    local.z,
                    c.force.norm(),
                    c.friction,
                    c.friction / c.force.norm().max(1e-9)
                );
            }
        }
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
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (scenario, world) = match args.as_slice() {
        [path] => {
            let s = Scenario::load(std::path::Path::new(path))?;
            (s.clone(), s)
        }
        [campaign, index] => {
            let c = Campaign::load(std::path::Path::new(campaign))?;
            let v = c.variant(index.parse()?)?;
            match (v.believed, v.world) {
                (Loaded::Motion(b), Loaded::Motion(w)) => (*b, *w),
                _ => anyhow::bail!("{campaign}: variant {index} is goal-only"),
            }
        }
        _ => {
            anyhow::bail!("usage: cargo run --example trace_execution -- SCENARIO | CAMPAIGN INDEX")
        }
    };
    let problem = &scenario.problem;
    let outcome = plan(problem, &Uniform, &problem.settings().mcts);
    let p = outcome
        .plan
        .ok_or_else(|| anyhow::anyhow!("the search found no plan to execute"))?;
    println!("sequence {}", p.contact_sequence().to_text());
    if std::env::var("TRACE_PLAN").is_ok() {
        for (k, st) in p.steps.iter().enumerate() {
            let fs: Vec<String> = st
                .fingers
                .iter()
                .map(|f| {
                    format!(
                        "r{} loc {:?} f ({:.2},{:.2},{:.2})",
                        f.region,
                        f.location_object.map(|l| [
                            (l[0] * 1e3).round(),
                            (l[1] * 1e3).round(),
                            (l[2] * 1e3).round()
                        ]),
                        f.force_world[0],
                        f.force_world[1],
                        f.force_world[2]
                    )
                })
                .collect();
            println!("step {k}: {}", fs.join(" | "));
        }
    }
    let scene = Scene::of(&world.problem.task);
    let backend = match std::env::var("TRACE_BACKEND").as_deref() {
        Ok("mujoco") => Backend::Mujoco,
        _ => Backend::Rapier,
    };
    let mut sim = backend.build(&scene, &world.sim)?;
    let inputs = ExecutionInputs {
        plan: &p,
        fingers: &scene.fingers,
        settings: &world.sim,
        beta: problem.settings().score.beta,
    };
    let e = execute(&inputs, sim.as_mut(), &mut Trace { next: -1.0 });
    println!("final {:.2} cm {:.2} deg", e.error_cm, e.error_deg);
    Ok(())
}
