//! # tactile-grasp
//!
//! A headless testbed for tactile-aware grasp refinement of multi-finger robot hands.
//!
//! Data flows one way through the modules:
//!
//! ```text
//! model (URDF + hand.toml, kinematics) ─► sim (Rapier world, ground truth) ─► tactile ─► estimate ─► refine
//! ```
//!
//! Units are SI everywhere (m, kg, s, N, Pa, rad). Physics runs in `f32` (Rapier);
//! kinematics run in `f64` (nalgebra). The conversion happens in [`convert`] only.

#![warn(missing_docs)]
// Index loops read better than iterator chains in the numeric kernels.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod convert;
pub mod estimate;
pub mod grasp;
pub mod metrics;
pub mod model;
pub mod montecarlo;
pub mod outcome;
pub mod plots;
pub mod pool;
pub mod probe;
pub mod quality;
pub mod refine;
#[cfg(feature = "replay")]
pub mod replay;
pub mod report;
pub mod runner;
pub mod scenario;
pub mod search;
pub mod sim;
pub mod survey;
pub mod tactile;
pub mod timeline;
pub mod validate;
