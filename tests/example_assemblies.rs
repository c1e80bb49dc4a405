//! The tolerance models of the three-track flap and the two-track slat examples, read without
//! their `[mechanism]` section (everything from its header on): the features sit where the
//! shared layout draws them, every measure's nominal is the drawn geometry's value (computed
//! here from the layout), the kernel at nominal inputs reproduces it, the rollers-on-one-line
//! note is given, and a small study varies every measure (sigma > 0), except the slat's roller
//! misfits: a best fit on two points lands both rollers on the line of their tracks, so their
//! misfit along the normal is second order (below 10 nm).

use nalgebra::Vector3;

mod cli_common;
use cli_common::{bin, root, summary};

/// The file's text up to its `[mechanism]` header.
fn without_mechanism(name: &str) -> String {
    let text = std::fs::read_to_string(root().join("assemblies").join(name)).unwrap();
    let cut = text
        .find("\n[mechanism]")
        .unwrap_or_else(|| panic!("{name} has a [mechanism] section"));
    text[..cut + 1].to_string()
}

/// The layout shared with the FE models (m): roller centres, the slot width and the roller's
/// nominal (mean) diameter, and the stroke of the misalignment measure.
struct Layout {
    file: &'static str,
    rollers: Vec<Vector3<f64>>,
    slot: f64,
    roller_mean: f64,
    flight_deg: f64,
}

fn layouts() -> Vec<Layout> {
    vec![
        Layout {
            file: "three_track_flap.toml",
            // The middle track sits 0.1 m aft of the outer ones (off one line).
            rollers: [(0.45, 0.3), (0.55, 1.5), (0.45, 2.7)]
                .iter()
                .map(|&(x, y)| Vector3::new(x, y, -0.12))
                .collect(),
            slot: 40.20e-3,
            roller_mean: 40e-3 - 0.01e-3,
            flight_deg: 1.5,
        },
        Layout {
            file: "slat_two_track.toml",
            rollers: [0.4, 1.6]
                .iter()
                .map(|&y| Vector3::new(-0.10, y, -0.05))
                .collect(),
            slot: 25.15e-3,
            roller_mean: 25e-3 - 0.01e-3,
            flight_deg: 0.5,
        },
    ]
}

/// The nominal a measure must have in the drawn geometry: every track is aligned with the
/// others and every roller sits on its track's centre line, so misalignments, track angles,
/// misfits and the slat's pitch mismatch are zero; clearances are slot minus mean roller.
fn drawn_nominal(l: &Layout, measure: &str) -> f64 {
    if measure.ends_with("_clearance") || measure.ends_with(".clearance") {
        l.slot - l.roller_mean
    } else if measure.ends_with(".assembling_diameter") {
        l.slot
    } else if measure.ends_with(".interference") {
        l.roller_mean - l.slot
    } else if measure == "in_flight_misalignment" {
        l.flight_deg.to_radians()
    } else if measure == "panel_stiffness_scale" {
        1.0
    } else {
        assert!(
            measure.contains("misalignment")
                || measure.contains("offset")
                || measure.ends_with("_angle")
                || measure.ends_with("_misfit")
                || measure.ends_with(".misfit")
                || measure == "track_pitch_mismatch",
            "unexpected measure {measure}"
        );
        0.0
    }
}

#[test]
fn tolerance_models_reproduce_the_drawn_layout() {
    for l in layouts() {
        let text = without_mechanism(l.file);
        let f = flapstack::input::parse(&root().join("assemblies").join(l.file), text)
            .unwrap_or_else(|e| panic!("{}: {e}", l.file));
        // The slat's two roller fittings are on one line (their best fit says so); the flap's
        // three are not.
        assert_eq!(
            f.warnings
                .iter()
                .any(|w| w.message.contains("lie on one line") && w.is_note()),
            l.rollers.len() == 2,
            "{}: the best fit on one line is noted where it applies: {:?}",
            l.file,
            f.warnings
        );
        let asm = f.assembly.unwrap();
        let feature = |name: &str| {
            asm.features
                .iter()
                .find(|x| x.name == name)
                .unwrap_or_else(|| panic!("{}: no feature {name}", l.file))
        };
        for (k, p) in l.rollers.iter().enumerate() {
            for name in [
                format!("panel.roller{}", k + 1),
                format!("track{}.path", k + 1),
            ] {
                let at = feature(&name).frame.trans();
                assert!((at - p).amax() < 1e-12, "{}: {name} at {at}", l.file);
            }
        }
        let mut s = asm.scratch();
        for (k, i) in asm.inputs.iter().enumerate() {
            s.values[k] = i.nominal_value();
        }
        let mut out = vec![0.0; asm.measures.len()];
        asm.evaluate(&mut s, &mut out).unwrap();
        for (m, got) in asm.measures.iter().zip(&out) {
            let want = drawn_nominal(&l, &m.name);
            assert!(
                (m.nominal - want).abs() < 1e-12,
                "{}: {} nominal {:e}, drawn {want:e}",
                l.file,
                m.name,
                m.nominal
            );
            assert!(
                (got - want).abs() < 1e-12,
                "{}: {} at nominal inputs {got:e}, drawn {want:e}",
                l.file,
                m.name
            );
        }
    }
}

#[test]
fn small_studies_vary_every_measure() {
    let tmp = tempfile::tempdir().unwrap();
    for l in layouts() {
        let file = tmp.path().join(l.file);
        std::fs::write(&file, without_mechanism(l.file)).unwrap();
        let out = bin()
            .args(["run", file.to_str().unwrap(), "--samples", "8192", "--out"])
            .arg(tmp.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}: {}",
            l.file,
            String::from_utf8_lossy(&out.stderr)
        );
        let name = l.file.trim_end_matches(".toml");
        let s = summary(tmp.path(), name);
        let measures = s["measures"].as_array().unwrap();
        assert!(measures.len() >= 3 * l.rollers.len());
        for m in measures {
            let mname = m["name"].as_str().unwrap();
            let cap = &m["mc"]["capability"];
            assert_eq!(cap["n"], 8192, "{name}: {mname}");
            let sigma = cap["sigma_overall"].as_f64().unwrap();
            if l.rollers.len() == 2 && mname.ends_with("_misfit") {
                // Two points onto two targets: both rollers land on the line through the
                // targets, each off its target only along that line (by half the difference
                // of the two spacings, micrometres), whose z part is second order.
                assert!(sigma < 1e-8, "{name}: {mname} sigma {sigma:e}");
            } else {
                assert!(sigma > 0.0, "{name}: {mname} sigma {sigma:e}");
            }
        }
    }
}

#[test]
fn the_whole_examples_load_solve_and_run_their_coupled_studies() {
    use flapstack::montecarlo::{NoObserver, summarize};
    use flapstack::study::run::Study;
    // (file, rollers, actuators): the slat carries two rollers in each of its two tracks.
    for (name, n, m) in [
        ("three_track_flap.toml", 3, 2),
        ("slat_two_track.toml", 4, 1),
    ] {
        let f = flapstack::input::load(&root().join("assemblies").join(name))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let mech = f.mechanism.as_ref().expect("mechanism");
        assert_eq!((mech.rollers(), mech.actuators()), (n, m), "{name}");
        // Aligned tracks: the actuators carry the along-track part of the aero load, shared
        // through the panel; x equilibrium of the free body: the actuator forces sum to the
        // along-track aero load plus the rolling friction of the face loads.
        let (hist, sum) = mech.solver().history(&mech.nominal());
        let last = hist.last().unwrap();
        let s = mech.spec();
        let along = s.aero_load_n * s.deflection_full_rad.sin();
        let normal: f64 = last.roller_normal_n.iter().map(|r| r.abs()).sum();
        let total: f64 = last.actuator_n.iter().sum();
        assert!(
            (total - along).abs() <= s.friction * normal * 1.5 + 1e-6 * along,
            "{name}: actuators {total} N for {along} N of along-track load"
        );
        assert!(sum.max_actuator_force_n.is_finite() && sum.max_actuator_force_n > 0.0);
        let asm = f.assembly.as_ref().unwrap();
        let c = f.coupling.as_ref().expect("coupling");
        let study = Study::new(asm, Some(c)).unwrap();
        let partial = study.run(4096, 3, None, None, &NoObserver).unwrap();
        let r = summarize(&partial, 0.95).unwrap();
        let jam = r.event.expect("jam event");
        assert_eq!(jam.trials + jam.unknown, 4096, "{name}");
        let names: Vec<&str> = r.outputs.iter().map(|o| o.name.as_str()).collect();
        assert!(
            names.contains(&format!("actuator{m}_max_force").as_str()),
            "{names:?}"
        );
        assert!(
            names.contains(&format!("roller{n}_max_reaction").as_str()),
            "{names:?}"
        );
    }
}
