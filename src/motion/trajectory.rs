//! Desired object trajectories: static holds and minimum-jerk screw motions between goals,
//! sampled every Δt, with the wrench the contacts must supply at every step.

use super::primitive::Goal;
use super::se3::{self, Twist};
use crate::world::{BodyState, BoxObject, GRAVITY};
use nalgebra::{Isometry3, Vector3};

/// How a desired motion is cut into steps (SPEC §1 defaults).
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// Time step Δt [s] (default 0.1).
    pub dt: f64,
    /// Steps per contact mode d (default 8).
    pub mode_steps: usize,
    /// Static steps at the start of every segment (default 24).
    pub static_steps: usize,
    /// Moving steps of every segment (default 24).
    pub moving_steps: usize,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            dt: 0.1,
            mode_steps: 8,
            static_steps: 24,
            moving_steps: 24,
        }
    }
}

impl Timing {
    /// Steps per segment.
    pub fn segment_steps(&self) -> usize {
        self.static_steps + self.moving_steps
    }
}

/// A desired object motion sampled at every step.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Step timing.
    pub timing: Timing,
    /// Desired state at step t = 0 … T − 1 (time t·Δt).
    pub steps: Vec<BodyState>,
    /// Segment boundaries: where each segment's goal is reached.
    pub goals: Vec<SegmentEnd>,
}

/// The end of a segment of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentEnd {
    /// The step at which the goal is reached.
    pub step: usize,
    /// The goal pose.
    pub pose: Isometry3<f64>,
}

/// The minimum-jerk phase s(τ) and its first two derivatives in τ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    /// s(τ) = 10τ³ − 15τ⁴ + 6τ⁵.
    pub s: f64,
    /// ds/dτ.
    pub ds: f64,
    /// d²s/dτ².
    pub dds: f64,
}

/// Minimum-jerk timing at τ (clamped to [0, 1]).
pub fn min_jerk(tau: f64) -> Phase {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    Phase {
        s: 10.0 * t3 - 15.0 * t2 * t2 + 6.0 * t3 * t2,
        ds: 30.0 * t2 - 60.0 * t3 + 30.0 * t2 * t2,
        dds: 60.0 * t - 180.0 * t2 + 120.0 * t3,
    }
}

/// The state at phase τ ∈ [0, 1] of the screw motion q(τ) = q₀·exp(s(τ)ξ), ξ = log(q₀⁻¹q₁),
/// lasting `duration` seconds. With g = q₀·exp(sξ): ṗ = ṡ R ρ, p̈ = s̈ R ρ + ṡ² R (φ × ρ),
/// ω = ṡ R₀ φ, α = s̈ R₀ φ (world axes).
pub fn screw_state(q0: &Isometry3<f64>, xi: &Twist, tau: f64, duration: f64) -> BodyState {
    let Phase { s, ds, dds } = min_jerk(tau);
    let (sd, sdd) = (ds / duration, dds / (duration * duration));
    let g = q0
        * se3::exp(&Twist {
            rho: xi.rho * s,
            phi: xi.phi * s,
        });
    let r = g.rotation;
    let w_axis = q0.rotation * xi.phi;
    BodyState {
        pose: g,
        velocity: r * xi.rho * sd,
        angular_velocity: w_axis * sd,
        acceleration: r * xi.rho * sdd + r * xi.phi.cross(&xi.rho) * (sd * sd),
        angular_acceleration: w_axis * sdd,
    }
}

impl Trajectory {
    /// Builds the trajectory through `goals` from `start`: every segment holds still for
    /// `static_steps`, then moves along the screw to its goal over `moving_steps`, the last
    /// static step being phase 0 and the last moving step phase 1.
    pub fn from_goals(
        start: Isometry3<f64>,
        goals: &[Goal],
        object: &BoxObject,
        timing: Timing,
    ) -> Self {
        let mut steps = Vec::with_capacity(goals.len() * timing.segment_steps());
        let mut reached = Vec::with_capacity(goals.len());
        let mut q0 = start;
        let duration = timing.moving_steps as f64 * timing.dt;
        for goal in goals {
            let q1 = goal.resolve(&q0, object);
            let xi = se3::log(&(q0.inverse() * q1));
            for _ in 0..timing.static_steps {
                steps.push(BodyState::at_rest(q0));
            }
            for k in 1..=timing.moving_steps {
                let tau = k as f64 / timing.moving_steps as f64;
                steps.push(screw_state(&q0, &xi, tau, duration));
            }
            // Land exactly on the goal (the screw reaches it up to rounding).
            if let Some(last) = steps.last_mut() {
                *last = BodyState::at_rest(q1);
            }
            reached.push(SegmentEnd {
                step: steps.len() - 1,
                pose: q1,
            });
            q0 = q1;
        }
        Self {
            timing,
            steps,
            goals: reached,
        }
    }

    /// Number of steps T.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether there are no steps.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// Number of contact modes N = T / d.
    pub fn modes(&self) -> usize {
        self.len() / self.timing.mode_steps
    }

    /// Steps of mode n.
    pub fn mode_range(&self, n: usize) -> std::ops::Range<usize> {
        let d = self.timing.mode_steps;
        n * d..((n + 1) * d).min(self.len())
    }

    /// The final desired pose.
    pub fn final_pose(&self) -> Isometry3<f64> {
        self.steps.last().map_or(Isometry3::identity(), |s| s.pose)
    }
}

/// The total wrench the contacts must apply at the centre of mass, world axes (SPEC §1):
/// f = m(a − g) [N], τ = I_w α + ω × I_w ω [N·m].
pub fn desired_wrench(object: &BoxObject, s: &BodyState) -> Wrench {
    let iw = object.inertia_world(&s.pose);
    let w = s.angular_velocity;
    Wrench {
        force: (s.acceleration - GRAVITY) * object.mass,
        torque: iw * s.angular_acceleration + w.cross(&(iw * w)),
    }
}

/// A force and a torque about the object's centre of mass, world axes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force [N].
    pub force: Vector3<f64>,
    /// Torque about the centre of mass [N·m].
    pub torque: Vector3<f64>,
}
