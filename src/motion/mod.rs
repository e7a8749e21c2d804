//! Desired object motions: the primitives, composites of them, SE(3) screw interpolation and
//! the desired wrench.

pub mod compose;
mod primitive;
pub mod se3;
mod trajectory;

pub use primitive::{Goal, Primitive};
pub use trajectory::{
    Phase, SegmentEnd, Timing, Trajectory, Wrench, desired_wrench, min_jerk, screw_state,
};
