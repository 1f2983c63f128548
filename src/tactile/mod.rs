//! Tactile sensing: taxel layouts on the fingertip pads (more to come: synthesis from
//! Parry queries and the sensor model).

mod layout;

pub use layout::{Taxel, TaxelLayout};
