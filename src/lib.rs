//! dexplan plans how robot fingers touch and push an object so that it follows a desired
//! motion: PVMCTS over contact modes, a biconvex ADMM for forces and locations, and (in later
//! parts) simulation in the loop. See `README.md` and `shared/SPEC.md`.
#![warn(missing_docs)]

pub mod dynamics;
pub mod inspect;
pub mod learn;
pub mod motion;
pub mod plan;
pub mod record;
pub mod report;
pub mod scenario;
pub mod settings;
pub mod sim;
pub mod suite;
pub mod task;
pub mod world;
