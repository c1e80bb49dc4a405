//! Actuators with limits of their own: each actuator against its own force limit, the jam as
//! any actuator above its own, checked on a panel solved by hand and on the shipped flap.
//!
//! - The determinate three-track flap under 8 kN of normal air load per roller with track 1
//!   turned by 5 deg: rigid-body statics puts 1.036 kN and -0.345 kN on the actuators (the
//!   pencil check of `tests/hand_statics.rs`). With limits 1.5 kN and 0.3 kN the second
//!   actuator stalls although the largest force is below the first's limit; with 1.5 kN and
//!   0.4 kN the panel operates; the utilisation is max(1.036 / 1.5, 0.345 / 0.3) = 1.151.
//! - The shipped flap: equal limits written one per actuator give the bits of one common
//!   limit; with limits of their own every sample's jam indicator is "some actuator above its
//!   own", its utilisation the largest force-to-limit ratio; the rare-event estimate of the
//!   jam (the utilisation above 1) agrees with the Monte Carlo count.

use flapstack::study::rare::{RareMethod, RareSettings, estimate};
use flapstack::study::run::Study;
use std::path::Path;

mod common;

fn parse(name: &str, text: String) -> flapstack::input::AssemblyFile {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assemblies")
        .join(name);
    flapstack::input::parse(&p, text).unwrap_or_else(|e| panic!("{e}"))
}

/// The shipped three-track flap's panel, rigid contact, 24 kN of normal air load at zero
/// deflection, track 1 turned by 5 deg, with `limit` written as given.
fn three_track(limit: &str) -> String {
    common::three_track_flap(24e3, 0.0, 5.0, limit)
}

#[test]
fn each_actuator_is_judged_against_its_own_limit_on_a_panel_solved_by_hand() {
    let solve = |limit: &str| {
        let m = parse("own_limits.toml", three_track(limit))
            .mechanism
            .expect("mechanism");
        let s = m.solver().solve(&m.nominal());
        (m, s)
    };
    let (m, s) = solve(r#"["1.5 kN", "0.3 kN"]"#);
    // The pencil's forces (rigid-body statics, tests/hand_statics.rs): 1036.3 N and 345.4 N.
    assert!((s.per_actuator_max_n[0] - 1036.3).abs() < 0.005 * 1036.3);
    assert!((s.per_actuator_max_n[1] - 345.4).abs() < 0.005 * 345.4);
    let limits = m.actuator_limits();
    assert!(limits.differ());
    assert_eq!(m.actuator_limit_n(), 1500.0);
    assert!(
        limits.jams(&s),
        "actuator 2 carries 0.345 kN against its 0.3 kN"
    );
    // The largest force alone against the largest limit would say it operates.
    assert!(!s.jams(1500.0));
    let u = limits.utilisation(&s);
    assert!((u - 345.4 / 300.0).abs() < 0.005 * u, "utilisation {u}");

    let (m, s) = solve(r#"["1.5 kN", "0.4 kN"]"#);
    assert!(!m.actuator_limits().jams(&s));
    // max(1036.3 / 1500, 345.4 / 400) = 0.8635: the second actuator is the nearer its limit.
    assert!((m.actuator_limits().utilisation(&s) - 345.4 / 400.0).abs() < 0.005);

    // One common limit below the first actuator's force: the paper's criterion.
    let (m, s) = solve(r#""1 kN""#);
    assert!(!m.actuator_limits().differ());
    assert!(m.actuator_limits().jams(&s));
}

#[test]
fn a_limit_list_of_the_wrong_length_or_sign_is_refused_naming_the_field() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/own_limits.toml");
    for (limit, says) in [
        (r#"["1.5 kN", "0.4 kN", "1 kN"]"#, "actuator"),
        (r#"["1.5 kN", "-0.4 kN"]"#, "positive"),
        (r#"["1.5 kN", "0.4 mm"]"#, "force"),
    ] {
        let e = flapstack::input::parse(&p, three_track(limit))
            .err()
            .unwrap_or_else(|| panic!("{limit} accepted"))
            .to_string();
        assert!(
            e.contains("actuator_limit") && e.contains(says),
            "{limit}: {e}"
        );
        assert!(e.contains("own_limits.toml:"), "no file:line in {e}");
    }
}

fn flap(limit: &str) -> flapstack::input::AssemblyFile {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml"),
    )
    .unwrap();
    assert!(base.contains("actuator_limit = \"5 kN\""));
    parse(
        "fowler_flap.toml",
        base.replace(
            "actuator_limit = \"5 kN\"",
            &format!("actuator_limit = {limit}"),
        ),
    )
}

#[test]
fn equal_limits_written_per_actuator_are_one_common_limit_bit_for_bit() {
    let a = flap(r#""5 kN""#);
    let b = flap(r#"["5 kN", "5 kN"]"#);
    let run = |f: &flapstack::input::AssemblyFile| {
        let study = Study::new(f.assembly.as_ref().unwrap(), f.coupling.as_ref()).unwrap();
        assert_eq!(
            study.outputs().last().unwrap().name,
            "jam",
            "the jam indicator stays last"
        );
        let partial = study
            .run(8192, 7, None, None, &flapstack::montecarlo::NoObserver)
            .unwrap();
        (
            study.outputs().len(),
            flapstack::montecarlo::summarize(&partial, 0.95).unwrap(),
        )
    };
    let (na, sa) = run(&a);
    let (nb, sb) = run(&b);
    assert_eq!(na, nb, "no utilisation output for equal limits");
    assert_eq!(sa.event, sb.event);
    assert_eq!(sa.outputs, sb.outputs);
}

#[test]
fn own_limits_jam_on_any_actuator_and_the_rare_estimate_agrees_with_monte_carlo() {
    // v7 rated 5 kN, v8 3.75 kN: v7 carries the larger force (4.4 kN against 3.7 kN on
    // average with the inputs spread 1.5 times wider), and each stalls in some samples.
    let f = flap(r#"["5 kN", "3.75 kN"]"#);
    let asm = f.assembly.as_ref().unwrap();
    let c = f.coupling.as_ref().unwrap();
    let study = Study::new(asm, Some(c)).unwrap();
    let m = asm.measures.len();
    let names: Vec<&str> = study.outputs()[m..]
        .iter()
        .map(|o| o.name.as_str())
        .collect();
    assert_eq!(
        names.iter().rev().take(2).copied().collect::<Vec<_>>(),
        ["jam", "max_actuator_utilisation"]
    );
    // Each actuator's force is judged against its own limit; the utilisation against 1.
    let out = study.outputs();
    assert_eq!(out[m].limits.usl(), None);
    assert_eq!(out[m + 1].limits.usl(), Some(5000.0));
    assert_eq!(out[m + 2].limits.usl(), Some(3750.0));
    assert_eq!(out[out.len() - 2].limits.usl(), Some(1.0));

    // Sample by sample, through the study's own model: the jam is some actuator above its
    // own limit, the utilisation the largest ratio.
    let model = study.model();
    let mut scratch = asm.scratch();
    let mut o = vec![0.0; model.output_count()];
    let mut rng = <rand::rngs::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(3);
    let dim = asm.inputs.len();
    let (mut jams, mut only_v8) = (0, 0);
    for _ in 0..3000 {
        // Inputs spread 1.5x wider than drawn, so jams are common.
        let u: Vec<f64> = (0..dim)
            .map(|_| {
                1.5 * rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng)
            })
            .collect();
        asm.set_from_standard_normal(&u, &mut scratch);
        model.evaluate(&mut scratch, &mut o);
        let (f7, f8) = (o[m + 1], o[m + 2]);
        if !(f7.is_finite() && f8.is_finite()) {
            continue;
        }
        let jam = f7 > 5000.0 || f8 > 3750.0;
        assert_eq!(o[o.len() - 1], if jam { 1.0 } else { 0.0 }, "{f7} {f8}");
        let u = o[o.len() - 2];
        assert_eq!(u, (f7 / 5000.0).max(f8 / 3750.0));
        assert_eq!(jam, u > 1.0);
        jams += usize::from(jam);
        only_v8 += usize::from(f8 > 3750.0 && f7.max(f8) <= 5000.0);
    }
    assert!(jams > 30, "{jams} jams");
    assert!(
        only_v8 > 0,
        "some samples jam on v8's own limit with every force below 5 kN, which one common 5 kN limit would pass"
    );

    // The rare-event estimate of the same jam (the utilisation above 1) against the count.
    let ev = c.jam_event(m);
    assert_eq!(ev.output, out.len() - 2);
    let r = estimate(
        &study,
        ev,
        RareSettings {
            method: RareMethod::ImportanceSampling,
            seed: 5,
            confidence: 0.95,
        },
    )
    .unwrap()
    .result;
    let partial = study
        .run(65_536, 99, None, None, &flapstack::montecarlo::NoObserver)
        .unwrap();
    let s = flapstack::montecarlo::summarize(&partial, 0.95).unwrap();
    let mc = s.event.unwrap().probability.unwrap();
    eprintln!(
        "IS {:e} [{:e}, {:e}], MC {:e} [{:e}, {:e}]",
        r.probability, r.ci_low, r.ci_high, mc.value, mc.lower, mc.upper
    );
    assert!(
        r.ci_low <= mc.upper && mc.lower <= r.ci_high,
        "intervals do not overlap"
    );
    // Between the common limits of its two actuators.
    let p_at = |limit: &str| {
        let f = flap(limit);
        let st = Study::new(f.assembly.as_ref().unwrap(), f.coupling.as_ref()).unwrap();
        let p = st
            .run(65_536, 99, None, None, &flapstack::montecarlo::NoObserver)
            .unwrap();
        flapstack::montecarlo::summarize(&p, 0.95)
            .unwrap()
            .event
            .unwrap()
            .events
    };
    let own = s_events(&partial);
    assert!(p_at(r#""5 kN""#) <= own && own <= p_at(r#""3.75 kN""#));
}

fn s_events(p: &flapstack::montecarlo::Partial) -> u64 {
    flapstack::montecarlo::summarize(p, 0.95)
        .unwrap()
        .event
        .unwrap()
        .events
}

#[test]
fn a_run_with_own_limits_says_so_in_the_terminal_summary_and_report_alike() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies");
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("own_limits_run");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for f in [
        "paper_table1_stiffness_kN_per_m.csv",
        "fowler_flap_no_tooling.toml",
    ] {
        std::fs::copy(root.join(f), dir.join(f)).unwrap();
    }
    let text = std::fs::read_to_string(root.join("fowler_flap.toml"))
        .unwrap()
        .replace(
            "actuator_limit = \"5 kN\"",
            "actuator_limit = [\"5 kN\", \"3.75 kN\"]",
        );
    let file = dir.join("fowler_flap.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_flapstack"))
        .args(["run", file.to_str().unwrap(), "--samples", "20000", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let terminal = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{terminal}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        terminal.contains("limit 5.000 / 3.750 kN (actuators 1 / 2)"),
        "{terminal}"
    );
    assert!(terminal.contains("actuator utilisation"), "{terminal}");
    let report_dir = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.join("summary.json").exists())
        .expect("a report folder");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report_dir.join("summary.json")).unwrap())
            .unwrap();
    let m = &summary["mechanism"];
    assert_eq!(m["actuator_limits_n"], serde_json::json!([5000.0, 3750.0]));
    let force_words = summary["verdict"]["force"]["words"].as_str().unwrap();
    assert!(force_words.contains("its own limit"), "{force_words}");
    assert!(terminal.contains(force_words), "{terminal}");
    // The rare-event estimate of the jam is the utilisation above 1, cross-checked by the
    // run's own count of it.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_flapstack"))
        .args([
            "run",
            file.to_str().unwrap(),
            "--samples",
            "20000",
            "--method",
            "is",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rare: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report_dir.join("summary.json")).unwrap())
            .unwrap();
    let ev = &rare["rare_event"];
    assert_eq!(ev["output"], "max_actuator_utilisation");
    assert_eq!(ev["upper"], 1.0);
    let checks = ev["result"]["cross_checks"]
        .as_array()
        .expect("cross-checks");
    assert!(
        checks.iter().any(|c| c["method"] == "monte_carlo"),
        "{checks:?}"
    );
    let html = std::fs::read_to_string(report_dir.join("report.html")).unwrap();
    assert!(html.contains("Each actuator has its own limit"));
    assert!(html.contains("limit of actuator 2"));
    assert!(
        html.contains(force_words),
        "the report words the force verdict as summary.json"
    );
}
