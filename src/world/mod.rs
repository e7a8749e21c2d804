//! The physical world the planner reasons about: the object, its regions, the ground and the
//! fingers.

mod finger;
mod ground;
mod object;
mod region;
pub mod urdf;

pub use finger::{Finger, FingerPoints, IkSettings, IkSolution, JointAngles};
pub use ground::{Ground, GroundContact, MOTION_EPS};
pub use object::{BodyState, BoxObject, solid_box_inertia};
pub use region::{Face, FaceFrame, Region, RegionCoordinates};

/// Gravity in the world frame, z up [m/s²].
pub const GRAVITY: nalgebra::Vector3<f64> = nalgebra::Vector3::new(0.0, 0.0, -9.81);
