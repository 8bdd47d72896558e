//! Transitional: the old home of the driver, kept only until every caller uses
//! `crate::driver` and `crate::setup` (removed at the end of the refactor).
pub use crate::driver::*;
pub use crate::sampler::TemperaturePlan as Temperatures;
pub use crate::setup::{load_initial, make_chains, Initial};
