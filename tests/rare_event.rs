//! Rare-event estimation on the study model, against exact probabilities and plain Monte Carlo.

use flapstack::study::rare::{EventSpec, RareMethod, RareSettings, estimate};
use flapstack::study::run::Study;
use statrs::distribution::{ContinuousCDF, Normal};
use std::path::Path;

/// A stack of four normal blocks (zones 0.10 mm at 3 sigma each: sigma 0.016667 mm, total
/// 0.033333 mm) with the gap's USL `beta` sigmas above its mean.
fn normal_stack(beta: f64) -> String {
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/linear_stack.toml"),
    )
    .unwrap();
    let sigma = (4.0f64).sqrt() * 0.1 / 6.0; // mm
    let usl = 0.5 + beta * sigma;
    base.replace(", dist = \"uniform\"", "")
        .replace(", dist = \"triangular\"", "")
        .replace("value = \"0.08 mm\"", "value = \"0.10 mm\"")
        .replace("value = \"0.06 mm\"", "value = \"0.10 mm\"")
        .replace(
            "{ feature = \"lid\", kind = \"profile\", value = \"0.10 mm\", datums = \"A\" },",
            "",
        )
        .replace(
            "lsl = \"0.4 mm\"\nusl = \"0.6 mm\"",
            &format!("usl = \"{usl:.12} mm\""),
        )
}

fn load_text(text: String) -> flapstack::input::AssemblyFile {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/rare_test.toml");
    flapstack::input::parse(&p, text).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn importance_sampling_hits_phi_minus_beta_on_a_normal_stack() {
    let beta = 4.75;
    let exact = Normal::standard().cdf(-beta); // 1.0171e-6
    let file = load_text(normal_stack(beta));
    let asm = file.assembly.as_ref().unwrap();
    let study = Study::new(asm, None).unwrap();
    let ev = estimate(
        &study,
        EventSpec {
            output: 0,
            lower: None,
            upper: Some(asm.measures[0].usl.unwrap()),
        },
        RareSettings {
            method: RareMethod::ImportanceSampling,
            seed: 1,
            confidence: 0.95,
        },
    )
    .unwrap();
    let r = &ev.result;
    eprintln!(
        "IS: {:e} vs exact {exact:e}, CoV {:?}, {} evaluations",
        r.probability, r.cov, r.evaluations
    );
    assert!((r.probability / exact - 1.0).abs() < 0.15);
    assert!(r.evaluations <= 100_000);
    assert!(r.ci_low <= exact && exact <= r.ci_high);
    // Honest CoV: over 12 seeds the spread of the estimates matches the reported CoV within 2x.
    let mut est = Vec::new();
    let mut covs = Vec::new();
    for seed in 10..22 {
        let e = estimate(
            &study,
            EventSpec {
                output: 0,
                lower: None,
                upper: Some(asm.measures[0].usl.unwrap()),
            },
            RareSettings {
                method: RareMethod::ImportanceSampling,
                seed,
                confidence: 0.95,
            },
        )
        .unwrap();
        est.push(e.result.probability);
        covs.push(e.result.cov.unwrap());
    }
    let m = est.iter().sum::<f64>() / est.len() as f64;
    let sd = (est.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (est.len() - 1) as f64).sqrt();
    let cov_mean = covs.iter().sum::<f64>() / covs.len() as f64;
    eprintln!("spread {:.4} vs reported CoV {:.4}", sd / m, cov_mean);
    assert!(
        sd / m < 2.0 * cov_mean && sd / m > 0.5 * cov_mean,
        "{} vs {}",
        sd / m,
        cov_mean
    );
}

#[test]
fn subset_simulation_covers_phi_minus_beta() {
    let beta = 4.75;
    let exact = Normal::standard().cdf(-beta);
    let file = load_text(normal_stack(beta));
    let asm = file.assembly.as_ref().unwrap();
    let study = Study::new(asm, None).unwrap();
    let ev = estimate(
        &study,
        EventSpec {
            output: 0,
            lower: None,
            upper: Some(asm.measures[0].usl.unwrap()),
        },
        RareSettings {
            method: RareMethod::SubsetSimulation,
            seed: 3,
            confidence: 0.95,
        },
    )
    .unwrap();
    let r = &ev.result;
    eprintln!(
        "subset: {:e} vs exact {exact:e}, CoV {:?}, {} evaluations",
        r.probability, r.cov, r.evaluations
    );
    assert!(r.evaluations <= 100_000);
    // Subset simulation's own CoV is ~0.1-0.15 here: assert within 3 of its CoVs.
    let cov = r.cov.unwrap();
    assert!(
        (r.probability / exact - 1.0).abs() < 3.0 * cov,
        "{} vs {exact}",
        r.probability
    );
}

#[test]
fn jam_probability_by_importance_sampling_agrees_with_monte_carlo() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
    let file = flapstack::input::load(&p).unwrap();
    let asm = file.assembly.as_ref().unwrap();
    let study = Study::new(asm, file.coupling.as_ref()).unwrap();
    let k = study
        .outputs()
        .iter()
        .position(|o| o.name == "max_actuator_force")
        .unwrap();
    let limit = file.coupling.as_ref().unwrap().limit_n();
    let ev = estimate(
        &study,
        EventSpec {
            output: k,
            lower: None,
            upper: Some(limit),
        },
        RareSettings {
            method: RareMethod::ImportanceSampling,
            seed: 5,
            confidence: 0.95,
        },
    )
    .unwrap();
    let partial = study
        .run(100_000, 99, None, None, &flapstack::montecarlo::NoObserver)
        .unwrap();
    let s = flapstack::montecarlo::summarize(&partial, 0.95).unwrap();
    let mc = s.event.unwrap().probability.unwrap();
    eprintln!(
        "IS {:e} [{:e}, {:e}], MC {:e} [{:e}, {:e}]",
        ev.result.probability, ev.result.ci_low, ev.result.ci_high, mc.value, mc.lower, mc.upper
    );
    assert!(
        ev.result.ci_low <= mc.upper && mc.lower <= ev.result.ci_high,
        "intervals do not overlap"
    );
    // Deterministic for a seed.
    let again = estimate(
        &study,
        EventSpec {
            output: k,
            lower: None,
            upper: Some(limit),
        },
        RareSettings {
            method: RareMethod::ImportanceSampling,
            seed: 5,
            confidence: 0.95,
        },
    )
    .unwrap();
    assert_eq!(
        again.result.probability.to_bits(),
        ev.result.probability.to_bits()
    );
}
