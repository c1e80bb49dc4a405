//! Assembly state and service state: a twist carried only while the part is assembled, taken
//! away by a release move, against the twisted-beam closed form. A feature at station y along
//! the twist axis turns by kappa * y about it; what was made or placed on the part in the
//! assembly state moves with the part when the twist goes.

use std::path::Path;

use flapstack::assembly::Assembly;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

/// A beam fixed at its root (datums A, B, C at station 0, so its datum frame does not turn), a
/// point `p` at (a, L, 0) on it, a tool located on its datums with a bush at p, a bracket
/// located on a pad and two pins at station L with a point `q` at (a, L, h), and a twist of
/// `rate` (deg/m) about the y axis through the root: `state`, `features` and the moves given.
fn beam(twist: &str, moves: &str) -> String {
    format!(
        r#"
[assembly]
name = "beam"

[[part]]
name = "beam"
datums = ["A", "B", "C"]
feature = [
  {{ name = "A", kind = "plane", origin = "0, 0, 0 mm", normal = [0, 0, 1] }},
  {{ name = "B", kind = "pin", origin = "0, 0, 0 mm", axis = [0, 0, 1], diameter = "10 mm" }},
  {{ name = "C", kind = "pin", origin = "100, 0, 0 mm", axis = [0, 0, 1], diameter = "10 mm" }},
  {{ name = "p", kind = "point", origin = "200, 2000, 0 mm" }},
  {{ name = "pad", kind = "plane", origin = "0, 2000, 0 mm", normal = [0, 0, 1] }},
  {{ name = "pin1", kind = "pin", origin = "0, 2000, 0 mm", axis = [0, 0, 1], diameter = "8 mm" }},
  {{ name = "pin2", kind = "pin", origin = "100, 2000, 0 mm", axis = [0, 0, 1], diameter = "8 mm" }},
]

[[part]]
name = "tool"
tool = true
datums = ["A", "B", "C"]
feature = [
  {{ name = "A", kind = "plane", origin = "0, 0, 0 mm", normal = [0, 0, -1] }},
  {{ name = "B", kind = "hole", origin = "0, 0, 0 mm", axis = [0, 0, 1], diameter = "10 mm" }},
  {{ name = "C", kind = "slot", origin = "100, 0, 0 mm", axis = [0, 0, 1], direction = [1, 0, 0], width = "10 mm" }},
  {{ name = "bush", kind = "point", origin = "200, 2000, 0 mm" }},
]

[[part]]
name = "bracket"
datums = ["face", "hole", "slot"]
feature = [
  {{ name = "face", kind = "plane", origin = "0, 2000, 0 mm", normal = [0, 0, -1] }},
  {{ name = "hole", kind = "hole", origin = "0, 2000, 0 mm", axis = [0, 0, 1], diameter = "8 mm" }},
  {{ name = "slot", kind = "slot", origin = "100, 2000, 0 mm", axis = [0, 0, 1], direction = [1, 0, 0], width = "8 mm" }},
  {{ name = "q", kind = "point", origin = "200, 2000, 50 mm" }},
]

[[variation]]
name = "jacks"
kind = "twist"
part = "beam"
origin = "0, 0, 0 mm"
axis = [0, 1, 0]
{twist}

[[move]]
kind = "fixed"
part = "beam"

{moves}

[[measure]]
name = "p_z"
kind = "distance"
from = "beam.A"
to = "beam.p"
direction = [0, 0, 1]

[[measure]]
name = "q_x"
kind = "distance"
from = "beam.B"
to = "bracket.q"
direction = [1, 0, 0]

[[measure]]
name = "q_z"
kind = "distance"
from = "beam.A"
to = "bracket.q"
direction = [0, 0, 1]
"#
    )
}

const BRACKET: &str = r#"
[[move]]
kind = "locate"
part = "bracket"
onto = ["beam.pad", "beam.pin1", "beam.pin2"]
"#;

const RELEASE: &str = r#"
[[move]]
kind = "release"
variation = "jacks"
"#;

fn parse(text: &str) -> Result<flapstack::input::AssemblyFile, String> {
    flapstack::input::parse(Path::new("assemblies/beam.toml"), text.to_string())
        .map_err(|e| e.to_string())
}

fn load(text: &str) -> Assembly {
    parse(text)
        .unwrap_or_else(|e| panic!("{e}"))
        .assembly
        .expect("parts")
}

/// The measures (p_z, q_x, q_z) with every input at its mean, m.
fn at_mean(asm: &Assembly) -> [f64; 3] {
    let mut s = asm.scratch();
    asm.set_nominal(&mut s);
    let mut out = vec![0.0; asm.measures.len()];
    asm.evaluate(&mut s, &mut out).unwrap();
    [out[0], out[1], out[2]]
}

const RATE_DEG_PER_M: f64 = 0.2;
const A: f64 = 0.2;
const L: f64 = 2.0;
const H: f64 = 0.05;

/// The turn of the twist at station L, rad.
fn theta() -> f64 {
    RATE_DEG_PER_M.to_radians() * L
}

#[test]
fn features_made_before_the_twist_follow_it_back() {
    // Made before the jacks twisted the beam: p and the bracket's targets turn with the beam and
    // turn back at the release, so the service state is the drawing.
    let twist =
        format!("nominal = \"{RATE_DEG_PER_M} deg/m\"\nvalue = \"0 deg/m\"\nstate = \"assembly\"");
    let asm = load(&beam(&twist, &format!("{BRACKET}{RELEASE}")));
    let [pz, qx, qz] = at_mean(&asm);
    assert!(pz.abs() < 1e-15, "{pz}");
    assert!((qx - A).abs() < 1e-15, "{qx}");
    assert!((qz - H).abs() < 1e-15, "{qz}");
    // The same twist in the service state stays: p sits where the twisted beam puts it,
    // z = -a sin(theta) (a turn about +y takes +x towards -z).
    let stays = format!("nominal = \"{RATE_DEG_PER_M} deg/m\"\nvalue = \"0 deg/m\"");
    let asm = load(&beam(&stays, BRACKET));
    let [pz, _, qz] = at_mean(&asm);
    let (s, c) = theta().sin_cos();
    assert!((pz + A * s).abs() < 1e-15, "{pz} vs {}", -A * s);
    assert!((qz - (-A * s + H * c)).abs() < 1e-15, "{qz}");
}

#[test]
fn features_made_from_the_datums_while_twisted_keep_the_twist_after_release() {
    // Made in the assembly state from the (untwisted, root) datum frame: p and the bracket's
    // targets sit at their drawn place in the twisted beam; the release turns them by -theta:
    // p_z = a sin(theta); the bracket follows its targets: q = R_y(-theta) (a, L, h).
    let twist = format!(
        "nominal = \"{RATE_DEG_PER_M} deg/m\"\nvalue = \"0 deg/m\"\nstate = \"assembly\"\nfeatures = \"from_datums\""
    );
    let asm = load(&beam(&twist, &format!("{BRACKET}{RELEASE}")));
    let [pz, qx, qz] = at_mean(&asm);
    let (s, c) = theta().sin_cos();
    assert!((pz - A * s).abs() < 1e-15, "{pz} vs {}", A * s);
    assert!(
        (qx - (A * c - H * s)).abs() < 1e-15,
        "{qx} vs {}",
        A * c - H * s
    );
    assert!(
        (qz - (A * s + H * c)).abs() < 1e-15,
        "{qz} vs {}",
        A * s + H * c
    );
    // The drawn geometry has no assembly-state twist: every measure is drawn there.
    assert!(asm.measures[0].drawn.abs() < 1e-15);
    assert!((asm.measures[2].drawn - H).abs() < 1e-15);
    // Its mean value is the systematic one.
    assert!((asm.measures[0].nominal - A * s).abs() < 1e-15);
}

#[test]
fn a_feature_drilled_through_a_tool_in_the_assembly_state_keeps_the_twist() {
    // The tool is located on the root datums (straight), p is passed from its bush while the
    // beam is twisted: after the release p_z = a sin(theta), as from the datums.
    let twist =
        format!("nominal = \"{RATE_DEG_PER_M} deg/m\"\nvalue = \"0 deg/m\"\nstate = \"assembly\"");
    let moves = format!(
        r#"
[[move]]
kind = "locate"
part = "tool"
onto = ["beam.A", "beam.B", "beam.C"]

[[move]]
kind = "drill"
feature = "beam.p"
through = "tool.bush"
{BRACKET}{RELEASE}"#
    );
    let asm = load(&beam(&twist, &moves));
    let [pz, qx, qz] = at_mean(&asm);
    assert!((pz - A * theta().sin()).abs() < 1e-15, "{pz}");
    // The bracket's targets were made before: it comes back to its drawing.
    assert!(
        (qx - A).abs() < 1e-15 && (qz - H).abs() < 1e-15,
        "{qx} {qz}"
    );
}

#[test]
fn the_sampled_twist_spread_reaches_the_service_state_linearly() {
    // kappa ~ N(rate, (0.03 deg/m / 3)^2): p_z = a sin(kappa L), mean a sin(theta) (to second
    // order in the spread), sigma a L cos(theta) sigma_kappa.
    let twist = format!(
        "nominal = \"{RATE_DEG_PER_M} deg/m\"\nvalue = \"0.03 deg/m\"\nstate = \"assembly\"\nfeatures = \"from_datums\""
    );
    let asm = load(&beam(&twist, &format!("{BRACKET}{RELEASE}")));
    let (n, mut rng) = (40_000, ChaCha8Rng::seed_from_u64(5));
    let mut s = asm.scratch();
    let mut out = vec![0.0; asm.measures.len()];
    let (mut s1, mut s2) = (0.0, 0.0);
    for _ in 0..n {
        asm.draw(&mut rng, &mut s);
        asm.evaluate(&mut s, &mut out).unwrap();
        s1 += out[0];
        s2 += out[0] * out[0];
    }
    let mean = s1 / n as f64;
    let sd = (s2 / n as f64 - mean * mean).sqrt();
    let sk = 0.01f64.to_radians();
    let want_sd = A * L * theta().cos() * sk;
    assert!(
        (mean - A * theta().sin()).abs() < 4.0 * want_sd / (n as f64).sqrt(),
        "{mean}"
    );
    assert!((sd - want_sd).abs() < 0.02 * want_sd, "{sd} vs {want_sd}");
}

#[test]
fn release_errors_name_the_field_and_what_is_valid() {
    let assembly =
        format!("nominal = \"{RATE_DEG_PER_M} deg/m\"\nvalue = \"0 deg/m\"\nstate = \"assembly\"");
    // An assembly-state twist nobody releases.
    let e = parse(&beam(&assembly, BRACKET)).unwrap_err();
    assert!(
        e.contains("no move releases it") && e.contains("kind = \"release\""),
        "{e}"
    );
    // A release of a twist that stays.
    let e = parse(&beam(
        &format!("nominal = \"{RATE_DEG_PER_M} deg/m\"\nvalue = \"0 deg/m\""),
        RELEASE,
    ))
    .unwrap_err();
    assert!(
        e.contains("service state") && e.contains("state = \"assembly\""),
        "{e}"
    );
    // An unknown state, an unknown variation, from_datums without the assembly state.
    let e = parse(&beam(
        &assembly.replace("\"assembly\"", "\"jacked\""),
        RELEASE,
    ))
    .unwrap_err();
    assert!(
        e.contains("unknown state `jacked`") && e.contains("service, assembly"),
        "{e}"
    );
    let e = parse(&beam(&assembly, &RELEASE.replace("\"jacks\"", "\"jack\""))).unwrap_err();
    assert!(
        e.contains("unknown variation `jack`") && e.contains("jacks"),
        "{e}"
    );
    let e = parse(&beam("value = \"0 deg/m\"\nfeatures = \"from_datums\"", "")).unwrap_err();
    assert!(e.contains("needs `state = \"assembly\"`"), "{e}");
    // Released twice.
    let e = parse(&beam(&assembly, &format!("{RELEASE}{RELEASE}"))).unwrap_err();
    assert!(e.contains("released twice"), "{e}");
    // Every message names the file and a line.
    assert!(e.contains("assemblies/beam.toml:"), "{e}");
}

#[test]
fn moves_written_after_the_release_run_in_the_service_state() {
    // The bracket is located after the release: it sits on its drawn targets (made before the
    // twist), at its drawing, and a from_datums p keeps the locked-in twist.
    let twist = format!(
        "nominal = \"{RATE_DEG_PER_M} deg/m\"\nvalue = \"0 deg/m\"\nstate = \"assembly\"\nfeatures = \"from_datums\""
    );
    let asm = load(&beam(&twist, &format!("{RELEASE}{BRACKET}")));
    let [pz, qx, qz] = at_mean(&asm);
    let (s, c) = theta().sin_cos();
    assert!((pz - A * s).abs() < 1e-15);
    // The bracket's targets were made from the datums too, so they carry the same turn.
    assert!((qx - (A * c - H * s)).abs() < 1e-15 && (qz - (A * s + H * c)).abs() < 1e-15);
}

#[test]
fn the_force_solver_takes_the_sampled_fit_of_each_roller() {
    // The shipped flap: each roller's offset and clearance in the solver are its pretension's
    // misfit and clearance, so the solver's preload, 2 |offset| - clearance, is the sampled fit
    // (the interference measure), sample by sample; the preload pushes each roller towards its
    // track's centre line, and the roller moves part of the way there.
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
    let file = flapstack::input::load(&p).unwrap_or_else(|e| panic!("{e}"));
    let (asm, c) = (file.assembly.unwrap(), file.coupling.unwrap());
    let drawn: Vec<f64> = asm.measures.iter().map(|m| m.drawn).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut s = asm.scratch();
    let mut out = vec![0.0; asm.measures.len()];
    let mut interfering = 0;
    for _ in 0..200 {
        asm.draw(&mut rng, &mut s);
        asm.evaluate(&mut s, &mut out).unwrap();
        let x = c.inputs(&out, &drawn);
        let (hist, _) = c.solver.history(&x);
        for (r, k) in c.map.fit.iter().enumerate() {
            let pt = &asm.pretension[k.expect("every roller has a fit")];
            let fit = out[pt.interference_measure];
            let preload = 2.0 * x.offset_m[r].abs() - x.clearance_m[r];
            assert!(
                (preload - fit).abs() < 1e-15,
                "roller {r}: {preload} vs {fit}"
            );
            assert_eq!(x.offset_m[r], out[pt.misfit_measure]);
            if fit > 0.0 {
                interfering += 1;
                let (d, w, n) = (
                    x.offset_m[r],
                    hist[0].roller_position_m[r],
                    hist[0].roller_normal_n[r],
                );
                assert!(
                    n * d > 0.0,
                    "roller {r}: reaction {n} N, track centre at {d} m"
                );
                assert!(
                    w * d > 0.0 && w.abs() < d.abs(),
                    "roller {r}: at {w} m of {d} m"
                );
            }
        }
    }
    // The shipped flap's systematic twist leaves every roller interfering.
    assert_eq!(interfering, 800);
}

/// The worst roller's pretension and its systematic part, m, of the shipped flap's text with
/// every tolerance spread times `k`.
fn flap_pretension(text: &str, k: f64) -> (f64, f64) {
    use flapstack::study::run::{Study, pretension};
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
    let file = flapstack::input::parse(&p, text.to_string()).unwrap_or_else(|e| panic!("{e}"));
    let mut asm = file.assembly.unwrap();
    asm.scale_spreads(k).unwrap();
    let study = Study::new(&asm, None).unwrap();
    let partial = study
        .run(40_000, 7, None, None, &flapstack::montecarlo::NoObserver)
        .unwrap();
    let s = flapstack::montecarlo::summarize(&partial, 0.95).unwrap();
    let all = pretension(&asm, &partial, &s, 0.95);
    let worst = all
        .iter()
        .max_by(|a, b| a.pretension_m.total_cmp(&b.pretension_m))
        .unwrap();
    (worst.pretension_m, worst.systematic_m)
}

#[test]
fn the_systematic_pretension_stays_when_every_tolerance_is_ten_times_tighter() {
    // Paper section 4: "it is not possible to decrease this assembly interference even working
    // with very small tolerances". The shipped flap is calibrated to its 0.7585 mm with tooling.
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml"),
    )
    .unwrap();
    let (full, systematic) = flap_pretension(&text, 1.0);
    assert!((full - 0.7585e-3).abs() < 0.02e-3, "{full}");
    let (tight, systematic_tight) = flap_pretension(&text, 0.1);
    // The systematic part does not depend on the spreads; ten times tighter leaves it and a
    // tenth of the rest.
    assert!((systematic_tight - systematic).abs() < 1e-15);
    assert!(systematic > 0.5e-3, "{systematic}");
    assert!(
        tight > systematic && tight - systematic < 0.2 * (full - systematic),
        "{tight} vs systematic {systematic}, full {full}"
    );
    // Without the jack twist the same tightening leaves a clearance: the pretension vanishes.
    let twist = "nominal = \"-0.1184 deg/m\"";
    assert!(text.contains(twist));
    let (untwisted, s0) = flap_pretension(&text.replace(twist, "nominal = \"0 deg/m\""), 0.1);
    assert!(untwisted < 0.0 && s0 < 0.0, "{untwisted} {s0}");
}
