//! flapstack: Monte Carlo tolerance stack-up and jam-risk engine for aircraft
//! control-surface mechanisms (Fowler flaps on rollers and tracks).
//!
//! See `ARCHITECTURE.md` for the data flow and the map of modules.

pub mod allocate;
pub mod assembly;
mod choices;
pub mod diagnostic;
pub mod fe;
pub mod geometry;
pub mod input;
pub mod mechanism;
pub mod montecarlo;
pub mod plot;
pub mod rare;
pub mod report;
pub mod stats;
pub mod study;
pub mod units;
