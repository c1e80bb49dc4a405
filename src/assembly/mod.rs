//! The tolerance model: parts, features, GD&T tolerances and variation sources, assembly steps
//! (locating, best fit, drilling through tools), measures and pretension, compiled into a flat
//! plan evaluated exactly per Monte Carlo sample (paper section 4).

mod chain;
pub mod copula;
pub mod distribution;
mod eval;
mod fit_lanes;
pub mod lanerng;
pub(crate) mod lanes;
pub mod model;
mod scale;

pub use distribution::{Dist, Shape};
pub use lanerng::LaneRng;
pub use model::{Assembly, EvalError, Scratch, SourceKind, ToleranceKind};
pub use scale::ScaleError;
