//! The mechanism: panel stiffness, roller/track contact and the force solver along the
//! deployment stroke (paper sections 2, 3 and 5).

mod condense;
pub mod contact;
pub mod model;
pub mod solver;
pub mod stiffness;
mod stroke;
pub mod sweep;

pub use contact::ContactLaw;
pub use model::{FieldError, Mechanism, MechanismSpec};
pub use solver::{PanelSolver, SampleInputs, SolveSummary, StepLoad, StepResult, stroke_steps};
pub use stiffness::{PanelStiffness, StiffnessDiagnostics, StiffnessError, StiffnessWarning};
