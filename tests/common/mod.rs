//! Helpers shared by the integration tests (`mod common;` in each test file).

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
