//! The `inspect` report: what a task asks for, mode by mode, and what the fingers can reach
//! (the input of the search heuristics).

use crate::plan::Problem;
use crate::plan::reach::Reachability;
use crate::world::MOTION_EPS;
use serde::Serialize;

/// One contact mode of a task.
#[derive(Debug, Clone, Serialize)]
pub struct ModeReport {
    /// Mode number n.
    pub mode: usize,
    /// First and last step of the mode.
    pub steps: [usize; 2],
    /// Desired velocity and acceleration are zero at every step of the mode.
    pub is_static: bool,
    /// Desired angular acceleration is nonzero at some step (min(N_c, 3) contacts needed).
    pub rotating: bool,
    /// Fewest and most ground contacts over the mode's steps.
    pub ground_contacts: [usize; 2],
    /// Fewest and most sliding ground contacts.
    pub sliding_contacts: [usize; 2],
    /// Component-wise minimum and maximum of the desired force [N].
    pub force_range: [[f64; 3]; 2],
    /// Component-wise minimum and maximum of the desired torque [N·m].
    pub torque_range: [[f64; 3]; 2],
    /// For each finger, the regions IK reaches at every step of the mode.
    pub reachable: Vec<Vec<usize>>,
}

/// The whole report of one task.
#[derive(Debug, Clone, Serialize)]
pub struct InspectReport {
    /// Task name.
    pub name: String,
    /// Steps T.
    pub steps: usize,
    /// Time step [s].
    pub dt: f64,
    /// Steps per mode d.
    pub mode_steps: usize,
    /// Region numbers and names.
    pub regions: Vec<(usize, String)>,
    /// Final desired position [m].
    pub final_position: [f64; 3],
    /// Final desired rotation vector [deg].
    pub final_rotation_deg: [f64; 3],
    /// Mode by mode.
    pub modes: Vec<ModeReport>,
    /// Full reachability detail (IK errors, link collisions).
    pub reachability: Reachability,
}

impl InspectReport {
    /// Builds the report (solves the reachability IK).
    pub fn new(problem: &Problem) -> Self {
        let task = &problem.task;
        let reach = problem.reachability().clone();
        let traj = &task.trajectory;
        let modes = (0..traj.modes())
            .map(|n| {
                let range = traj.mode_range(n);
                let states = &traj.steps[range.clone()];
                let contacts = &task.ground_contacts[range.clone()];
                let wrenches = &task.wrenches[range.clone()];
                let count = |f: &dyn Fn(usize) -> usize| {
                    let v: Vec<usize> = (0..contacts.len()).map(f).collect();
                    [*v.iter().min().unwrap_or(&0), *v.iter().max().unwrap_or(&0)]
                };
                let bounds = |pick: &dyn Fn(usize) -> nalgebra::Vector3<f64>| {
                    let mut lo = [f64::INFINITY; 3];
                    let mut hi = [f64::NEG_INFINITY; 3];
                    for k in 0..wrenches.len() {
                        let v = pick(k);
                        for i in 0..3 {
                            lo[i] = lo[i].min(v[i]);
                            hi[i] = hi[i].max(v[i]);
                        }
                    }
                    [lo, hi]
                };
                ModeReport {
                    mode: n,
                    steps: [range.start, range.end - 1],
                    is_static: states.iter().all(|s| s.is_static(MOTION_EPS)),
                    rotating: states
                        .iter()
                        .any(|s| s.angular_acceleration.norm() > MOTION_EPS),
                    ground_contacts: count(&|k| contacts[k].len()),
                    sliding_contacts: count(&|k| {
                        contacts[k].iter().filter(|c| c.sliding.is_some()).count()
                    }),
                    force_range: bounds(&|k| wrenches[k].force),
                    torque_range: bounds(&|k| wrenches[k].torque),
                    reachable: (0..task.fingers.len())
                        .map(|c| {
                            task.regions
                                .iter()
                                .map(|r| r.id)
                                .filter(|&id| reach.reachable(c, n, id))
                                .collect()
                        })
                        .collect(),
                }
            })
            .collect();
        let goal = traj.final_pose();
        let rot = goal.rotation.scaled_axis().map(f64::to_degrees);
        Self {
            name: task.name.clone(),
            steps: traj.len(),
            dt: traj.timing.dt,
            mode_steps: traj.timing.mode_steps,
            regions: task
                .regions
                .iter()
                .map(|r| (r.id, r.face.name().to_string()))
                .collect(),
            final_position: goal.translation.vector.into(),
            final_rotation_deg: rot.into(),
            modes,
            reachability: reach,
        }
    }
}

/// The text `inspect` prints: the task, its goal, and a line per mode.
impl std::fmt::Display for InspectReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let regions: Vec<String> = self
            .regions
            .iter()
            .map(|(id, n)| format!("{id}={n}"))
            .collect();
        let p = self.final_position;
        let r = self.final_rotation_deg;
        writeln!(
            f,
            "task {}: T = {} steps of {} s, d = {}, {} modes; regions {}",
            self.name,
            self.steps,
            self.dt,
            self.mode_steps,
            self.modes.len(),
            regions.join(" ")
        )?;
        writeln!(
            f,
            "  goal: position [{:.4}, {:.4}, {:.4}] m, rotation [{:.2}, {:.2}, {:.2}] deg",
            p[0], p[1], p[2], r[0], r[1], r[2]
        )?;
        writeln!(
            f,
            "  mode  steps    static rot  ground  slide  force z [N]      |torque| max [N·m]  reachable (finger: regions)"
        )?;
        for m in &self.modes {
            let tmax = (0..3)
                .map(|i| m.torque_range[0][i].abs().max(m.torque_range[1][i].abs()))
                .fold(0.0, f64::max);
            let reach: Vec<String> = m
                .reachable
                .iter()
                .enumerate()
                .map(|(c, rs)| {
                    let ids: Vec<String> = rs.iter().map(|x| x.to_string()).collect();
                    format!("{}:[{}]", c + 1, ids.join(","))
                })
                .collect();
            let range = |a: [usize; 2]| {
                if a[0] == a[1] {
                    format!("{}", a[0])
                } else {
                    format!("{}-{}", a[0], a[1])
                }
            };
            writeln!(
                f,
                "  {:>4}  {:>3}-{:<3}  {:<6} {:<4} {:>6}  {:>5}  {:>6.3} .. {:<6.3}  {:>18.2e}  {}",
                m.mode,
                m.steps[0],
                m.steps[1],
                if m.is_static { "yes" } else { "no" },
                if m.rotating { "yes" } else { "no" },
                range(m.ground_contacts),
                range(m.sliding_contacts),
                m.force_range[0][2],
                m.force_range[1][2],
                tmax,
                reach.join(" ")
            )?;
        }
        Ok(())
    }
}
