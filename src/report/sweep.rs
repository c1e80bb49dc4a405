//! Rendering of the design-procedure sweep (paper Fig. 6): CSV of the grid and boundaries.

use crate::mechanism::sweep::{BoundaryStatus, SweepResult};
use std::fmt::Write;

/// `sweep.csv`: one row per grid point (`kind = grid`), then one row per solved boundary point
/// (`kind = boundary`) and per interpolated crossing (`kind = interpolated`).
pub fn render_csv(r: &SweepResult) -> Vec<u8> {
    let mut s =
        String::from("kind,limit_N,stiffness_scale,misalign_deg,max_actuator_force_N,status\n");
    for (i, k) in r.stiffness_scale.iter().enumerate() {
        for (j, t) in r.misalign_rad.iter().enumerate() {
            let _ = writeln!(s, "grid,,{k},{},{},", t.to_degrees(), r.max_force_n[i][j]);
        }
    }
    for b in &r.boundaries {
        for p in &b.solved {
            let status = match p.status {
                BoundaryStatus::Solved => "solved",
                BoundaryStatus::JamsWhenAligned => "jams_when_aligned",
                BoundaryStatus::BeyondRange => "beyond_range",
            };
            let _ = writeln!(
                s,
                "boundary,{},{},{},{},{status}",
                b.limit_n,
                p.stiffness_scale,
                p.max_misalign_rad.to_degrees(),
                b.limit_n
            );
        }
        for (k, t) in r.stiffness_scale.iter().zip(&b.interpolated_rad) {
            if let Some(t) = t {
                let _ = writeln!(
                    s,
                    "interpolated,{},{k},{},{},grid_interpolation",
                    b.limit_n,
                    t.to_degrees(),
                    b.limit_n
                );
            }
        }
    }
    s.into_bytes()
}

/// `sweep.svg`: placeholder until the chart module lands.
pub fn render_svg(_r: &SweepResult, _name: &str) -> Vec<u8> {
    Vec::new()
}
