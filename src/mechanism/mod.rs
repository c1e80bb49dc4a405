//! The mechanism: panel stiffness, roller/track contact and the force solver along the
//! deployment stroke (paper sections 2, 3 and 5).

pub(crate) mod condense;
pub mod contact;
pub mod dims;
mod fast;
pub mod limits;
pub mod model;
pub mod sample;
pub mod solver;
pub mod stiffness;
pub mod sweep;
mod walk;

pub use contact::ContactLaw;
pub use dims::{Fixed, MAX_ACTUATORS, MAX_ROLLERS, PerActuator, PerRoller};
pub use limits::ActuatorLimits;
pub use model::{FieldError, Mechanism, MechanismSpec};
pub use solver::{
    PanelSolver, SampleInputs, SolveSummary, StepLoad, StepResult, TrackShape, stroke_steps,
};
pub use stiffness::{
    Layout, PanelStiffness, StiffnessDiagnostics, StiffnessError, StiffnessWarning,
};
