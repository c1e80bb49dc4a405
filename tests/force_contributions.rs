//! What drives the max actuator force (and so the jam): the HLM stack of the coupled output,
//! each source at its ends through the assembly and the force solver, against finite
//! differences taken here on the solver alone, and against the Monte Carlo sigma.

use std::path::Path;

use flapstack::input::AssemblyFile;
use flapstack::mechanism::SampleInputs;
use flapstack::study::Coupling;
use flapstack::study::result::StudyResult;
use flapstack::study::run::{Provenance, Study, finish, force_contributions};

fn load(name: &str) -> AssemblyFile {
    flapstack::input::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assemblies")
            .join(name),
    )
    .unwrap()
}

fn study_result(file: &AssemblyFile, samples: u64) -> StudyResult {
    let asm = file.assembly.as_ref().unwrap();
    let study = Study::new(asm, file.coupling.as_ref()).unwrap();
    let partial = study
        .run(
            samples,
            asm.study.seed,
            None,
            None,
            &flapstack::montecarlo::NoObserver,
        )
        .unwrap();
    let prov = Provenance {
        name: &file.name,
        description: &file.description,
        fingerprint: &file.fingerprint,
        warnings: vec![],
        assumptions: vec![],
        tolerance_scale: 1.0,
    };
    let timing = flapstack::study::result::Timing {
        elapsed_s: 1.0,
        samples_per_s: 1.0,
        threads: 1,
        date: String::new(),
        peak_rss_bytes: None,
    };
    finish(&study, &partial, asm.study.confidence, prov, timing).unwrap()
}

fn force(c: &Coupling, x: &SampleInputs) -> f64 {
    c.solver.solve(x).max_actuator_force_n
}

/// The shipped flap: the in-flight load case (2.5 deg mean, +/-2.4 deg at 3 sigma on track 1)
/// drives the force; the panel modulus (1 +/- 0.06) comes second; the assembly tolerances
/// move track angles by hundredths of a degree.
#[test]
fn the_in_flight_load_case_drives_the_shipped_flaps_force() {
    let file = load("fowler_flap.toml");
    let asm = file.assembly.as_ref().unwrap();
    let c = file.coupling.as_ref().unwrap();
    // Solver inputs at nominal: the measures with every input at its mean (the jack twist's
    // systematic track angles and fits, the load case's 2.5 deg on track 1, the stiffness
    // scale 1) through the coupling.
    let mut s = asm.scratch();
    asm.set_nominal(&mut s);
    let mut meas = vec![0.0; asm.measures.len()];
    asm.evaluate(&mut s, &mut meas).unwrap();
    let drawn: Vec<f64> = asm.measures.iter().map(|m| m.drawn).collect();
    let x0 = c.inputs(&meas, &drawn);
    assert!((x0.stiffness_scale - 1.0).abs() < 1e-15);
    let (rollers, k) = c.map.flight.clone().unwrap();
    assert_eq!(rollers, vec![0]);
    assert!((meas[k] - 2.5f64.to_radians()).abs() < 1e-15);
    let at = |dm: f64, ds: f64| {
        let mut x = x0;
        x.misalign_rad[0] += dm.to_radians();
        x.stiffness_scale += ds;
        force(c, &x)
    };
    let f0 = at(0.0, 0.0);
    let (f_lo, f_hi) = (at(-2.4, 0.0), at(2.4, 0.0));
    let (p_lo, p_hi) = (at(0.0, -0.06), at(0.0, 0.06));
    // The force is monotone across each input's range (one end above the nominal force, the
    // other below), so the secant through both ends is the half-range.
    assert!((f_hi - f0) * (f_lo - f0) < 0.0);
    assert!((p_hi - f0) * (p_lo - f0) < 0.0);
    // Secant half-range over +/-3 sigma, divided by 3: the sigma contribution.
    let s_flight = 0.5 * (f_hi - f_lo).abs() / 3.0;
    let s_modulus = 0.5 * (p_hi - p_lo).abs() / 3.0;

    let fc = force_contributions(&Study::new(asm, Some(c)).unwrap()).unwrap();
    assert!(
        (fc.nominal_n - f0).abs() < 1e-6 * f0,
        "{} vs {f0}",
        fc.nominal_n
    );
    let top = &fc.contributors[0];
    assert_eq!(top.source, "variation flight_torsion");
    assert!(
        (top.sigma - s_flight).abs() < 1e-6 * s_flight,
        "{} vs {s_flight}",
        top.sigma
    );
    assert!((top.low - f_lo).abs() < 1e-6 * f0 && (top.high - f_hi).abs() < 1e-6 * f0);
    let second = &fc.contributors[1];
    assert_eq!(second.source, "variation panel_modulus");
    assert!((second.sigma - s_modulus).abs() < 1e-6 * s_modulus);
    // Share: the two sources' variances in closed form; the assembly tolerances hold the
    // rest, under 0.1 %.
    let share = s_flight * s_flight / (s_flight * s_flight + s_modulus * s_modulus);
    assert!(
        top.variance_share <= share && top.variance_share > share - 1e-3,
        "{} vs {share}",
        top.variance_share
    );
    assert!(top.variance_share > 0.99);
    let total: f64 = fc.contributors.iter().map(|c| c.variance_share).sum();
    assert!((total - 1.0).abs() < 1e-12);
    // The linearised sigma against the Monte Carlo's (the force is mildly convex in the
    // misalignment, so within 10 %, not exactly).
    let r = study_result(&file, 40_000);
    let m = r.mechanism.as_ref().unwrap();
    assert_eq!(m.force_contributions, fc);
    let mc = m.max_force.capability.sigma_overall;
    assert!(
        (fc.rss_sigma_n - mc).abs() < 0.1 * mc,
        "RSS {} N, Monte Carlo {mc} N",
        fc.rss_sigma_n
    );
}

/// Four track twists of N(0, 1 deg) on the rigid Table 1 panel without load: the force is
/// smallest with aligned tracks and grows with either sense of twist, so the secant through
/// both ends would say nothing; each twist's larger departure from the aligned force is its
/// half-range instead. Every share against the solver alone.
#[test]
fn twists_about_aligned_tracks_are_ranked_by_their_departure() {
    let file = load("force_only_jam.toml");
    let asm = file.assembly.as_ref().unwrap();
    let c = file.coupling.as_ref().unwrap();
    let x0 = c.base;
    let f0 = force(c, &x0);
    let sigma: Vec<f64> = (0..4)
        .map(|i| {
            let mut x = x0;
            x.misalign_rad[i] = 3f64.to_radians();
            let up = force(c, &x) - f0;
            x.misalign_rad[i] = -3f64.to_radians();
            let down = force(c, &x) - f0;
            // A minimum at aligned tracks: both ends above it.
            assert!(up > 0.0 && down > 0.0, "track {}: {up} {down}", i + 1);
            up.max(down) / 3.0
        })
        .collect();
    let total: f64 = sigma.iter().map(|s| s * s).sum();
    let fc = force_contributions(&Study::new(asm, Some(c)).unwrap()).unwrap();
    assert_eq!(fc.contributors.len(), 4);
    let mut want: Vec<(String, f64)> = sigma
        .iter()
        .enumerate()
        .map(|(i, s)| (format!("variation track{}_twist", i + 1), s * s / total))
        .collect();
    want.sort_by(|a, b| b.1.total_cmp(&a.1));
    for (got, (name, share)) in fc.contributors.iter().zip(&want) {
        assert_eq!(&got.source, name);
        assert!(
            (got.variance_share - share).abs() < 1e-9,
            "{name}: {} vs {share}",
            got.variance_share
        );
    }
    assert!((fc.rss_sigma_n - total.sqrt()).abs() < 1e-9 * total.sqrt());
}
