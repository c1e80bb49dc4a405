//! The panel model against independent values: the reduction against the full model solved
//! with the retained DOFs prescribed, the rigid-body null space, symmetry and definiteness,
//! and the checks that refuse a singular interior or a determinate support.

use nalgebra::{DMatrix, DVector};

use super::*;
use crate::fe::shipped::{slat_two_track, three_track_flap};

fn sym_eigen(k: &[Vec<f64>]) -> Vec<f64> {
    let n = k.len();
    let m = DMatrix::from_fn(n, n, |i, j| 0.5 * (k[i][j] + k[j][i]));
    let mut ev: Vec<f64> = m.symmetric_eigen().eigenvalues.iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    ev
}

/// The retained-DOF pattern of a rigid motion about `c`: translation `t`, rotation `w`.
fn rigid_pattern(m: &PanelModel, c: [f64; 3], t: [f64; 3], w: [f64; 3]) -> Vec<f64> {
    m.retained
        .iter()
        .map(|&(g, comp)| {
            let f = m.fittings.iter().find(|f| f.grid == g).unwrap();
            let r = [f.at[0] - c[0], f.at[1] - c[1], f.at[2] - c[2]];
            let wr = [
                w[1] * r[2] - w[2] * r[1],
                w[2] * r[0] - w[0] * r[2],
                w[0] * r[1] - w[1] * r[0],
            ];
            match comp {
                1..=3 => t[comp as usize - 1] + wr[comp as usize - 1],
                _ => w[comp as usize - 4],
            }
        })
        .collect()
}

fn apply(k: &[Vec<f64>], q: &[f64]) -> Vec<f64> {
    k.iter()
        .map(|row| row.iter().zip(q).map(|(a, b)| a * b).sum())
        .collect()
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn stations_hold_every_fitting_coordinate() {
    let s = stations(0.0, 0.9, 4, &[0.45, 0.85, 0.3]);
    assert_eq!(s.first(), Some(&0.0));
    assert_eq!(s.last(), Some(&0.9));
    for r in [0.45, 0.85, 0.3] {
        assert!(s.contains(&r), "{s:?}");
    }
    assert!(s.windows(2).all(|w| w[1] > w[0]), "{s:?}");
    let b = tributary(&s);
    assert!((b.iter().sum::<f64>() - 0.9).abs() < 1e-12);
}

#[test]
fn flap_reduction_is_symmetric_semidefinite_with_five_rigid_body_modes() {
    let m = three_track_flap();
    let c = condense(&m).unwrap();
    let k = &c.k;
    let n = k.len();
    assert_eq!(n, 9);
    let big = k.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    for i in 0..n {
        for j in 0..n {
            assert!((k[i][j] - k[j][i]).abs() <= 1e-9 * big, "({i}, {j})");
        }
    }
    // Five rigid-body motions are left by the held spanwise DOF of roller 102: they store no
    // energy; the other four eigenvalues are clearly positive.
    let ev = sym_eigen(k);
    let top = ev[n - 1];
    assert!(ev[..5].iter().all(|e| e.abs() <= 1e-9 * top), "{ev:?}");
    assert!(ev[5..].iter().all(|e| *e >= 1e-6 * top), "{ev:?}");
    // The motions themselves, about the held fitting (so it does not move spanwise).
    let c102 = [0.45, 1.5, -0.12];
    let modes = [
        ("fore-aft translation", [1.0, 0.0, 0.0], [0.0; 3]),
        ("heave", [0.0, 0.0, 1.0], [0.0; 3]),
        ("roll", [0.0; 3], [1.0, 0.0, 0.0]),
        ("pitch", [0.0; 3], [0.0, 1.0, 0.0]),
        ("yaw", [0.0; 3], [0.0, 0.0, 1.0]),
    ];
    for (name, t, w) in modes {
        let q = rigid_pattern(&m, c102, t, w);
        let f = apply(k, &q);
        assert!(max_abs(&f) <= 1e-9 * top * max_abs(&q), "{name}: {f:?}");
    }
    // Heave and roll move only the normal DOFs (101:3 102:3 103:3 and 301:3).
    let roll = rigid_pattern(&m, c102, [0.0; 3], [1.0, 0.0, 0.0]);
    for (q, l) in roll.iter().zip(&m.retained) {
        assert_eq!(*q != 0.0, l.1 == 3 && l.0 != 102 && l.0 != 301, "{l:?}");
    }
    // A pattern that bends the panel spanwise (the middle roller down) stores energy.
    let mut bend = vec![0.0; n];
    bend[4] = 1e-3;
    let e: f64 = apply(k, &bend).iter().zip(&bend).map(|(a, b)| a * b).sum();
    assert!(e > 0.0);
}

#[test]
fn reduction_equals_the_full_model_with_the_retained_dofs_prescribed() {
    let mut m = three_track_flap();
    m.divisions = (2, 6);
    let c = condense(&m).unwrap();
    let (k, dofs) = assembled(&m).unwrap();
    let held: Vec<usize> = m
        .fittings
        .iter()
        .flat_map(|f| {
            let dofs = &dofs;
            f.held
                .iter()
                .map(move |&h| dofs.iter().position(|d| *d == (Some(f.grid), h)).unwrap())
        })
        .collect();
    let keep: Vec<usize> = (0..k.len()).filter(|d| !held.contains(d)).collect();
    let ret: Vec<usize> = m
        .retained
        .iter()
        .map(|&(g, comp)| {
            keep.iter()
                .position(|&d| dofs[d] == (Some(g), comp))
                .unwrap()
        })
        .collect();
    let n = keep.len();
    let kf = DMatrix::from_fn(n, n, |i, j| k[keep[i]][keep[j]]);
    // The full system with the retained rows replaced by "u_r = q": an LU solve.
    let mut a = kf.clone();
    for &r in &ret {
        for j in 0..n {
            a[(r, j)] = if j == r { 1.0 } else { 0.0 };
        }
    }
    let lu = a.lu();
    let big = c.k.iter().flatten().fold(0.0f64, |s, v| s.max(v.abs()));
    for trial in 0..3 {
        let q: Vec<f64> = (0..ret.len())
            .map(|i| ((i * 7 + trial * 3) % 11) as f64 * 1e-4 - 5e-4)
            .collect();
        let mut b = DVector::zeros(n);
        for (i, &r) in ret.iter().enumerate() {
            b[r] = q[i];
        }
        let u = lu.solve(&b).unwrap();
        let f = &kf * &u;
        let want = apply(&c.k, &q);
        for (i, &r) in ret.iter().enumerate() {
            assert!(
                (f[r] - want[i]).abs() <= 1e-8 * big * max_abs(&q),
                "trial {trial}, {:?}: {} vs {}",
                m.retained[i],
                f[r],
                want[i]
            );
        }
        // The interior is in equilibrium (no force where nothing is prescribed).
        for d in 0..n {
            if !ret.contains(&d) {
                assert!(f[d].abs() <= 1e-8 * big * max_abs(&q));
            }
        }
    }
}

#[test]
fn a_panel_free_to_slide_spanwise_is_refused() {
    let mut m = three_track_flap();
    for f in &mut m.fittings {
        f.held.clear();
    }
    let e = condense(&m).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, FeError::RigidBodyMode(_)), "{msg}");
    assert!(msg.contains("translation y 1.000"), "{msg}");
    assert!(!msg.contains("translation x"), "{msg}");
}

#[test]
fn the_two_track_slat_on_four_rollers_deforms_and_one_roller_per_track_would_not() {
    // Four rollers (two per track) and one actuator: 9 retained DOFs; the side faces of both
    // tracks hold the slat spanwise and in yaw, leaving 4 rigid motions (fore-aft, heave,
    // roll, pitch) that store no energy, and 5 deformation modes.
    let c = condense(&slat_two_track()).unwrap();
    let n = c.k.len();
    assert_eq!(n, 9);
    let ev = sym_eigen(&c.k);
    let top = ev[n - 1];
    assert!(ev[..4].iter().all(|e| e.abs() <= 1e-9 * top), "{ev:?}");
    assert!(ev[4..].iter().all(|e| *e >= 1e-9 * top), "{ev:?}");
    // With one roller per track every retained motion is rigid: refused.
    let one = PanelModel::bare(
        (-0.35, 0.0),
        (0.0, 2.0),
        (4, 20),
        crate::fe::frame::AL7050,
        crate::fe::shipped::SLAT_STRUCTURE,
    )
    .with_rollers_and_actuators(
        &[[-0.10, 0.4, -0.05], [-0.10, 1.6, -0.05]],
        &[[-0.10, 1.0, -0.08]],
        0,
    );
    match condense(&one).unwrap_err() {
        FeError::NoDeformation {
            retained,
            modes,
            largest,
        } => {
            assert_eq!((retained, modes), (5, 5));
            assert!(largest < 1e-12, "{largest}");
        }
        e => panic!("{e}"),
    }
}

#[test]
fn six_rollers_and_three_actuators() {
    // A four-track flap with two rollers on each outer track.
    let m = crate::fe::shipped::four_track_six_rollers(&[
        [0.45, 0.75, -0.15],
        [0.45, 1.8, -0.15],
        [0.45, 2.85, -0.15],
    ]);
    let c = condense(&m).unwrap();
    assert_eq!(c.labels.len(), 15);
    assert_eq!(c.labels[..3], [(101, 1), (102, 1), (103, 1)]);
    assert_eq!(c.labels[6], (101, 3));
    assert_eq!(c.labels[12..], [(201, 1), (202, 1), (203, 1)]);
    let ev = sym_eigen(&c.k);
    let top = ev[14];
    assert!(ev[..5].iter().all(|e| e.abs() <= 1e-9 * top), "{ev:?}");
    assert!(ev[5..].iter().all(|e| *e >= 1e-7 * top), "{ev:?}");
}

#[test]
fn invalid_models_are_refused_with_the_reason() {
    let mut m = three_track_flap();
    m.fittings[0].at[1] = 3.5;
    assert!(
        condense(&m)
            .unwrap_err()
            .to_string()
            .contains("not over the panel")
    );
    let mut m = three_track_flap();
    m.retained.push((999, 1));
    assert!(
        condense(&m)
            .unwrap_err()
            .to_string()
            .contains("999:1 names no fitting")
    );
    let mut m = three_track_flap();
    m.retained.push((102, 2));
    assert!(
        condense(&m)
            .unwrap_err()
            .to_string()
            .contains("both retained and held")
    );
    let mut m = three_track_flap();
    m.fittings[5].at = [0.45, 0.3, 0.0];
    assert!(
        condense(&m)
            .unwrap_err()
            .to_string()
            .contains("same panel node")
    );
}
