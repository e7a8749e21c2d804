//! The ground floors (`min_ground_normal`, 1 N per contact) never take more than
//! `ground_floor_share` of the vertical force a step's ground contacts must supply, so a light
//! object is not pressed down by the fingers to meet them. Checked on a 0.32 kg, 6.6 cm cube
//! lifted 13 cm with one finger holding it alone on the ground for a mode: every ground normal
//! force at least the floor computed here from the mass (min(1 N, 0.85 · m g / 4)), no finger
//! pressing down while the cube rests, and the sequence feasible. (With 1 N floors, 4 N against
//! a weight of 3.1 N, it stalled at a torque residual of 3.3e-2 N·m: the finger had to press
//! down from above the centre of mass, where the pinch holds it, and the floors left no room to
//! balance that torque; measured before the cap, which no setting now turns off.)

use crate::common;

use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use dexplan::scenario::Scenario;

const MASS: f64 = 0.32;

const LIGHT_LIFT: &str = r#"
name = "light lift"
[object]
size_m = [0.066, 0.066, 0.066]
mass_kg = 0.32
mu = 0.93
[regions]
faces = ["-x", "+x", "-y", "+y", "+z"]
half_size_m = [0.0264, 0.0264]
[motion]
dt_s = 0.1
mode_steps = 8
static_steps = 24
moving_steps = 24
[[motion.segment]]
primitive = "L"
offset_m = [0.0, 0.0, 0.131]
"#;

#[test]
fn light_objects_are_not_pressed_down_to_meet_the_floors() {
    let path = common::scenario_file("light-lift", LIGHT_LIFT);
    let problem = Scenario::load(&path).unwrap().problem;
    let seq = ContactSequence::parse("3,4 3,0 3,4 3,4 3,4 3,4", 2).unwrap();
    let settings = problem.settings().admm.clone();
    let floor = settings
        .min_ground_normal
        .min(settings.ground_floor_share * MASS * 9.81 / 4.0);
    assert!(floor < 0.7, "{floor} N");

    let plan = score_sequence(&problem, &seq).unwrap();
    assert!(
        plan.evaluation.feasible,
        "{:?}",
        plan.evaluation.admm_status
    );
    let resting: Vec<_> = plan.steps.iter().filter(|s| s.ground.len() == 4).collect();
    assert!(resting.len() >= 16);
    for step in resting {
        for g in &step.ground {
            assert!(g.force_world[2] >= floor - 1e-6, "{} N", g.force_world[2]);
        }
        let down: f64 = step.fingers.iter().map(|f| f.force_world[2]).sum();
        assert!(down > -1e-3, "fingers press down with {} N", -down);
    }
}
