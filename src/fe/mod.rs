//! A small finite element model of a flat control-surface panel, condensed to its attachment
//! DOFs: where the stiffness matrices of the shipped three-track flap and two-track slat come
//! from, so anyone can regenerate them (`cargo run --example panel_fe`).
//!
//! - `frame.rs`: the 12-DOF 3-D frame element and the material;
//! - `panel.rs`: the grillage panel, rigid offset fittings, held DOFs, the rigid-body check
//!   and the exact Guyan reduction onto the retained DOFs;
//! - `dense.rs`: the dense Cholesky solve (plain loops: the same bits on every machine);
//! - `punch.rs`: the DMIG punch writer (large field, IFO 6);
//! - `shipped.rs`: the two shipped layouts and their punch files' text.
//!
//! Pure: no I/O (the example writes the files).

pub mod dense;
pub mod frame;
pub mod panel;
pub mod punch;
pub mod shipped;

pub use frame::{AL7050, Material, Section};
pub use panel::{FeError, Fitting, PanelModel, PanelStructure, Retained, condense};
