//! The panel stiffness checked as a stress engineer would: panels that are mechanisms are
//! refused with the DOFs of their zero mode and its likely cause, statically determinate layouts
//! are said to be one, and matrix read errors name the DOF and the file line.
//!
//! The panels come from flapstack's own FE model (`src/fe/`), punched as an FE program would,
//! or from the paper's Table 1 punch; the independent values are the rigid-body counts of each
//! layout and a direct Schur complement of the matrix as read.

use std::path::{Path, PathBuf};

use flapstack::fe::shipped::{FLAP_STRUCTURE, punch_file};
use flapstack::fe::{AL7050, PanelModel};
use flapstack::input::load;
use nalgebra::DMatrix;

mod cli_common;
use cli_common::{exec, root, s};

/// A mechanism-only assembly over `pch` with the given role lists.
fn assembly(pch: &str, along: &[&str], normal: &[&str], actuators: &[&str]) -> String {
    let list = |l: &[&str]| {
        l.iter()
            .map(|s| format!("\"{s}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "[assembly]\nname = \"case\"\n\n[mechanism]\n\
         stiffness = {{ dmig = \"{pch}\", matrix = \"KAAX\", unit = \"N/m\" }}\n\
         roller_along = [{}]\nroller_normal = [{}]\nactuators = [{}]\n\
         stroke = \"0.4 m\"\nsteps = 5\nactuator_limit = \"5 kN\"\n",
        list(along),
        list(normal),
        list(actuators)
    )
}

fn write(dir: &Path, pch_name: &str, pch: &str, toml: &str) -> PathBuf {
    std::fs::write(dir.join(pch_name), pch).unwrap();
    let p = dir.join("case.toml");
    std::fs::write(&p, toml).unwrap();
    p
}

/// A flat flap 0.9 m x 3.0 m with single rollers at the given points and two actuators at the
/// front spar, roller 2 held spanwise: the FE model's punch file.
fn flap_punch(rollers: &[[f64; 3]]) -> String {
    let m = PanelModel::bare((0.0, 0.9), (0.0, 3.0), (4, 20), AL7050, FLAP_STRUCTURE)
        .with_rollers_and_actuators(rollers, &[[0.25, 0.9, -0.15], [0.25, 2.1, -0.15]], 1);
    punch_file(&m, "test flap").unwrap()
}

#[test]
fn three_collinear_rollers_are_refused_as_a_mechanism_naming_their_along_track_dofs() {
    // Three rollers on the spanwise line x = 0.45 m: with the roller normals and the actuators
    // held the panel still turns about that line, moving the rollers along their tracks (the
    // axles sit 0.12 m below the panel, the actuator lugs 0.15 m: turning about the lugs' line
    // moves the axles 0.03 m per radian and the lugs not at all).
    let dir = tempfile::tempdir().unwrap();
    let pch = flap_punch(&[[0.45, 0.3, -0.12], [0.45, 1.5, -0.12], [0.45, 2.7, -0.12]]);
    let toml = assembly(
        "line.pch",
        &["101:1", "102:1", "103:1"],
        &["101:3", "102:3", "103:3"],
        &["201:1", "202:1"],
    );
    let p = write(dir.path(), "line.pch", &pch, &toml);
    let e = load(&p).map(|_| ()).expect_err("a mechanism").to_string();
    assert!(e.contains("the panel is a mechanism"), "{e}");
    assert!(e.contains("mechanism.stiffness"), "{e}");
    for dof in ["101:1", "102:1", "103:1"] {
        assert!(e.contains(dof), "{dof} not named: {e}");
    }
    assert!(e.contains("rollers on one line"), "{e}");
    // The same rollers with the middle one 0.1 m aft (the shipped flap's layout) are accepted.
    let pch = flap_punch(&[[0.45, 0.3, -0.12], [0.55, 1.5, -0.12], [0.45, 2.7, -0.12]]);
    let p = write(dir.path(), "line.pch", &pch, &toml);
    load(&p).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn an_actuator_left_out_of_actuators_is_refused_naming_it() {
    // The shipped three-track flap's panel with only actuator 201 held: 202:1 is then a free
    // extra DOF, and the panel yaws about the vertical through (x 0.55 m, y 0.9 m), where
    // actuator 201's line meets the spanwise hold's, sliding the rollers and 202:1 along x.
    let dir = tempfile::tempdir().unwrap();
    let pch =
        std::fs::read_to_string(root().join("assemblies/three_track_flap_panel.pch")).unwrap();
    let toml = assembly(
        "t3.pch",
        &["101:1", "102:1", "103:1"],
        &["101:3", "102:3", "103:3"],
        &["201:1"],
    );
    let p = write(dir.path(), "t3.pch", &pch, &toml);
    let e = load(&p).map(|_| ()).expect_err("a mechanism").to_string();
    assert!(e.contains("the panel is a mechanism"), "{e}");
    assert!(e.contains("202:1"), "{e}");
    assert!(e.contains("name it in `actuators`"), "{e}");
    // Both actuators named: the shipped panel, accepted (and statically determinate).
    let toml = toml.replace(
        "actuators = [\"201:1\"]",
        "actuators = [\"201:1\", \"202:1\"]",
    );
    let p = write(dir.path(), "t3.pch", &pch, &toml);
    let a = load(&p).unwrap_or_else(|e| panic!("{e}"));
    let m = a.mechanism.as_ref().expect("a mechanism");
    assert!(m.spec().stiffness.is_statically_determinate());
}

/// The roller-normal block of the stiffness condensed to the roller normals and the actuators
/// (along-track DOFs and extras free), by a plain inverse of the free block.
fn sww(k: &DMatrix<f64>, rollers: usize, actuators: usize) -> DMatrix<f64> {
    let n = k.nrows();
    let free: Vec<usize> = (0..rollers).chain(2 * rollers + actuators..n).collect();
    let held: Vec<usize> = (rollers..2 * rollers + actuators).collect();
    let sub = |r: &[usize], c: &[usize]| DMatrix::from_fn(r.len(), c.len(), |i, j| k[(r[i], c[j])]);
    let kff = sub(&free, &free).try_inverse().unwrap();
    let s = sub(&held, &held) - sub(&held, &free) * kff * sub(&free, &held);
    s.view((0, 0), (rollers, rollers)).into_owned()
}

#[test]
fn a_three_track_flap_on_single_rollers_is_statically_determinate_and_said_to_be() {
    // Three roller normals, two actuators and one spanwise hold: six supports for the six
    // rigid-body motions, so every roller-normal motion with the actuators held is rigid.
    let a = load(&root().join("assemblies/three_track_flap.toml")).unwrap();
    let m = a.mechanism.as_ref().unwrap();
    let st = &m.spec().stiffness;
    assert!(st.is_statically_determinate(), "{:?}", st.diagnostics());
    let s = sww(st.matrix(), 3, 2);
    let kmax = st.diagnostics().max_abs_entry_n_per_m;
    // Independently: S_ww is zero to the punch's ten digits.
    assert!(s.amax() < 1e-6 * kmax, "{s} against {kmax}");
    assert!(
        a.warnings
            .iter()
            .any(|w| w.message.contains("statically determinate layout")),
        "{:?}",
        a.warnings
    );
    // The slat carries two rollers on each track (four normals, one actuator, two spanwise
    // holds: seven supports): redundant, S_ww is a real stiffness.
    let a = load(&root().join("assemblies/slat_two_track.toml")).unwrap();
    let st = &a.mechanism.as_ref().unwrap().spec().stiffness;
    assert!(!st.is_statically_determinate(), "{:?}", st.diagnostics());
    let s = sww(st.matrix(), 4, 1);
    assert!(
        s.amax() > 1e-3 * st.diagnostics().max_abs_entry_n_per_m,
        "{s}"
    );
    assert!((st.diagnostics().sww_max_n_per_m / s.amax() - 1.0).abs() < 1e-6);
}

/// The Table 1 punch with the column card of `label` and its entries removed.
fn without_column(pch: &str, grid: u32, comp: u8) -> String {
    let mut out = String::new();
    let mut skip = false;
    for line in pch.lines() {
        if line.starts_with("DMIG*") {
            let g: u32 = line[24..40].trim().parse().unwrap();
            let c: u8 = line[40..56].trim().parse().unwrap();
            skip = (g, c) == (grid, comp);
        } else if !line.starts_with('*') {
            skip = false;
        }
        if !skip {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

#[test]
fn a_missing_column_names_its_dof_and_the_header_line() {
    let dir = tempfile::tempdir().unwrap();
    let pch =
        std::fs::read_to_string(root().join("assemblies/paper_table1_stiffness.pch")).unwrap();
    let toml = assembly(
        "t1.pch",
        &["1:1", "2:1", "3:1", "4:1"],
        &["1:3", "2:3", "3:3", "4:3"],
        &["7:1", "8:1"],
    )
    .replace("unit = \"N/m\"", "unit = \"kN/m\"");
    // Column 4:3 gone: its diagonal is missing while earlier columns still couple it.
    let cut = without_column(&pch, 4, 3);
    assert!(cut.len() < pch.len());
    let p = write(dir.path(), "t1.pch", &cut, &toml);
    let e = load(&p).map(|_| ()).expect_err("no diagonal").to_string();
    let header = cut.lines().position(|l| l.starts_with("DMIG ")).unwrap() + 1;
    assert!(e.contains(&format!("t1.pch:{header}:")), "{e}");
    assert!(e.contains("DOF 4:3"), "{e}");
    assert!(e.contains("no column card"), "{e}");
    // The last column (8:1, its diagonal only in a lower triangle) gone: the diagonal entry of
    // 8:1 is missing, named with the line of the header.
    let cut = without_column(&pch, 8, 1);
    let p = write(dir.path(), "t1.pch", &cut, &toml);
    let e = load(&p).map(|_| ()).expect_err("no diagonal").to_string();
    assert!(e.contains("DOF 8:1"), "{e}");
    // A column card with its diagonal entry gone (the entries below it kept).
    let lines: Vec<&str> = pch.lines().collect();
    let col = lines
        .iter()
        .position(|l| l.starts_with("DMIG*") && l[24..40].trim() == "2" && l[40..56].trim() == "3")
        .unwrap();
    let mut cut: Vec<&str> = lines.clone();
    cut.remove(col + 1);
    let p = write(dir.path(), "t1.pch", &(cut.join("\n") + "\n"), &toml);
    let e = load(&p).map(|_| ()).expect_err("no diagonal").to_string();
    assert!(e.contains(&format!("t1.pch:{}:", col + 1)), "{e}");
    assert!(e.contains("DOF 2:3"), "{e}");
    assert!(e.contains("its column card"), "{e}");
}

#[test]
fn a_punch_beyond_the_dof_limit_is_refused_before_it_is_allocated() {
    let n = flapstack::mechanism::stiffness::MAX_MATRIX_DOFS + 1;
    let mut pch = String::from("DMIG    KAAX           0       6       2       0\n");
    for g in 1..=n {
        pch.push_str(&format!(
            "DMIG*   KAAX            {g:>16}{:>16}\n*       {g:>16}{:>16}{:>16}\n",
            1, 1, "1.0D+06"
        ));
    }
    let dir = tempfile::tempdir().unwrap();
    let toml = assembly("big.pch", &["1:1"], &["2:1"], &["3:1"]);
    let p = write(dir.path(), "big.pch", &pch, &toml);
    let e = load(&p).map(|_| ()).expect_err("too big").to_string();
    assert!(e.contains("big.pch:1:"), "{e}");
    assert!(e.contains(&format!("has {n} DOFs")), "{e}");
    assert!(e.contains("at most"), "{e}");
}

#[test]
fn an_entry_near_the_top_of_the_double_range_is_refused_by_check() {
    let dir = tempfile::tempdir().unwrap();
    let pch =
        std::fs::read_to_string(root().join("assemblies/paper_table1_stiffness.pch")).unwrap();
    let toml = assembly(
        "t1.pch",
        &["1:1", "2:1", "3:1", "4:1"],
        &["1:3", "2:3", "3:3", "4:3"],
        &["7:1", "8:1"],
    );
    // v1's diagonal at 1.0e308 N/m: finite, but the sums of symmetrisation overflow.
    let line = pch
        .lines()
        .position(|l| l.contains("6.292520000D+04"))
        .unwrap();
    let big = pch.replacen(" 6.292520000D+04", " 1.00000000D+308", 1);
    let p = write(dir.path(), "t1.pch", &big, &toml);
    let out = exec(&["check", s(&p)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "accepted: {stderr}");
    assert_ne!(out.status.code(), Some(101), "{stderr}");
    assert!(
        stderr.contains(&format!("t1.pch:{}:", line + 1)),
        "{stderr}"
    );
    assert!(stderr.contains("mechanism.stiffness"), "{stderr}");
    assert!(
        stderr.contains("beyond any structure's stiffness"),
        "{stderr}"
    );
}
