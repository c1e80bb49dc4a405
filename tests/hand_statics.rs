//! Forces a stress engineer checks by hand, against values no code of the solver produced.
//!
//! - A statically determinate panel (the shipped three-track flap: three rollers off one line
//!   carry it out of plane, two actuators along the tracks and one spanwise hold in plane) under
//!   normal and along-track air load with one track turned: the actuator forces and roller
//!   reactions are those of rigid-body statics, six equilibrium equations of the rigid panel
//!   written here from the fitting coordinates of the FE model, whatever the panel's stiffness.
//! - The paper's Table 1 panel under its 20 kN air load with roller 1's track turned by
//!   -5..+5 deg, against an independent condensation of the whole matrix with the load on the
//!   panel transformed with the DOFs (`F' = T^t F`, the `T` of eq. 3): the actuator force is
//!   asymmetric in the sign of the turn.
//! - Clapeyron's theorem on random panels: at every step, twice the panel's strain energy is the
//!   work of the air load, the actuators and the roller reactions over the displacements they
//!   act through, with the free along-track DOFs recovered by a dense solve of the whole matrix.

use nalgebra::{DMatrix, DVector, Matrix6, Vector3, Vector6};

mod common;

/// The mechanism part of an assembly file read from the `assemblies/` folder (so a punch file
/// named there is found).
fn mechanism(toml: &str) -> flapstack::mechanism::Mechanism {
    let file = flapstack::input::parse(
        std::path::Path::new("assemblies/hand_statics.toml"),
        toml.to_string(),
    )
    .unwrap_or_else(|e| panic!("{e}\n{toml}"));
    file.mechanism.expect("mechanism")
}

/// The shipped three-track flap's panel, rigid contact, no clearance, no friction; the air load
/// `aero` (N) at full stroke with deflection `defl_deg`; track 1 turned by `theta_deg`; an
/// actuator limit far above every force.
fn three_track(aero: f64, defl_deg: f64, theta_deg: f64) -> String {
    common::three_track_flap(aero, defl_deg, theta_deg, "\"50 kN\"")
}

/// Rigid-body statics of the three-track flap: the forces (N) on the panel of rollers 1..3
/// (along each track's normal), actuators 1, 2 (along x) and the spanwise hold at roller 2,
/// for a load `(fx, fz)` (N) at each roller's fitting and track 1 turned by `theta` (rad).
fn statics(fx: f64, fz: f64, theta: f64) -> [f64; 6] {
    let model = flapstack::fe::shipped::three_track_flap();
    let at = |grid: u32| -> Vector3<f64> {
        let f = model.fittings.iter().find(|f| f.grid == grid).unwrap();
        Vector3::from(f.at)
    };
    let (s, c) = theta.sin_cos();
    // Track normals in (x, z): a track turned by theta in its (v, w) plane has its normal at
    // (sin theta, cos theta) (the unit vector of its turned w DOF, `u = T u'`).
    let unknowns = [
        (at(101), Vector3::new(s, 0.0, c)),
        (at(102), Vector3::z()),
        (at(103), Vector3::z()),
        (at(201), Vector3::x()),
        (at(202), Vector3::x()),
        (at(102), Vector3::y()),
    ];
    let mut a = Matrix6::zeros();
    for (j, (p, d)) in unknowns.iter().enumerate() {
        let m = p.cross(d);
        for r in 0..3 {
            a[(r, j)] = d[r];
            a[(3 + r, j)] = m[r];
        }
    }
    let mut b = Vector6::zeros();
    for g in [101, 102, 103] {
        let f = Vector3::new(fx, 0.0, fz);
        let m = at(g).cross(&f);
        for r in 0..3 {
            b[r] -= f[r];
            b[3 + r] -= m[r];
        }
    }
    let x = a
        .lu()
        .solve(&b)
        .expect("the rigid panel is statically determinate");
    std::array::from_fn(|i| x[i])
}

#[test]
fn determinate_panel_under_normal_air_load_with_a_turned_track_matches_rigid_body_statics() {
    // 8 kN normal air load per roller at zero deflection, track 1 turned by 5 deg: the turned
    // track cannot react the load's component along itself, so the actuators must.
    let mech = mechanism(&three_track(24e3, 0.0, 5.0));
    let (hist, _) = mech.solver().history(&mech.nominal());
    let full = hist.last().unwrap();
    let hand = statics(0.0, 8e3, 5f64.to_radians());
    // Rounding of a pencil: 1.036 kN and -0.345 kN on the actuators.
    assert!(
        (hand[3] - 1036.3).abs() < 1.0 && (hand[4] + 345.4).abs() < 1.0,
        "{hand:?}"
    );
    for a in 0..2 {
        let rel = (full.actuator_n[a] - hand[3 + a]).abs() / hand[3 + a].abs();
        assert!(
            rel < 5e-3,
            "actuator {}: solver {} N, statics {} N",
            a + 1,
            full.actuator_n[a],
            hand[3 + a]
        );
    }
    for i in 0..3 {
        let rel = (full.roller_normal_n[i] - hand[i]).abs() / hand[i].abs();
        assert!(
            rel < 5e-3,
            "roller {}: solver {} N, statics {} N",
            i + 1,
            full.roller_normal_n[i],
            hand[i]
        );
    }
    // Every step carries the load of its stroke fraction (the air load grows with it).
    for h in &hist {
        let frac = h.step as f64 / (hist.len() - 1) as f64;
        for a in 0..2 {
            assert!((h.actuator_n[a] - frac * hand[3 + a]).abs() < 5e-3 * hand[3 + a].abs());
        }
    }
    // With the track aligned the actuators carry nothing of a normal load.
    let aligned = mechanism(&three_track(24e3, 0.0, 0.0));
    let (hist0, _) = aligned.solver().history(&aligned.nominal());
    for a in 0..2 {
        assert!(hist0.last().unwrap().actuator_n[a].abs() < 1.0);
    }
}

#[test]
fn determinate_panel_under_along_track_and_normal_air_load_matches_rigid_body_statics() {
    // 30 kN at 20 deg deflection: along the panel -A/3, normal +N/3 at each roller.
    for theta_deg in [-4.0, 3.0] {
        let mech = mechanism(&three_track(30e3, 20.0, theta_deg));
        let (hist, _) = mech.solver().history(&mech.nominal());
        let full = hist.last().unwrap();
        let d = 20f64.to_radians();
        let hand = statics(
            -30e3 * d.sin() / 3.0,
            30e3 * d.cos() / 3.0,
            theta_deg.to_radians(),
        );
        for (k, v) in full
            .roller_normal_n
            .iter()
            .chain(full.actuator_n.iter())
            .enumerate()
        {
            let rel = (v - hand[k]).abs() / hand[k].abs();
            assert!(
                rel < 5e-3,
                "theta {theta_deg}: output {k}: {v} vs {}",
                hand[k]
            );
        }
    }
}

/// The paper's Table 1 matrix (N/m), symmetrised, over v1..v4, w1..w4, v7, v8.
fn table1() -> DMatrix<f64> {
    let text = std::fs::read_to_string("assemblies/paper_table1_stiffness_kN_per_m.csv").unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| {
            l.split(',')
                .skip(1)
                .map(|v| v.trim().parse::<f64>().unwrap() * 1e3)
                .collect()
        })
        .collect();
    let k = DMatrix::from_fn(10, 10, |r, c| rows[r][c]);
    (&k + k.transpose()) * 0.5
}

/// Rigid contact with no clearance: the roller normals held at zero, the actuators at the
/// stroke, the along-track DOFs free; the air load on the panel transformed with the DOFs.
/// Returns the forces on the prescribed DOFs (w1..w4, v7, v8), N.
fn independent_condensation(theta: f64, stroke: f64, along: f64, normal: f64) -> Vec<f64> {
    independent_condensation_rigged(theta, [stroke, stroke], along, normal)
}

/// [`independent_condensation`] with each actuator at its own displacement `a` (m).
fn independent_condensation_rigged(theta: f64, a: [f64; 2], along: f64, normal: f64) -> Vec<f64> {
    let mut t = DMatrix::<f64>::identity(10, 10);
    let (s, c) = theta.sin_cos();
    t[(0, 0)] = c;
    t[(4, 4)] = c;
    t[(0, 4)] = s;
    t[(4, 0)] = -s;
    let k = t.transpose() * table1() * &t;
    let mut f = DVector::zeros(10);
    for i in 0..4 {
        f[i] = -along / 4.0;
        f[4 + i] = normal / 4.0;
    }
    let f = t.transpose() * f;
    let ap = DVector::from_vec(vec![0.0, 0.0, 0.0, 0.0, a[0], a[1]]);
    let kuu = k.view((0, 0), (4, 4)).into_owned();
    let kup = k.view((0, 4), (4, 6)).into_owned();
    let kpu = k.view((4, 0), (6, 4)).into_owned();
    let kpp = k.view((4, 4), (6, 6)).into_owned();
    let fu = f.rows(0, 4).into_owned();
    let fp = f.rows(4, 6).into_owned();
    let x = kuu.lu().solve(&(fu - &kup * &ap)).unwrap();
    let r = kpu * x + kpp * ap - fp;
    r.iter().copied().collect()
}

fn paper(theta_deg: f64) -> String {
    paper_rigged(theta_deg, 0.0, "20 kN")
}

/// The paper's panel with actuator 2 rigged `delta_mm` off actuator 1 and the air load `aero`.
fn paper_rigged(theta_deg: f64, delta_mm: f64, aero: &str) -> String {
    format!(
        r#"[assembly]
name = "hand_statics"

[mechanism]
stiffness = {{ csv = "paper_table1_stiffness_kN_per_m.csv", unit = "kN/m" }}
stroke = "0.4 m"
steps = 5
deflection_at_full_stroke = "22 deg"
aero_load = "{aero}"
contact = {{ model = "rigid" }}
clearance = "0 mm"
friction = 0.0
actuator_limit = "50 kN"
misalign = ["{theta_deg} deg", "0 deg", "0 deg", "0 deg"]
actuator_offset = ["0 mm", "{delta_mm} mm"]
"#
    )
}

#[test]
fn paper_panel_under_air_load_is_asymmetric_in_the_sign_of_the_turn() {
    let mut v7 = Vec::new();
    for theta_deg in [-5.0, -2.5, -1.0, 0.0, 1.0, 2.5, 5.0] {
        let mech = mechanism(&paper(theta_deg));
        let (hist, _) = mech.solver().history(&mech.nominal());
        for h in &hist {
            let load = 20e3 * h.stroke_m / 0.4;
            let (along, normal) = (load * h.deflection_rad.sin(), load * h.deflection_rad.cos());
            let r = independent_condensation(theta_deg.to_radians(), h.stroke_m, along, normal);
            let scale = r.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for i in 0..4 {
                assert!(
                    (h.roller_normal_n[i] - r[i]).abs() < 1e-6 * scale,
                    "theta {theta_deg} step {} roller {}: {} vs {}",
                    h.step,
                    i + 1,
                    h.roller_normal_n[i],
                    r[i]
                );
            }
            for a in 0..2 {
                assert!(
                    (h.actuator_n[a] - r[4 + a]).abs() < 1e-6 * scale,
                    "theta {theta_deg} step {} actuator {}: {} vs {}",
                    h.step,
                    a + 1,
                    h.actuator_n[a],
                    r[4 + a]
                );
            }
        }
        v7.push(hist.last().unwrap().actuator_n[0]);
    }
    // +5 deg and -5 deg: 5.34 and 4.34 kN on v7 (the normal load's part along the turned
    // track, 20 kN cos 22 deg / 4 sin 5 deg = 0.40 kN, adds to or takes from the along-track
    // air load and the misalignment's own force, which is even in the turn).
    assert!((v7[6] - 5340.0).abs() < 5.0, "{v7:?}");
    assert!((v7[0] - 4341.0).abs() < 5.0, "{v7:?}");
    assert!(v7[6] - v7[0] > 900.0);
}

/// A random positive definite panel of `n` rollers and `m` actuators, as an inline matrix.
fn random_panel(n: usize, m: usize, seed: u64) -> (DMatrix<f64>, Vec<f64>, String) {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
    let d = 2 * n + m;
    let b = DMatrix::from_fn(d + 2, d, |_, _| rng.random_range(-1.0..1.0) * 300.0);
    let mut k = b.transpose() * &b;
    for i in 0..d {
        k[(i, i)] += 1e4;
    }
    let k = k.map(|x| format!("{x:e}").parse::<f64>().unwrap());
    let mis: Vec<f64> = (0..n).map(|_| rng.random_range(-4.0..4.0)).collect();
    let off: Vec<f64> = (0..n).map(|_| rng.random_range(-0.3..0.3)).collect();
    let cl: Vec<f64> = (0..n).map(|_| rng.random_range(0.05..0.4)).collect();
    let names: Vec<String> = (0..n)
        .map(|i| format!("\"v{i}\""))
        .chain((0..n).map(|i| format!("\"w{i}\"")))
        .chain((0..m).map(|j| format!("\"a{j}\"")))
        .collect();
    let rows: Vec<String> = (0..d)
        .map(|r| {
            let row: Vec<String> = (0..d).map(|c| format!("{:e}", k[(r, c)])).collect();
            format!("  [{}],", row.join(", "))
        })
        .collect();
    let list = |v: &[f64], u: &str| {
        v.iter()
            .map(|x| format!("\"{x} {u}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let toml = format!(
        r#"[assembly]
name = "hand_statics"

[mechanism]
roller_along = [{along}]
roller_normal = [{normal}]
actuators = [{act}]
stroke = "0.3 m"
steps = 9
deflection_at_full_stroke = "25 deg"
aero_load = "9 kN"
contact = {{ model = "linear", stiffness = "3e6 N/m" }}
friction = 0.0
actuator_limit = "50 kN"
misalign = [{mis}]
offset = [{off}]
clearance = [{cl}]

[mechanism.stiffness]
unit = "N/m"
dofs = [{dofs}]
rows = [
{rows}
]
"#,
        along = names[..n].join(", "),
        normal = names[n..2 * n].join(", "),
        act = names[2 * n..].join(", "),
        mis = list(&mis, "deg"),
        off = list(&off, "mm"),
        cl = list(&cl, "mm"),
        dofs = names.join(", "),
        rows = rows.join("\n"),
    );
    (k, mis.iter().map(|t| t.to_radians()).collect(), toml)
}

#[test]
fn clapeyron_work_balance_holds_at_every_step_on_random_panels() {
    let mut checked = 0;
    for (n, m, seed) in [(2, 1, 3), (3, 2, 5), (4, 2, 7), (5, 3, 11), (7, 4, 13)] {
        let (k, mis, toml) = random_panel(n, m, seed);
        let mech = mechanism(&toml);
        let d = 2 * n + m;
        let mut t = DMatrix::<f64>::identity(d, d);
        for i in 0..n {
            let (s, c) = mis[i].sin_cos();
            t[(i, i)] = c;
            t[(n + i, n + i)] = c;
            t[(i, n + i)] = s;
            t[(n + i, i)] = -s;
        }
        let kt = t.transpose() * &k * &t;
        let (hist, _) = mech.solver().history(&mech.nominal());
        for h in &hist {
            let load = 9e3 * h.stroke_m / 0.3;
            let (along, normal) = (load * h.deflection_rad.sin(), load * h.deflection_rad.cos());
            let mut f = DVector::zeros(d);
            for i in 0..n {
                f[i] = -along / n as f64;
                f[n + i] = normal / n as f64;
            }
            let f = t.transpose() * f;
            // The prescribed DOFs where the solver put them; the free ones from the full matrix.
            let mut u = DVector::zeros(d);
            for i in 0..n {
                u[n + i] = h.roller_position_m[i];
            }
            for j in 0..m {
                u[2 * n + j] = h.stroke_m;
            }
            let kuu = kt.view((0, 0), (n, n)).into_owned();
            let kup = kt.view((0, n), (n, n + m)).into_owned();
            let p = u.rows(n, n + m).into_owned();
            let x = kuu
                .lu()
                .solve(&(f.rows(0, n).into_owned() - kup * p))
                .unwrap();
            for i in 0..n {
                u[i] = x[i];
            }
            let energy2 = (u.transpose() * &kt * &u)[(0, 0)];
            let mut work = (f.transpose() * &u)[(0, 0)];
            for i in 0..n {
                work += h.roller_normal_n[i] * h.roller_position_m[i];
            }
            for j in 0..m {
                work += h.actuator_n[j] * h.stroke_m;
            }
            let scale = energy2.abs().max(1e-3);
            assert!(
                (energy2 - work).abs() < 1e-7 * scale,
                "{n}x{m} step {}: 2U = {energy2} J, work = {work} J",
                h.step
            );
            checked += usize::from(energy2 > 1e-3);
        }
    }
    assert!(checked > 20, "too few loaded steps: {checked}");
}

#[test]
fn actuators_rigged_apart_fight_as_the_condensed_panel_says() {
    // Actuator 2 rigged 0.5 mm and 1.0 mm long against actuator 1, tracks aligned, no air load:
    // the actuators fight through the panel, F = S_aa d, equal and opposite up to the
    // published table's rigid-body residual, the same at every stroke, linear in the offset.
    let mut fight = Vec::new();
    for delta_mm in [0.5, 1.0] {
        let mech = mechanism(&paper_rigged(0.0, delta_mm, "0 kN"));
        let (hist, _) = mech.solver().history(&mech.nominal());
        for h in &hist {
            let r = independent_condensation_rigged(
                0.0,
                [h.stroke_m, h.stroke_m + delta_mm * 1e-3],
                0.0,
                0.0,
            );
            for a in 0..2 {
                assert!(
                    (h.actuator_n[a] - r[4 + a]).abs() < 1e-6 * r[4 + a].abs().max(1.0),
                    "delta {delta_mm} mm step {}: actuator {} {} vs {}",
                    h.step,
                    a + 1,
                    h.actuator_n[a],
                    r[4 + a]
                );
            }
        }
        let first = hist.first().unwrap();
        let last = hist.last().unwrap();
        // The aligned panel's residual at 0.4 m is about 50 N per actuator; the fight is the
        // difference from the unrigged stroke.
        let f2 = first.actuator_n[1];
        assert!((last.actuator_n[1] - f2).abs() < 60.0);
        assert!(
            (first.actuator_n[0] + f2).abs() < 1e-3 * f2.abs(),
            "{first:?}"
        );
        fight.push(f2);
    }
    // Closed form: the condensed actuator block of Table 1 times the offset, 0.5 mm at
    // S_aa[1][1] (independent condensation above), and twice that at 1 mm.
    assert!((fight[1] - 2.0 * fight[0]).abs() < 1e-9 * fight[1].abs());
    assert!(
        fight[0] > 1e3,
        "a 0.5 mm rigging offset fights with {} N",
        fight[0]
    );
}

#[test]
fn a_slat_track_with_two_rollers_turns_as_one() {
    let file = flapstack::input::load(std::path::Path::new("assemblies/slat_two_track.toml"))
        .expect("the shipped slat");
    let coupling = file.coupling.as_ref().expect("coupled");
    // The in-flight misalignment turns both rollers of track 1.
    assert_eq!(
        coupling.map.flight.as_ref().map(|f| f.0.clone()),
        Some(vec![0, 1])
    );
    let mech = file.mechanism.as_ref().unwrap();
    assert_eq!(mech.track_rollers(0), vec![0, 1]);
    let solver = mech.solver();
    let mut x = mech.nominal();
    x.clearance_m = flapstack::mechanism::PerRoller::zeros(4);
    let base = solver.solve(&x).max_actuator_force_n;
    let theta = 0.5f64.to_radians();
    let mut track = x;
    track.misalign_rad[0] = theta;
    track.misalign_rad[1] = theta;
    let mut rack = x;
    rack.misalign_rad[0] = theta;
    let turned = solver.solve(&track).max_actuator_force_n;
    let racked = solver.solve(&rack).max_actuator_force_n;
    // Turning a whole carriage is a rigid motion of the slat about the other track: the force
    // moves by the air load's part along the turned track alone, the normal load of its two
    // rollers (N / 2 at full deployment, 7 kN cos 20 deg) times the sine of the track's local
    // turn there (theta cos(s / R) on the arc, s = 0.25 m, R = 1.2 m). Turning one roller of
    // it racks the carriage against the panel's stiffness.
    let along = 7e3 * 20f64.to_radians().cos() / 2.0 * (theta * (0.25f64 / 1.2).cos()).sin();
    assert!(
        ((turned - base) - along).abs() < 0.03 * along,
        "aligned {base} N, track turned {turned} N: {} N against {along} N",
        turned - base
    );
    assert!(
        racked - base > 5.0 * along,
        "aligned {base} N, one roller turned {racked} N"
    );
}

#[test]
fn sampled_air_load_and_friction_reach_the_solver_as_the_files_values_would() {
    let base = std::fs::read_to_string("assemblies/fowler_flap.toml").unwrap();
    let with = |aero: &str, friction: &str| {
        base.replace("aero_load = \"20 kN\"", &format!("aero_load = \"{aero}\""))
            .replace("friction = 0.005", &format!("friction = {friction}"))
    };
    // The sampled inputs: a force measure for the air load, a dimensionless one for friction.
    let sampled = with("20 kN", "0.005").replace(
        "[mechanism.inputs]\n",
        "[mechanism.inputs]\naero_load = \"gust_load\"\nfriction = \"roller_friction\"\n",
    ) + r#"
[[variation]]
name = "gust"
kind = "scalar"
unit = "kN"
nominal = "20 kN"
value = "3 kN"

[[variation]]
name = "rolling"
kind = "scalar"
nominal = 0.005
value = 0.002

[[measure]]
name = "gust_load"
kind = "variation"
variation = "gust"
unit = "kN"

[[measure]]
name = "roller_friction"
kind = "variation"
variation = "rolling"
"#;
    let p = std::path::Path::new("assemblies/sampled.toml");
    let file = flapstack::input::parse(p, sampled).unwrap_or_else(|e| panic!("{e}"));
    let asm = file.assembly.as_ref().unwrap();
    let c = file.coupling.as_ref().unwrap();
    let mut s = asm.scratch();
    asm.set_nominal(&mut s);
    let mut meas = vec![0.0; asm.measures.len()];
    asm.evaluate(&mut s, &mut meas).unwrap();
    let drawn: Vec<f64> = asm.measures.iter().map(|m| m.drawn).collect();
    let k_gust = asm
        .measures
        .iter()
        .position(|m| m.name == "gust_load")
        .unwrap();
    let k_mu = asm
        .measures
        .iter()
        .position(|m| m.name == "roller_friction")
        .unwrap();
    meas[k_gust] = 26e3;
    meas[k_mu] = 0.011;
    let x = c.inputs(&meas, &drawn);
    assert!((x.aero_scale - 1.3).abs() < 1e-15);
    assert_eq!(x.friction, Some(0.011));
    // The same sample through a file that says 26 kN and 0.011 outright.
    let fixed = flapstack::input::parse(p, with("26 kN", "0.011")).unwrap();
    let cf = fixed.coupling.as_ref().unwrap();
    let mut xf = x;
    xf.aero_scale = 1.0;
    xf.friction = None;
    let (a, b) = (c.solver.solve(&x), cf.solver.solve(&xf));
    assert!(
        (a.max_actuator_force_n - b.max_actuator_force_n).abs() < 1e-9 * b.max_actuator_force_n,
        "{a:?} vs {b:?}"
    );
    // And the load matters: the sampled gust moves the force by about its along-track part,
    // (26 - 20) kN sin 22 deg over the two actuators.
    let mut x0 = x;
    x0.aero_scale = 1.0;
    x0.friction = None;
    let nominal = c.solver.solve(&x0).max_actuator_force_n;
    let gust = 6e3 * 22f64.to_radians().sin() / 2.0;
    let moved = a.max_actuator_force_n - nominal;
    assert!(
        (moved - gust).abs() < 0.2 * gust,
        "{moved} N against {gust} N"
    );
}
