//! The force solver on panels of any size against an independent dense reference.
//!
//! Each case is a random positive definite stiffness over N rollers, M actuators and E extra
//! DOFs, written as an inline matrix in a shuffled DOF order and read through the assembly
//! reader (so the roles, the reordering and the load-time condensation of the extras are
//! exercised too). The reference works on the whole matrix, without any condensation: it
//! rotates the full matrix (paper eq. 3) and the aerodynamic load on the panel with it
//! (`F' = T^t F`), prescribes the actuators, and finds the contact state
//! by trying every combination of free / lower face / upper face per roller with a straight
//! nalgebra solve of the full system, keeping the one whose positions satisfy it. The solver
//! (condensation, active set, affine maps) must agree with it at every stroke step.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, RngExt, SeedableRng};

struct Case {
    rollers: usize,
    actuators: usize,
    extras: usize,
    steps: usize,
    seed: u64,
}

struct Panel {
    /// Full matrix in canonical order (along, normal, actuators, extras), N/m.
    k: DMatrix<f64>,
    misalign: Vec<f64>,
    offset: Vec<f64>,
    clearance: Vec<f64>,
    weights: Vec<f64>,
    scale: f64,
    toml: String,
}

const KC: f64 = 5e8; // contact stiffness, N/m
const STROKE: f64 = 0.3; // m
const DEFL_DEG: f64 = 20.0;
const AERO: f64 = 8e3; // N

fn names(c: &Case) -> Vec<String> {
    let mut v: Vec<String> = (1..=c.rollers).map(|i| format!("a{i}")).collect();
    v.extend((1..=c.rollers).map(|i| format!("n{i}")));
    v.extend((1..=c.actuators).map(|j| format!("act{j}")));
    v.extend((1..=c.extras).map(|e| format!("x{e}")));
    v
}

fn quoted(v: &[String]) -> String {
    v.iter()
        .map(|s| format!("\"{s}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

fn list(v: &[f64], unit: &str) -> String {
    v.iter()
        .map(|x| format!("\"{x:e} {unit}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

fn panel(c: &Case) -> Panel {
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(c.seed);
    let d = 2 * c.rollers + c.actuators + c.extras;
    // K = B^t B + a small diagonal: symmetric positive definite, every block coupled.
    let b = DMatrix::from_fn(d + 3, d, |_, _| rng.random_range(-1.0..1.0) * 300.0);
    let mut k = b.transpose() * &b;
    for i in 0..d {
        k[(i, i)] += 1e4;
    }
    // Print and read back through the file, so the solver and the reference see one matrix.
    let k = k.map(|x| format!("{x:e}").parse::<f64>().unwrap());
    let n = c.rollers;
    let misalign: Vec<f64> = (0..n).map(|_| rng.random_range(-4.0..4.0)).collect();
    let offset: Vec<f64> = (0..n).map(|_| rng.random_range(-0.4..0.4)).collect();
    let clearance: Vec<f64> = (0..n).map(|_| rng.random_range(0.05..0.5)).collect();
    let weights: Vec<f64> = (0..n).map(|_| rng.random_range(0.2..1.0)).collect();
    let scale = rng.random_range(0.7..1.3);
    let all = names(c);
    let mut order: Vec<usize> = (0..d).collect();
    for i in (1..d).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
    let rows: Vec<String> = order
        .iter()
        .map(|&r| {
            let row: Vec<String> = order
                .iter()
                .map(|&cc| format!("{:e}", k[(r, cc)]))
                .collect();
            format!("  [{}],", row.join(", "))
        })
        .collect();
    let dofs: Vec<String> = order.iter().map(|&i| all[i].clone()).collect();
    let toml = format!(
        r#"[assembly]
name = "random_panel"

[mechanism]
stroke = "{STROKE} m"
steps = {steps}
deflection_at_full_stroke = "{DEFL_DEG} deg"
aero_load = "{AERO} N"
contact = {{ model = "linear", stiffness = "{KC:e} N/m" }}
friction = 0.0
actuator_limit = "5 kN"
stiffness_scale = {scale:e}
roller_along = [{along}]
roller_normal = [{normal}]
actuators = [{act}]
misalign = [{mis}]
offset = [{off}]
clearance = [{cl}]
aero_weights = [{w}]

[mechanism.stiffness]
unit = "N/m"
dofs = [{dofs}]
rows = [
{rows}
]
"#,
        steps = c.steps,
        along = quoted(&all[..n]),
        normal = quoted(&all[n..2 * n]),
        act = quoted(&all[2 * n..2 * n + c.actuators]),
        mis = list(&misalign, "deg"),
        off = list(&offset, "mm"),
        cl = list(&clearance, "mm"),
        w = weights
            .iter()
            .map(|x| format!("{x:e}"))
            .collect::<Vec<_>>()
            .join(", "),
        dofs = quoted(&dofs),
        rows = rows.join("\n"),
    );
    Panel {
        k,
        misalign: misalign.iter().map(|x| x.to_radians()).collect(),
        offset: offset.iter().map(|x| x * 1e-3).collect(),
        clearance: clearance.iter().map(|x| x * 1e-3).collect(),
        weights,
        scale,
        toml,
    }
}

/// The reference at stroke `s`, deflection `defl`: (actuator forces, roller reactions, roller
/// positions), from the whole matrix.
fn reference(c: &Case, p: &Panel, s: f64, defl: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (n, m) = (c.rollers, c.actuators);
    let d = p.k.nrows();
    let mut t = DMatrix::<f64>::identity(d, d);
    for i in 0..n {
        let (sn, cs) = p.misalign[i].sin_cos();
        t[(i, i)] = cs;
        t[(n + i, n + i)] = cs;
        t[(i, n + i)] = sn;
        t[(n + i, i)] = -sn;
    }
    let k = t.transpose() * &p.k * &t * p.scale;
    let load = AERO * defl / DEFL_DEG.to_radians();
    let (along, normal) = (load * defl.sin(), load * defl.cos());
    let wsum: f64 = p.weights.iter().sum();
    let q: Vec<f64> = p.weights.iter().map(|w| w / wsum).collect();
    // Unknowns: every DOF but the actuators, which sit at s.
    let unknown: Vec<usize> = (0..2 * n).chain(2 * n + m..d).collect();
    let act: Vec<usize> = (2 * n..2 * n + m).collect();
    let mut best = None;
    let states = 3usize.pow(n as u32);
    for code in 0..states {
        let st: Vec<usize> = (0..n).map(|i| (code / 3usize.pow(i as u32)) % 3).collect();
        let nu = unknown.len();
        let mut a = DMatrix::from_fn(nu, nu, |r, cc| k[(unknown[r], unknown[cc])]);
        let mut rhs = DVector::from_fn(nu, |r, _| {
            -act.iter().map(|&j| k[(unknown[r], j)] * s).sum::<f64>()
        });
        // The aero load acts on the panel: along the panel opposing deployment, normal to it
        // along +w; in the turned DOFs it is T^t F (the same T as the stiffness).
        let mut f_panel = DVector::zeros(d);
        for i in 0..n {
            f_panel[i] = -along * q[i];
            f_panel[n + i] = normal * q[i];
        }
        let f_turned = t.transpose() * &f_panel;
        for (r, &g) in unknown.iter().enumerate() {
            rhs[r] += f_turned[g];
        }
        for i in 0..n {
            let lo = p.offset[i] - 0.5 * p.clearance[i];
            let hi = p.offset[i] + 0.5 * p.clearance[i];
            match st[i] {
                1 => {
                    a[(n + i, n + i)] += KC;
                    rhs[n + i] += KC * lo;
                }
                2 => {
                    a[(n + i, n + i)] += KC;
                    rhs[n + i] += KC * hi;
                }
                _ => {}
            }
        }
        let x = a.lu().solve(&rhs).expect("regular");
        let ok = (0..n).all(|i| {
            let w = x[n + i];
            let lo = p.offset[i] - 0.5 * p.clearance[i];
            let hi = p.offset[i] + 0.5 * p.clearance[i];
            let tol = 1e-12;
            match st[i] {
                0 => w >= lo - tol && w <= hi + tol,
                1 => w <= lo + tol,
                _ => w >= hi - tol,
            }
        });
        if ok {
            let mut u = DVector::zeros(d);
            for (r, &g) in unknown.iter().enumerate() {
                u[g] = x[r];
            }
            for &j in &act {
                u[j] = s;
            }
            // The actuators carry what the panel's stiffness asks of them minus the loads at
            // their DOFs (none: the aero load acts at the rollers).
            let f = &k * &u - &f_turned;
            let forces: Vec<f64> = act.iter().map(|&j| f[j]).collect();
            let w: Vec<f64> = (0..n).map(|i| u[n + i]).collect();
            let react: Vec<f64> = (0..n)
                .map(|i| {
                    let lo = p.offset[i] - 0.5 * p.clearance[i];
                    let hi = p.offset[i] + 0.5 * p.clearance[i];
                    match st[i] {
                        1 => KC * (lo - w[i]),
                        2 => -KC * (w[i] - hi),
                        _ => 0.0,
                    }
                })
                .collect();
            best = Some((forces, react, w));
            break;
        }
    }
    best.expect("a consistent contact state")
}

fn check(c: Case) {
    let p = panel(&c);
    let file = flapstack::input::parse(std::path::Path::new("random_panel.toml"), p.toml.clone())
        .unwrap_or_else(|e| panic!("{e}\n{}", p.toml));
    let mech = file.mechanism.expect("mechanism");
    assert_eq!((mech.rollers(), mech.actuators()), (c.rollers, c.actuators));
    let x = mech.nominal();
    let (hist, summary) = mech.solver().history(&x);
    assert_eq!(hist.len(), c.steps);
    let mut peak = 0.0f64;
    let mut contacts = 0;
    for h in &hist {
        let (f, r, w) = reference(&c, &p, h.stroke_m, h.deflection_rad);
        contacts += r.iter().filter(|v| **v != 0.0).count();
        let scale = f.iter().chain(&r).fold(1.0f64, |acc, v| acc.max(v.abs()));
        for j in 0..c.actuators {
            assert!(
                (h.actuator_n[j] - f[j]).abs() <= 1e-6 * scale,
                "actuator {j} step {}: {} vs {}",
                h.step,
                h.actuator_n[j],
                f[j]
            );
            peak = peak.max(f[j].abs());
        }
        for i in 0..c.rollers {
            assert!(
                (h.roller_normal_n[i] - r[i]).abs() <= 1e-6 * scale,
                "roller {i} step {}: {} vs {}",
                h.step,
                h.roller_normal_n[i],
                r[i]
            );
            assert!(
                (h.roller_position_m[i] - w[i]).abs() <= 1e-9,
                "roller {i} position step {}: {} vs {}",
                h.step,
                h.roller_position_m[i],
                w[i]
            );
        }
    }
    // Not a vacuous comparison: rollers press their faces along the stroke.
    assert!(contacts > 0, "no roller in contact");
    assert!((summary.max_actuator_force_n - peak).abs() <= 1e-6 * peak.max(1.0));
    assert_eq!(summary.per_actuator_max_n.len(), c.actuators);
    assert_eq!(summary.per_roller_max_n.len(), c.rollers);
    // The summary-only solve gives the history's peaks.
    assert_eq!(mech.solver().solve(&x), summary);
}

#[test]
fn two_rollers_one_actuator() {
    check(Case {
        rollers: 2,
        actuators: 1,
        extras: 0,
        steps: 11,
        seed: 1,
    });
}

#[test]
fn three_rollers_two_actuators_one_extra() {
    check(Case {
        rollers: 3,
        actuators: 2,
        extras: 1,
        steps: 11,
        seed: 2,
    });
}

#[test]
fn four_rollers_two_actuators_two_extras() {
    // The paper's layout with extra DOFs and unequal load shares: the general path.
    check(Case {
        rollers: 4,
        actuators: 2,
        extras: 2,
        steps: 11,
        seed: 3,
    });
}

#[test]
fn six_rollers_three_actuators() {
    check(Case {
        rollers: 6,
        actuators: 3,
        extras: 2,
        steps: 7,
        seed: 4,
    });
}

#[test]
fn eight_rollers_four_actuators() {
    check(Case {
        rollers: 8,
        actuators: 4,
        extras: 1,
        steps: 4,
        seed: 5,
    });
}

#[test]
fn many_random_small_panels() {
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(99);
    for seed in 10..40 {
        check(Case {
            rollers: rng.random_range(1..=5),
            actuators: rng.random_range(1..=4),
            extras: rng.random_range(0..=3),
            steps: 6,
            seed: seed + rng.next_u64() % 1000,
        });
    }
}

/// Arc tracks: the history of an arc-track panel equals, step by step, straight-track solves
/// at that step's stroke with each track's offset moved by the arc's departure from the
/// straight track, tan(theta) (s - R sin(s / R)); the paper's Table 1 panel, rigid contact,
/// no clearance, two tracks misaligned.
#[test]
fn arc_tracks_add_the_arc_departure_to_each_track_position() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies");
    let text = std::fs::read_to_string(root.join("paper_table2.toml")).unwrap();
    let r = 0.9;
    let theta = [2.0f64.to_radians(), 0.0, -1.5f64.to_radians(), 0.0];
    let arc = text.replace(
        "misalign = \"0 deg\"",
        "misalign = [\"2 deg\", \"0 deg\", \"-1.5 deg\", \"0 deg\"]\ntrack = { shape = \"arc\", radius = \"0.9 m\" }",
    );
    let file =
        flapstack::input::parse(&root.join("arc.toml"), arc).unwrap_or_else(|e| panic!("{e}"));
    let mech = file.mechanism.unwrap();
    let x = mech.nominal();
    let (hist, _) = mech.solver().history(&x);
    let mut departed = 0.0f64;
    for h in &hist[1..] {
        let s = h.stroke_m;
        let straight = mech.with_stroke(s).unwrap();
        let mut spec = straight.spec().clone();
        spec.track = flapstack::mechanism::TrackShape::Straight;
        spec.steps = 2;
        for i in 0..4 {
            spec.nominal.offset_m[i] = theta[i].tan() * (s - r * (s / r).sin());
        }
        departed = departed.max(spec.nominal.offset_m[0].abs());
        let m = flapstack::mechanism::Mechanism::new(spec).unwrap();
        let (sh, _) = m.solver().history(&m.nominal());
        let last = sh.last().unwrap();
        let scale = last.actuator_n.iter().fold(1.0f64, |a, v| a.max(v.abs()));
        for j in 0..2 {
            assert!(
                (h.actuator_n[j] - last.actuator_n[j]).abs() <= 1e-9 * scale,
                "step {} actuator {j}: {} vs {}",
                h.step,
                h.actuator_n[j],
                last.actuator_n[j]
            );
        }
    }
    // The arc matters at this stroke: the departure is tens of micrometres.
    assert!(departed > 1e-5, "{departed}");
}
