//! dexplan plans how robot fingers touch and push an object so that it follows a desired
//! motion: PVMCTS over contact modes, a biconvex ADMM for forces and locations, and the plans
//! proved by open-loop execution in physics simulation. See `README.md` and `shared/SPEC.md`.
//!
//! Modules depend downwards only: `world` → `motion` → `task` → `dynamics` → `plan` → `sim`
//! → `scenario`, `record` → `suite` → `campaign`, `learn` → `experiment` → `report` (and the command line
//! in `src/cli/` over all of them). `settings`, `pool` and `atomic` are helpers any layer may
//! use.
#![warn(missing_docs)]

pub mod atomic;
pub mod campaign;
pub mod commands;
pub mod dynamics;
pub mod experiment;
pub mod inspect;
pub mod learn;
pub mod motion;
pub mod plan;
pub mod pool;
pub mod record;
pub mod report;
pub mod scenario;
pub mod settings;
pub mod sim;
pub mod suite;
pub mod task;
pub mod world;
