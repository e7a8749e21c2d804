//! Finger kinematics read from the URDF model: forward kinematics of the tip, the tip Jacobian,
//! and inverse kinematics by damped least squares with a pull toward the default posture.

use super::urdf::{Geometry, JointKind, ModelError, UrdfModel};
use nalgebra::{Isometry3, Matrix3, Point3, UnitQuaternion, Vector3};
use std::f64::consts::PI;
use std::path::Path;

/// Joint angles of one three-joint finger [rad].
pub type JointAngles = Vector3<f64>;

/// Settings of the damped-least-squares IK (SPEC §6).
#[derive(Debug, Clone, PartialEq)]
pub struct IkSettings {
    /// Damping added to J Jᵀ [m²] (default 1e-3).
    pub damping: f64,
    /// Iterations per start (default 100).
    pub iterations: usize,
    /// Posture the solver is pulled toward and starts from (default [0, π/3, −(π/2 + π/3)]).
    pub default_posture: JointAngles,
    /// Gain of the pull toward the default posture, applied in the null space of J
    /// and as the choice of starting point (default 0.1).
    pub posture_gain: f64,
    /// Distance below which a target counts as reached [m] (default 0.01, the search heuristic).
    pub tolerance: f64,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self {
            damping: 1e-3,
            iterations: 100,
            default_posture: Vector3::new(0.0, PI / 3.0, -(PI / 2.0 + PI / 3.0)),
            posture_gain: 0.1,
            tolerance: 0.01,
        }
    }
}

/// Result of an IK query.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint angles found (always within the joint limits).
    pub q: JointAngles,
    /// Distance from the tip centre to the target [m].
    pub error: f64,
    /// Whether `error` is within the tolerance.
    pub reached: bool,
}

/// One kinematic finger: the URDF chain placed at a base pose in the world.
#[derive(Debug, Clone)]
pub struct Finger {
    /// Pose of the finger's base frame in the world.
    pub base: Isometry3<f64>,
    /// The model it was built from (simulators read masses and shapes from here).
    pub model: UrdfModel,
    /// Fingertip sphere radius [m].
    pub tip_radius: f64,
    /// For each revolute joint, its frame relative to the previous joint frame (the first
    /// relative to the base), at zero angle.
    joint_origins: [Isometry3<f64>; 3],
    /// Unit axes of the three joints in their own frames.
    axes: [Vector3<f64>; 3],
    /// Tip centre in the frame of the last joint.
    tip_offset: Vector3<f64>,
    /// Lower and upper joint limits [rad].
    limits: [(f64, f64); 3],
}

/// Positions of the joints and the tip in the world for one posture.
#[derive(Debug, Clone, PartialEq)]
pub struct FingerPoints {
    /// Joint origins in the world [m].
    pub joints: [Point3<f64>; 3],
    /// World axes of the joints.
    pub axes: [Vector3<f64>; 3],
    /// Tip centre in the world [m].
    pub tip: Point3<f64>,
}

impl FingerPoints {
    /// Jacobian of the tip centre with respect to the joint angles [m/rad]: column i is
    /// aᵢ × (p_tip − oᵢ) for joint axis aᵢ through oᵢ.
    pub fn jacobian(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|r, c| self.axes[c].cross(&(self.tip - self.joints[c]))[r])
    }
}

impl Finger {
    /// Builds a finger from a three-revolute-joint URDF chain ending in a tip link.
    /// `tip_radius` overrides the tip sphere of the model when given.
    pub fn new(
        model: UrdfModel,
        base: Isometry3<f64>,
        tip_radius: Option<f64>,
        file: &Path,
    ) -> Result<Self, ModelError> {
        let invalid = |reason: String| ModelError::Invalid {
            file: file.to_path_buf(),
            element: "robot".into(),
            reason,
        };
        let revolute: Vec<usize> = (0..model.joints.len())
            .filter(|&i| model.joints[i].kind == JointKind::Revolute)
            .collect();
        if revolute.len() != 3 {
            return Err(invalid(format!(
                "a finger needs exactly 3 revolute joints, found {}",
                revolute.len()
            )));
        }
        // Fold fixed joints into the next revolute joint's origin, and those after the last
        // revolute joint into the tip offset.
        let mut origins = [Isometry3::identity(); 3];
        let mut acc = Isometry3::identity();
        let mut k = 0;
        for joint in &model.joints {
            acc *= joint.origin;
            if joint.kind == JointKind::Revolute {
                origins[k] = acc;
                acc = Isometry3::identity();
                k += 1;
            }
        }
        let tip_offset = acc.translation.vector;
        let model_radius = model.links.last().and_then(|l| {
            l.collisions.iter().find_map(|c| match c.geometry {
                Geometry::Sphere { radius } => Some(radius),
                _ => None,
            })
        });
        let tip_radius = tip_radius
            .or(model_radius)
            .ok_or_else(|| invalid("the last link has no collision sphere for the tip".into()))?;
        let j = |i: usize| &model.joints[revolute[i]];
        Ok(Self {
            base,
            joint_origins: origins,
            axes: [j(0).axis, j(1).axis, j(2).axis],
            limits: [j(0).limits, j(1).limits, j(2).limits],
            tip_offset,
            tip_radius,
            model,
        })
    }

    /// Joint limits [rad], lower and upper per joint.
    pub fn limits(&self) -> [(f64, f64); 3] {
        self.limits
    }

    /// Effort limits of the three joints [N·m].
    pub fn effort_limits(&self) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (slot, joint) in out.iter_mut().zip(
            self.model
                .joints
                .iter()
                .filter(|j| j.kind == JointKind::Revolute),
        ) {
            *slot = joint.effort;
        }
        out
    }

    /// Clamps joint angles into the limits.
    pub fn clamp(&self, q: &JointAngles) -> JointAngles {
        JointAngles::from_fn(|i, _| q[i].clamp(self.limits[i].0, self.limits[i].1))
    }

    /// Joint and tip positions in the world.
    pub fn points(&self, q: &JointAngles) -> FingerPoints {
        let mut frame = self.base;
        let mut joints = [Point3::origin(); 3];
        let mut axes = [Vector3::zeros(); 3];
        for i in 0..3 {
            frame *= self.joint_origins[i];
            joints[i] = frame.translation.vector.into();
            axes[i] = frame.rotation * self.axes[i];
            frame *= UnitQuaternion::from_scaled_axis(self.axes[i] * q[i]);
        }
        FingerPoints {
            joints,
            axes,
            tip: frame * Point3::from(self.tip_offset),
        }
    }

    /// Tip centre in the world [m].
    pub fn tip(&self, q: &JointAngles) -> Point3<f64> {
        self.points(q).tip
    }

    /// Jacobian of the tip centre at posture `q` (see [`FingerPoints::jacobian`]).
    pub fn jacobian(&self, q: &JointAngles) -> Matrix3<f64> {
        self.points(q).jacobian()
    }

    /// Damped-least-squares IK of the tip centre toward `target`, starting from `start`
    /// (or the default posture), with joint limits enforced at every iteration. If that start
    /// fails, a fixed grid of other starts is tried in order, so the answer is deterministic.
    pub fn ik(
        &self,
        target: &Point3<f64>,
        start: Option<&JointAngles>,
        settings: &IkSettings,
    ) -> IkSolution {
        let default = self.clamp(&settings.default_posture);
        let first = start.map_or(default, |s| self.clamp(s));
        // No posture brings the tip nearer than this: the starts below need not be tried.
        if self.beyond_reach(target) > settings.tolerance {
            return IkSolution {
                error: (target - self.tip(&first)).norm(),
                q: first,
                reached: false,
            };
        }
        let mut starts = vec![first];
        if start.is_some() {
            starts.push(default);
        }
        // Then a fixed grid of postures across the joint ranges (both elbow branches).
        for q1 in [0.0, -0.8, 0.8] {
            for q2 in [0.0, -1.0, 1.0] {
                for q3 in [-1.5, 1.5, -2.7, 2.7, -0.5, 0.5] {
                    starts.push(self.clamp(&Vector3::new(q1, q2, q3)));
                }
            }
        }
        let mut best: Option<IkSolution> = None;
        for s in starts {
            let sol = self.ik_from(target, s, settings);
            if sol.reached {
                return sol;
            }
            if best.as_ref().is_none_or(|b| sol.error < b.error) {
                best = Some(sol);
            }
        }
        best.expect("at least one start")
    }

    /// How much farther `target` is from the first joint than the tip can ever be: the tip
    /// lies within the sum of the link offsets after that joint (0 when within reach).
    fn beyond_reach(&self, target: &Point3<f64>) -> f64 {
        let first_joint = (self.base * self.joint_origins[0]).translation.vector;
        let reach = self.joint_origins[1].translation.vector.norm()
            + self.joint_origins[2].translation.vector.norm()
            + self.tip_offset.norm();
        ((target.coords - first_joint).norm() - reach).max(0.0)
    }

    /// Levenberg–Marquardt form of damped least squares: the damping starts at
    /// `settings.damping` and is halved after a step that lowers the error, quadrupled (and the
    /// step refused) after one that does not; limits are enforced by clamping every step.
    fn ik_from(&self, target: &Point3<f64>, mut q: JointAngles, s: &IkSettings) -> IkSolution {
        let posture = self.clamp(&s.default_posture);
        // The kinematics of q, kept until q changes (a refused step leaves it as it is).
        let mut at = self.points(&q);
        let mut error = (target - at.tip).norm();
        let mut damping = s.damping;
        for _ in 0..s.iterations {
            if error < 1e-10 {
                break;
            }
            let e = target - at.tip;
            let j = at.jacobian();
            let jjt = j * j.transpose() + Matrix3::identity() * damping;
            let Some(inv) = jjt.try_inverse() else { break };
            let j_pinv = j.transpose() * inv;
            let null = Matrix3::identity() - j_pinv * j;
            let dq = j_pinv * e + null * (posture - q) * s.posture_gain;
            let candidate = self.clamp(&(q + dq));
            let next = self.points(&candidate);
            let new_error = (target - next.tip).norm();
            if new_error < error {
                q = candidate;
                at = next;
                error = new_error;
                damping = (damping * 0.5).max(1e-12);
            } else {
                damping *= 4.0;
            }
        }
        IkSolution {
            q,
            error,
            reached: error <= s.tolerance,
        }
    }

    /// The world frame of every URDF link (`model.links[i]`) for joint angles `q`: each joint's
    /// origin, then its rotation for revolute joints.
    pub fn link_frames(&self, q: &JointAngles) -> Vec<Isometry3<f64>> {
        let mut frames = Vec::with_capacity(self.model.links.len());
        let mut frame = self.base;
        frames.push(frame);
        let mut k = 0;
        for joint in &self.model.joints {
            frame *= joint.origin;
            if joint.kind == JointKind::Revolute {
                frame *= UnitQuaternion::from_scaled_axis(joint.axis * q[k]);
                k += 1;
            }
            frames.push(frame);
        }
        frames
    }

    /// Joint torques that hold the finger still against gravity `g` [m/s²]:
    /// τ = −Σ_links J_com,kᵀ m_k g, with column i of J_com,k equal to aᵢ × (c_k − oᵢ) for the
    /// joints i that move link k [N·m].
    pub fn gravity_torque(&self, q: &JointAngles, g: &Vector3<f64>) -> Vector3<f64> {
        let frames = self.link_frames(q);
        let p = self.points(q);
        // Link index of the child of each revolute joint.
        let mut joint_child = [0usize; 3];
        let mut k = 0;
        for (j, joint) in self.model.joints.iter().enumerate() {
            if joint.kind == JointKind::Revolute {
                joint_child[k] = j + 1;
                k += 1;
            }
        }
        let mut tau = Vector3::zeros();
        for (l, link) in self.model.links.iter().enumerate() {
            if link.mass == 0.0 {
                continue;
            }
            let com = frames[l] * Point3::from(link.com);
            let weight = g * link.mass;
            for i in 0..3 {
                if joint_child[i] <= l {
                    tau[i] -= p.axes[i].cross(&(com - p.joints[i])).dot(&weight);
                }
            }
        }
        tau
    }

    /// Points sampled along the finger's links (joint 2 → joint 3 → tip), for collision tests
    /// against the object [m]. `per_link` samples per link, end points included.
    pub fn link_samples(&self, q: &JointAngles, per_link: usize) -> Vec<Point3<f64>> {
        let p = self.points(q);
        let n = per_link.max(2);
        let mut out = Vec::with_capacity(2 * n);
        for (a, b) in [(p.joints[1], p.joints[2]), (p.joints[2], p.tip)] {
            for k in 0..n {
                let s = k as f64 / (n - 1) as f64;
                out.push(a + (b - a) * s);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_posture_brings_the_tip_nearer_than_the_reach_bound() {
        // Every posture of a fine grid over the joint ranges against targets near and far:
        // the closest tip is never nearer than the bound says, and IK never claims better.
        let f = finger();
        let grid = |(lo, hi): (f64, f64)| (0..=24).map(move |i| lo + (hi - lo) * i as f64 / 24.0);
        let [a, b, c] = f.limits();
        let tips: Vec<Point3<f64>> = grid(a)
            .flat_map(|x| grid(b).flat_map(move |y| grid(c).map(move |z| Vector3::new(x, y, z))))
            .map(|q| f.tip(&q))
            .collect();
        for target in [
            Point3::new(0.0, 0.0, 0.1),
            Point3::new(0.3, 0.0, 0.32),
            Point3::new(0.0, -0.5, 0.0),
            Point3::new(2.0, 1.0, -1.0),
        ] {
            let nearest = tips
                .iter()
                .map(|t| (target - t).norm())
                .fold(f64::MAX, f64::min);
            let bound = f.beyond_reach(&target);
            assert!(nearest >= bound - 1e-12, "{target}: {nearest} < {bound}");
            let ik = f.ik(&target, None, &IkSettings::default());
            assert!(ik.error >= bound - 1e-12);
            assert_eq!(ik.reached, ik.error <= IkSettings::default().tolerance);
        }
    }

    fn finger() -> Finger {
        Finger::new(
            UrdfModel::builtin_finger(),
            Isometry3::translation(0.0, 0.0, 0.32),
            None,
            Path::new("builtin"),
        )
        .unwrap()
    }

    #[test]
    fn full_stretch_hangs_032_below_the_base() {
        let f = finger();
        let tip = f.tip(&Vector3::zeros());
        assert!((tip.z - 0.0).abs() < 1e-12, "{tip}");
        assert!((tip.y - (-0.014 - 0.03745 - 0.008)).abs() < 1e-12);
        assert_eq!(f.tip_radius, 0.01);
    }

    #[test]
    fn ik_clamps_to_limits() {
        let f = finger();
        let far = Point3::new(0.0, 0.0, 2.0);
        let sol = f.ik(&far, None, &IkSettings::default());
        assert!(!sol.reached);
        for (i, (lo, hi)) in f.limits().iter().enumerate() {
            assert!(sol.q[i] >= *lo && sol.q[i] <= *hi);
        }
    }
}
