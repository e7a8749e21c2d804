//! A sticking fingertip rolls over the face as its finger follows the object (`plan::roll`,
//! `[planner.admm] roll_tips`). Checked on the rotating primitive's turn against the same plan
//! made with `roll_tips = false`: the plan's locations, forces and evaluation are the ADMM's
//! either way and only the touching fingers carry a roll, of centimetres; and in Rapier,
//! which knows nothing of the planner's model, the tip executing the unrolled plan moves over
//! the face between two steps of the turn as the rolled plan predicts.

use crate::common;

use dexplan::plan::Problem;
use dexplan::plan::plan_file::ContactPlan;
use dexplan::plan::score::score_sequence;
use dexplan::plan::sequence::ContactSequence;
use dexplan::sim::execute::{ExecSample, ExecutionInputs, ExecutionObserver, execute};
use dexplan::sim::{Backend, ContactBody, Scene};
use nalgebra::{Point3, Vector3};

/// The rotating primitive's plan: finger 1 on −x, then finger 2 on +x, both through the turn.
const TURN: &str = "1,0 1,2 1,2 1,2 1,2 1,2";

/// The first and a later step of the turn (steps 24–47), before the unrolled plan, left
/// behind, has a finger's link meet the cube's top edge.
const STEPS: [usize; 2] = [24, 36];

fn plan(problem: &Problem) -> ContactPlan {
    let seq = ContactSequence::parse(TURN, 2).unwrap();
    score_sequence(problem, &seq).unwrap()
}

fn roll(plan: &ContactPlan, k: usize) -> Vector3<f64> {
    Vector3::from(
        plan.steps[k].fingers[0]
            .roll_object
            .expect("a rolled contact"),
    )
}

#[test]
fn rolls_are_recorded_beside_the_admms_plan() {
    let problem = common::primitive("R");
    let mut fixed = problem.clone();
    fixed.settings_mut().admm.roll_tips = false;
    let (rolled, plain) = (plan(&problem), plan(&fixed));
    assert!(rolled.evaluation.feasible);
    let (er, ep) = (&rolled.evaluation, &plain.evaluation);
    assert_eq!(
        (
            er.distance,
            er.reward,
            er.final_position,
            er.final_quaternion_wxyz
        ),
        (
            ep.distance,
            ep.reward,
            ep.final_position,
            ep.final_quaternion_wxyz
        )
    );
    let mut largest: f64 = 0.0;
    for (r, p) in rolled.steps.iter().zip(&plain.steps) {
        for (fr, fp) in r.fingers.iter().zip(&p.fingers) {
            assert_eq!(fr.location_object, fp.location_object);
            assert_eq!(fr.force_world, fp.force_world);
            assert_eq!(fp.roll_object, None);
            assert_eq!(fr.roll_object.is_some(), fr.region != 0);
            if let Some(d) = fr.roll_object {
                largest = largest.max(Vector3::from(d).norm());
            }
        }
    }
    // A 90° turn rolls the tips by centimetres, not by rounding.
    assert!(largest > 0.005, "tips rolled {largest} m");
}

/// Finger 0's contact point on the object (object frame, the mean of its contact points
/// within 4 cm of the face's centre, the region: a link that meets an edge is not the tip)
/// in the last sample before each of `at` [s].
struct TipOnObject {
    at: [f64; 2],
    points: [Option<Point3<f64>>; 2],
}

impl ExecutionObserver for TipOnObject {
    fn sample(&mut self, s: &ExecSample) {
        let points: Vec<Point3<f64>> = s
            .contacts
            .iter()
            .filter(|c| c.with == ContactBody::Finger(0))
            .map(|c| s.object.pose.inverse_transform_point(&c.point))
            .filter(|p| p.y.abs().max(p.z.abs()) <= 0.04)
            .collect();
        if points.is_empty() {
            return;
        }
        let sum = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords);
        let mean = Point3::from(sum / points.len() as f64);
        for (at, point) in self.at.iter().zip(&mut self.points) {
            if s.t <= *at {
                *point = Some(mean);
            }
        }
    }
}

#[test]
fn rapier_rolls_the_tip_as_the_rolled_plan_predicts() {
    let scenario = common::scenario("R");
    let mut fixed = scenario.problem.clone();
    fixed.settings_mut().admm.roll_tips = false;
    let (rolled, plain) = (plan(&scenario.problem), plan(&fixed));
    let predicted = roll(&rolled, STEPS[1]) - roll(&rolled, STEPS[0]);
    assert!(predicted.norm() > 0.005, "predicted roll {predicted}");
    let scene = Scene::of(&scenario.problem.task);
    let mut sim = Backend::Rapier.build(&scene, &scenario.sim).unwrap();
    let inputs = ExecutionInputs {
        plan: &plain,
        fingers: &scene.fingers,
        settings: &scenario.sim,
        beta: scenario.problem.settings().score.beta,
    };
    let mut tip = TipOnObject {
        at: STEPS.map(|k| k as f64 * plain.dt),
        points: [None; 2],
    };
    execute(&inputs, sim.as_mut(), &mut tip);
    let [Some(a), Some(b)] = tip.points else {
        panic!("finger 0 does not touch the object during the turn");
    };
    // Over the face (the tip presses in along x by the contact's softness).
    let measured = (b - a).yz();
    let miss = (measured - predicted.yz()).norm();
    assert!(
        miss < 0.3 * predicted.norm(),
        "the tip moved {measured} m over the face, the rolled plan predicted {predicted} m"
    );
}
