//! The two shipped panel models and the text of their punch files
//! (`assemblies/three_track_flap_panel.pch`, `assemblies/slat_two_track_panel.pch`).
//!
//! Layout (fixed, shared with the assembly files; aircraft axes x aft, y spanwise, z up):
//! - three-track flap: chord 0.9 m (x 0..0.9), span 3.0 m (y 0..3.0); rollers 101, 102, 103
//!   at (x, y) = (0.45, 0.3), (0.55, 1.5), (0.45, 2.7), axle 0.12 m below the panel (the
//!   middle track sits 0.1 m aft of the outer ones); actuators 201, 202 at the front spar,
//!   x = 0.25, y = 0.9, 2.1, lugs 0.15 m below the panel; a fairing fitting 301 at
//!   (0.85, 1.5, 0). Single rollers on one spanwise line could not hold the panel's pitch
//!   about that line: with the tracks' along-track motion free and two actuators along x,
//!   the panel could pitch, yaw and roll along its tracks at once with no energy (a
//!   mechanism, which the solver's free-block check refuses).
//!   Retained `101:1 102:1 103:1 101:3 102:3 103:3 201:1 202:1 301:3`.
//! - two-track slat: chord 0.35 m (x -0.35..0), span 2.0 m (y 0..2.0); each track carries
//!   two rollers of the slat, 0.10 m apart along it: 101, 102 at y = 0.4 and 103, 104 at
//!   y = 1.6, x = -0.15 and -0.05, z = -0.05; actuator 201 at (-0.10, 1.0, -0.08). Retained
//!   `101:1 .. 104:1 101:3 .. 104:3 201:1` (x is the arc tracks' tangent at the retracted
//!   position). With one roller per track the slat would be statically determinate (every
//!   retained motion rigid, a zero matrix).
//!
//! Ours (not from the paper): the structure, the mesh, and which track holds the panel
//! spanwise: the middle track of the flap (roller 102) and both tracks of the slat (rollers
//! 101, 104), whose side faces hold the rollers' spanwise translation (the slat's one
//! actuator cannot stop it yawing: two holds at different chordwise stations do); the other
//! tracks let the panel slide spanwise (thermal expansion, wing bending), as is usual for
//! multi-track surfaces.

use super::FeError;
use super::frame::AL7050;
use super::panel::{Fitting, PanelModel, PanelStructure, condense};
use super::punch::punch;

/// The flap's structure (ours): 2.0 mm skins 0.10 m apart (11 % of the chord), 3.0 mm spar
/// webs at the leading and trailing edges, 1.5 mm rib webs.
pub const FLAP_STRUCTURE: PanelStructure = PanelStructure {
    skin_m: 2.0e-3,
    depth_m: 0.10,
    spar_web_m: 3.0e-3,
    rib_web_m: 1.5e-3,
};

/// The slat's structure (ours): 1.6 mm skins 0.05 m apart, 2.0 mm spar webs, 1.2 mm rib webs.
pub const SLAT_STRUCTURE: PanelStructure = PanelStructure {
    skin_m: 1.6e-3,
    depth_m: 0.05,
    spar_web_m: 2.0e-3,
    rib_web_m: 1.2e-3,
};

/// The three-track flap panel (layout above), mesh 4 x 20 divisions before the fitting
/// stations are placed.
pub fn three_track_flap() -> PanelModel {
    let mut m = PanelModel::bare((0.0, 0.9), (0.0, 3.0), (4, 20), AL7050, FLAP_STRUCTURE)
        .with_rollers_and_actuators(
            &[[0.45, 0.3, -0.12], [0.55, 1.5, -0.12], [0.45, 2.7, -0.12]],
            &[[0.25, 0.9, -0.15], [0.25, 2.1, -0.15]],
            1,
        );
    m.fittings.push(Fitting {
        grid: 301,
        at: [0.85, 1.5, 0.0],
        held: vec![],
    });
    m.retained.push((301, 3));
    m
}

/// The two-track slat panel (layout above), mesh 4 x 20 divisions.
pub fn slat_two_track() -> PanelModel {
    let mut m = PanelModel::bare((-0.35, 0.0), (0.0, 2.0), (4, 20), AL7050, SLAT_STRUCTURE)
        .with_rollers_and_actuators(
            &[
                [-0.15, 0.4, -0.05],
                [-0.05, 0.4, -0.05],
                [-0.15, 1.6, -0.05],
                [-0.05, 1.6, -0.05],
            ],
            &[[-0.10, 1.0, -0.08]],
            0,
        );
    // The second track's side faces hold its aft roller spanwise too: two holds at different
    // chordwise stations stop the slat yawing.
    m.fittings[3].held = vec![2];
    m
}

/// A four-track flap with two rollers on each outer track (6 rollers, 3 actuators), 3.6 m
/// span: the solver benchmark's larger panel (not shipped as an example).
pub fn four_track_six_rollers(actuators: &[[f64; 3]]) -> PanelModel {
    PanelModel::bare((0.0, 0.9), (0.0, 3.6), (4, 24), AL7050, FLAP_STRUCTURE)
        .with_rollers_and_actuators(
            &[
                [0.2, 0.2, -0.12],
                [0.7, 0.2, -0.12],
                [0.45, 1.3, -0.12],
                [0.45, 2.3, -0.12],
                [0.2, 3.4, -0.12],
                [0.7, 3.4, -0.12],
            ],
            actuators,
            2,
        )
}

/// The solver of an FE panel of `rollers` rollers and `actuators` actuators (its retained DOFs
/// in canonical order, any others condensed out) with the shipped flap's stroke (0.4 m in 21
/// steps to 22 deg, 20 kN of aerodynamic load at full deflection), linear contact of 2e8 N/m
/// and rolling friction 0.005: the benchmarks' larger panels. Panics on a model that is not
/// a valid panel (a benchmark's fixed input).
pub fn benchmark_solver(
    model: &PanelModel,
    rollers: usize,
    actuators: usize,
) -> crate::mechanism::PanelSolver {
    use crate::mechanism::{ContactLaw, Layout, PanelSolver, PanelStiffness, stroke_steps};
    let c = condense(model).expect("a deformable panel");
    let n = c.labels.len();
    let k = nalgebra::DMatrix::from_fn(n, n, |r, q| c.k[r][q]);
    let names = c.labels.iter().map(|(g, d)| format!("{g}:{d}")).collect();
    let layout = Layout {
        rollers,
        actuators,
        extras: n - 2 * rollers - actuators,
    };
    let (stiffness, _) = PanelStiffness::new(k, names, layout).expect("valid panel");
    PanelSolver::new(
        &stiffness,
        stroke_steps(0.4, 21, 22f64.to_radians(), 20e3),
        ContactLaw::Linear {
            stiffness_n_per_m: 2e8,
        },
        0.005,
    )
}

/// Entries below this fraction of the largest diagonal are round-off of exact zeros and are
/// not punched.
pub const DROP_BELOW: f64 = 1e-12;

/// The punch file of a model: comment cards saying what it is and how it was made, then
/// the matrix `KAAX` in N/m.
pub fn punch_file(model: &PanelModel, title: &str) -> Result<String, FeError> {
    let c = condense(model)?;
    let st = &model.structure;
    let fit = |f: &Fitting| {
        let held = if f.held.is_empty() {
            String::new()
        } else {
            let h: Vec<String> = f.held.iter().map(|c| c.to_string()).collect();
            format!(", holds component {}", h.join(", "))
        };
        format!(
            "  grid {} at ({}, {}, {}) m{held}",
            f.grid, f.at[0], f.at[1], f.at[2]
        )
    };
    let labels: Vec<String> = c.labels.iter().map(|(g, k)| format!("{g}:{k}")).collect();
    let mut comments = vec![
        format!("{title}: panel stiffness condensed to its attachment DOFs, N/m"),
        "Made by flapstack's panel FE model (src/fe/): a grillage of 3-D frame elements".into(),
        "(spars spanwise, ribs chordwise), rigid offset fittings, exact Guyan reduction".into(),
        "onto the retained DOFs. Regenerate: cargo run --example panel_fe".into(),
        format!(
            "Material aluminium 7050: E = {} GPa, G = {} GPa.",
            model.material.e_pa / 1e9,
            model.material.g_pa / 1e9
        ),
        format!(
            "Structure (ours): skins {} mm, depth {} m, spar webs {} mm, rib webs {} mm.",
            st.skin_m * 1e3,
            st.depth_m,
            st.spar_web_m * 1e3,
            st.rib_web_m * 1e3
        ),
        format!(
            "Panel x {}..{} m, y {}..{} m, z = 0; {} grid nodes, {} DOFs before reduction.",
            model.chord.0, model.chord.1, model.span.0, model.span.1, c.nodes, c.dofs
        ),
        "Fittings (rigid offsets to the panel node at the same x, y):".into(),
    ];
    comments.extend(model.fittings.iter().map(fit));
    comments.push(format!("Retained DOFs: {}", labels.join(" ")));
    comments.push("Components: 1 x (aft), 2 y (spanwise), 3 z (up).".into());
    comments.push(format!(
        "Lower triangle; entries below {DROP_BELOW:e} of the largest diagonal not punched."
    ));
    Ok(punch("KAAX", &c.labels, &c.k, &comments, DROP_BELOW))
}

/// The paper's Table 1 DOF names and the `GRID:COMPONENT` labels of its punch file: the
/// roller points 1..4 (component 1 along the track, `v`; component 3 normal, `w`) and the
/// actuator points 7 and 8 (component 1), after the paper's numbering.
pub const PAPER_LABELS: [(&str, (u32, u8)); 10] = [
    ("v1", (1, 1)),
    ("v2", (2, 1)),
    ("v3", (3, 1)),
    ("v4", (4, 1)),
    ("w1", (1, 3)),
    ("w2", (2, 3)),
    ("w3", (3, 3)),
    ("w4", (4, 3)),
    ("v7", (7, 1)),
    ("v8", (8, 1)),
];

/// The punch file of the paper's Table 1 (`assemblies/paper_table1_stiffness.pch`) from its
/// labelled CSV text (`assemblies/paper_table1_stiffness_kN_per_m.csv`), values in kN/m as
/// published.
pub fn paper_table1_punch(csv: &str) -> Result<String, String> {
    let mut lines = csv
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let header: Vec<&str> = lines
        .next()
        .ok_or("empty CSV")?
        .split(',')
        .skip(1)
        .collect();
    let mut labels = Vec::new();
    for h in &header {
        let (_, l) = PAPER_LABELS
            .iter()
            .find(|(n, _)| n == &h.trim())
            .ok_or_else(|| format!("`{h}` is not a Table 1 DOF"))?;
        labels.push(*l);
    }
    let mut k = Vec::new();
    for l in lines {
        let row: Result<Vec<f64>, _> = l.split(',').skip(1).map(|v| v.trim().parse()).collect();
        k.push(row.map_err(|e| format!("{l}: {e}"))?);
    }
    if k.len() != labels.len() || k.iter().any(|r| r.len() != labels.len()) {
        return Err("the CSV matrix is not square".into());
    }
    let names: Vec<String> = PAPER_LABELS
        .iter()
        .map(|(n, (g, c))| format!("{n} = {g}:{c}"))
        .collect();
    let comments = vec![
        "The paper's Table 1 (\"Design procedure for a Fowler flap mechanism\"): the panel".into(),
        "stiffness condensed to its 10 attachment DOFs, kN/m as published; the same matrix".into(),
        "as assemblies/paper_table1_stiffness_kN_per_m.csv. Labels (ours), after the paper's"
            .into(),
        "point numbers, component 1 along the track, 3 normal to it:".into(),
        names[..5].join(", "),
        names[5..].join(", "),
        "Regenerate: cargo run --example panel_fe".into(),
    ];
    Ok(punch("KAAX", &labels, &k, &comments, 0.0))
}
