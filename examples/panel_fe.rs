//! Regenerates the shipped DMIG punch files: `assemblies/three_track_flap_panel.pch` and
//! `assemblies/slat_two_track_panel.pch` from flapstack's panel FE model (`src/fe/`), and the
//! paper's Table 1 as a punch file, `assemblies/paper_table1_stiffness.pch`, from its CSV.
//! `cargo run --example panel_fe -- [FOLDER]` (default `assemblies`).

use std::path::PathBuf;
use std::process::ExitCode;

use flapstack::fe::shipped;
use flapstack::report::fs::write_atomic;

fn main() -> ExitCode {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "assemblies".into()),
    );
    let csv_path = PathBuf::from("assemblies/paper_table1_stiffness_kN_per_m.csv");
    let files = (|| -> Result<Vec<(PathBuf, String)>, String> {
        let csv = std::fs::read_to_string(&csv_path)
            .map_err(|e| format!("cannot read {}: {e}", csv_path.display()))?;
        Ok(vec![
            (
                dir.join("three_track_flap_panel.pch"),
                shipped::punch_file(&shipped::three_track_flap(), "Three-track flap")
                    .map_err(|e| e.to_string())?,
            ),
            (
                dir.join("slat_two_track_panel.pch"),
                shipped::punch_file(&shipped::slat_two_track(), "Two-track slat")
                    .map_err(|e| e.to_string())?,
            ),
            (
                dir.join("paper_table1_stiffness.pch"),
                shipped::paper_table1_punch(&csv)?,
            ),
        ])
    })();
    let files = match files {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    for (path, text) in files {
        if let Err(e) = write_atomic(&path, text.as_bytes()) {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::FAILURE;
        }
        println!("wrote {}", path.display());
    }
    ExitCode::SUCCESS
}
