//! Helpers shared by the integration tests (`mod common;` in each test file).
#![allow(dead_code)]

use flapstack::assembly::Assembly;
use std::path::Path;

/// The tolerance model of a shipped assembly file (`assemblies/<name>`); panics with the
/// reader's message if it does not load.
pub fn load_assembly(name: &str) -> Assembly {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assemblies")
        .join(name);
    flapstack::input::load(&p)
        .unwrap_or_else(|e| panic!("{e}"))
        .assembly
        .expect("parts")
}

/// The shipped three-track flap's panel (its DMIG punch, read from `assemblies/`), rigid
/// contact, no clearance, no friction, 4 steps over 0.3 m: the air load `aero_n` (N) at full
/// stroke with deflection `defl_deg`, track 1 turned by `theta_deg`, `limit` written as given
/// (a quoted force or a list of them).
pub fn three_track_flap(aero_n: f64, defl_deg: f64, theta_deg: f64, limit: &str) -> String {
    format!(
        r#"[assembly]
name = "three_track_hand"

[mechanism]
stiffness = {{ dmig = "three_track_flap_panel.pch", matrix = "KAAX", unit = "N/m" }}
roller_along = ["101:1", "102:1", "103:1"]
roller_normal = ["101:3", "102:3", "103:3"]
actuators = ["201:1", "202:1"]
stroke = "0.3 m"
steps = 4
deflection_at_full_stroke = "{defl_deg} deg"
aero_load = "{aero_n} N"
contact = {{ model = "rigid" }}
clearance = "0 mm"
friction = 0.0
actuator_limit = {limit}
misalign = ["{theta_deg} deg", "0 deg", "0 deg"]
"#
    )
}
