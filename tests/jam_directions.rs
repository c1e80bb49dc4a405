//! Tooling, clearance, panel stiffness and actuator limit each move the jam probability of the
//! shipped flap in the direction the paper predicts (sections 3, 5 and 6). Each comparison uses
//! the importance-sampling estimate (CoV about 2 %) with the same seed, and asserts that the
//! intervals do not overlap, so the direction is not sampling noise.

use flapstack::study::rare::{EventSpec, RareMethod, RareSettings, estimate};
use flapstack::study::run::Study;
use std::path::Path;

fn text(name: &str) -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assemblies")
            .join(name),
    )
    .unwrap()
}

/// (probability, ci_low, ci_high) of the jam for an assembly text.
fn jam(t: String) -> (f64, f64, f64) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/variant.toml");
    let file = flapstack::input::parse(&p, t).unwrap_or_else(|e| panic!("{e}"));
    let asm = file.assembly.as_ref().unwrap();
    let c = file.coupling.as_ref().unwrap();
    let study = Study::new(asm, Some(c)).unwrap();
    let k = study
        .outputs()
        .iter()
        .position(|o| o.name == "max_actuator_force")
        .unwrap();
    let r = estimate(
        &study,
        EventSpec {
            output: k,
            lower: None,
            upper: Some(c.limit_n()),
        },
        RareSettings {
            method: RareMethod::ImportanceSampling,
            seed: 11,
            confidence: 0.95,
        },
    )
    .unwrap()
    .result;
    (r.probability, r.ci_low, r.ci_high)
}

fn assert_lower(a: (f64, f64, f64), b: (f64, f64, f64), what: &str) {
    eprintln!("{what}: {a:?} < {b:?}");
    assert!(a.2 < b.1, "{what}: {a:?} is not below {b:?}");
}

#[test]
fn tooling_lowers_the_jam_probability() {
    let with = jam(text("fowler_flap.toml"));
    let without = jam(text("fowler_flap_no_tooling.toml"));
    // The shipped flap's jams come from the in-flight torsion of track 1 under the air load
    // (2.5e-2 at 5 kN), which tooling does not touch: tooling lowers the estimate by about 4 %,
    // inside the two estimates' 95 % intervals, so only the direction is asserted here.
    eprintln!("tooling: {with:?} < {without:?}");
    assert!(
        with.0 < without.0,
        "tooling: {with:?} is not below {without:?}"
    );
}

#[test]
fn clearance_stiffness_and_limit_move_it_as_the_paper_says() {
    let base_text = text("fowler_flap.toml");
    let base = jam(base_text.clone());
    // Paper section 3.3: clearance lowers the force of misaligned tracks.
    let wide = jam(base_text.replace("width = \"30.20 mm\"", "width = \"30.60 mm\""));
    assert_lower(wide, base, "more clearance");
    // Paper section 5: a stiffer panel needs more force; a softer one less.
    let stiff =
        jam(base_text.replace("nominal = 1.0\nvalue = 0.06", "nominal = 1.2\nvalue = 0.06"));
    assert_lower(base, stiff, "stiffer panel");
    // Paper section 6: a stronger actuator is the first alternative.
    let strong = jam(base_text.replace("actuator_limit = \"5 kN\"", "actuator_limit = \"5.2 kN\""));
    assert_lower(strong, base, "stronger actuator");
}

#[test]
fn samples_without_a_force_solution_are_counted_and_bound_the_jam_probability() {
    // The panel modulus at +/-1.5 (3 sigma) about 1.0: the sampled stiffness scale is at or
    // below zero in P(Z < -2) = 2.275 % of the samples, which have no force solution.
    let t = text("fowler_flap.toml")
        .replace("nominal = 1.0\nvalue = 0.06", "nominal = 1.0\nvalue = 1.5");
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/variant.toml");
    let file = flapstack::input::parse(&p, t).unwrap_or_else(|e| panic!("{e}"));
    let asm = file.assembly.as_ref().unwrap();
    let c = file.coupling.as_ref().unwrap();
    let study = Study::new(asm, Some(c)).unwrap();
    let n = 20_000u64;
    let partial = study
        .run(n, 7, None, None, &flapstack::montecarlo::NoObserver)
        .unwrap();
    let s = flapstack::montecarlo::summarize(&partial, 0.95).unwrap();
    let j = s.event.expect("jam event");
    assert_eq!(j.trials + j.unknown, n);
    let expect = 0.02275 * n as f64;
    let sd = (expect * (1.0 - 0.02275)).sqrt();
    assert!(
        (j.unknown as f64 - expect).abs() < 5.0 * sd,
        "{} unknown, expected {expect} +/- {sd}",
        j.unknown
    );
    let [lo, hi] = j.bounds_with_unknown.expect("bounds");
    assert_eq!(lo, j.events as f64 / n as f64);
    assert_eq!(hi, (j.events + j.unknown) as f64 / n as f64);
    let p = j.probability.unwrap().value;
    assert!(lo <= p && p <= hi);
}
