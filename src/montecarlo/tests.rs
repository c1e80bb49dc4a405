//! Tests of the whole runner: known answers of a toy model, bit-identity across thread counts,
//! shard splits and JSON round trips, pinned values, merge errors, memory and the sink.

use std::sync::Mutex;

use rand::rngs::ChaCha8Rng;
use rand::{Rng, RngExt, SeedableRng};
use rand_distr::StandardNormal;
use statrs::distribution::{Continuous, ContinuousCDF, Normal};

use super::summary::tests::kendall_stuart_variance;
use super::*;
use crate::stats::SpecLimits;

/// Four standard normals z0..z3 per sample. Outputs: [z0 + 2 z1 + 3 z2 + 4 z3 (sigma
/// sqrt(30)), z0, u ~ U(-1, 1) (variance 1/3), 1{z0 > threshold}]; the indicator is NaN when
/// z0 < unknown_below.
struct Toy {
    threshold: f64,
    unknown_below: f64,
}

const TOY: Toy = Toy {
    threshold: 2.0,
    unknown_below: f64::NEG_INFINITY,
};

impl SampleModel for Toy {
    type Scratch = Vec<f64>;
    fn outputs(&self) -> usize {
        4
    }
    fn scratch(&self) -> Vec<f64> {
        vec![0.0; 4]
    }
    fn sample(&self, rng: &mut ChaCha8Rng, z: &mut Vec<f64>, out: &mut [f64]) {
        for v in z.iter_mut() {
            *v = rng.sample(StandardNormal);
        }
        out[0] = z[0] + 2.0 * z[1] + 3.0 * z[2] + 4.0 * z[3];
        out[1] = z[0];
        out[2] = rng.random_range(-1.0..1.0);
        out[3] = if z[0] < self.unknown_below {
            f64::NAN
        } else {
            f64::from(u8::from(z[0] > self.threshold))
        };
    }
}

fn specs() -> Vec<OutputSpec> {
    let spec = |name: &str, limits| OutputSpec {
        name: name.into(),
        reference: 0.0,
        limits,
    };
    vec![
        spec("sum", SpecLimits::new(Some(-15.0), Some(15.0)).unwrap()),
        spec("z0", SpecLimits::none()),
        spec("uniform", SpecLimits::none()),
        spec("jammed", SpecLimits::none()),
    ]
}

/// 99_877 samples in 100 batches of 1000 (the last one 877), 15 groups of 7 batches (the last
/// one 2): short batch, short group, and enough groups for 3 shards.
fn layout_settings(seed: u64) -> RunSettings {
    RunSettings {
        seed,
        samples: 99_877,
        batch_size: 1000,
        group_batches: 7,
        event_output: Some(3),
    }
}

fn run_toy(settings: &RunSettings, shard: Option<Shard>) -> Result<Partial, McError> {
    run(&TOY, &specs(), settings, shard, None, &NoObserver)
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// Standard normal distribution (statrs, independent of the runner).
fn std_normal() -> Normal {
    Normal::standard()
}

#[test]
fn toy_model_known_answers() {
    let settings = RunSettings {
        event_output: Some(3),
        ..RunSettings::new(2024, 200_000)
    };
    let partial = run_toy(&settings, None).unwrap();
    assert!(partial.is_complete());
    let s = summarize(&partial, 0.95).unwrap();
    assert_eq!((s.samples, s.seed, s.outputs.len()), (200_000, 2024, 4));

    // Sum: mean 0, sigma sqrt(1 + 4 + 9 + 16) = sqrt(30), within 4 MC standard errors.
    let sum = &s.outputs[0].capability;
    assert!(sum.mean.abs() < 4.0 * sum.se_mean, "{}", sum.mean);
    assert!((sum.sigma_overall - 30f64.sqrt()).abs() < 4.0 * sum.se_sigma);
    assert!((sum.se_mean - (30.0f64 / 2e5).sqrt()).abs() < 0.01 * sum.se_mean);
    // P(|sum| > 15) = 2 Φ(-15/sqrt(30)) = 0.0061699 (normal table); exact counts, CP interval.
    let out_of_spec = 2.0 * std_normal().cdf(-15.0 / 30f64.sqrt());
    assert!((out_of_spec - 0.0061699).abs() < 1e-7);
    let ppm = sum.ppm_total_observed.unwrap();
    assert!(
        ppm.lower <= out_of_spec * 1e6 && out_of_spec * 1e6 <= ppm.upper,
        "{ppm:?}"
    );
    let counted = s.outputs[0].below_lsl + s.outputs[0].above_usl;
    assert_eq!(ppm.value, counted as f64 / 2e5 * 1e6);

    // Uniform(-1, 1): mean 0, variance 1/3.
    let u = &s.outputs[2].capability;
    assert!(u.mean.abs() < 4.0 * u.se_mean);
    assert!((u.sigma_overall - (1.0f64 / 3.0).sqrt()).abs() < 4.0 * u.se_sigma);
    assert!((u.excess_kurtosis + 1.2).abs() < 0.02);

    // Event z0 > 2: p = 1 - Φ(2) = 0.0227501 (normal table).
    let p = 1.0 - std_normal().cdf(2.0);
    assert!((p - 0.0227501).abs() < 1e-7);
    let ev = s.event.as_ref().unwrap();
    assert_eq!((ev.output, ev.trials, ev.unknown), (3, 200_000, 0));
    let prob = ev.probability.unwrap();
    assert!(prob.lower <= p && p <= prob.upper, "{prob:?}");
    assert_eq!(prob.value, ev.events as f64 / 2e5);
    assert!((ev.se_probability.unwrap() - (p * (1.0 - p) / 2e5).sqrt()).abs() < 2e-5);

    // E[z0 | z0 > 2] = φ(2)/(1 - Φ(2)) = 2.373216 (inverse Mills ratio).
    let (phi2, q) = (std_normal().pdf(2.0), p);
    let mills = phi2 / q;
    assert!((mills - 2.373216).abs() < 1e-6);
    let z0 = s.outputs[1].event.as_ref().unwrap();
    assert_eq!(z0.event_samples, ev.events);
    assert!((z0.mean_event.unwrap() - mills).abs() < 4.0 * z0.se_mean_event.unwrap());
    // sd(z0 | z0 > 2)² = 1 + 2λ - λ² (truncated normal), so se = sd/sqrt(n p) ≈ 0.0050.
    let sd_event = (1.0 + 2.0 * mills - mills * mills).sqrt();
    let se_expected = sd_event / (2e5 * p).sqrt();
    assert!((z0.se_mean_event.unwrap() / se_expected - 1.0).abs() < 0.1);
    assert!((z0.mean_all - s.outputs[1].capability.mean).abs() == 0.0);

    // corr(z0, 1{z0 > 2}) = E[z0 1{z0 > 2}]/sqrt(p(1 - p)) = φ(2)/sqrt(p(1 - p)) = 0.362098.
    let rho = phi2 / (p * (1.0 - p)).sqrt();
    assert!((rho - 0.362098).abs() < 1e-6);
    let r = z0.correlation.unwrap();
    // Exact asymptotic se from the mixed moments of (z0, y): E[z0^a; z0 > 2] = J_a with
    // J_0 = p, J_1 = φ(2), J_k = 2^(k-1) φ(2) + (k - 1) J_(k-2) (truncated normal recursion),
    // so μ_ab = J_a q^b + (M_a - J_a)(-p)^b with normal moments M = (1, 0, 1, 0, 3).
    let j = [p, phi2, 2.0 * phi2 + p, 6.0 * phi2, 14.0 * phi2 + 3.0 * p];
    let m = [1.0, 0.0, 1.0, 0.0, 3.0];
    let mu = |a: i32, b: i32| {
        let a = a as usize;
        j[a] * (1.0 - p).powi(b) + (m[a] - j[a]) * (-p).powi(b)
    };
    assert!((mu(1, 1) - phi2).abs() < 1e-15);
    let se_true = kendall_stuart_variance(&mu, 2e5).sqrt();
    assert!(
        (r - rho).abs() < 4.0 * se_true,
        "{r} vs {rho} (se {se_true})"
    );
    let se = z0.se_correlation.unwrap();
    assert!((se / se_true - 1.0).abs() < 0.1, "{se} vs {se_true}");
    // The sum: E[sum | event] = E[z0 | event], corr = φ(2)/sqrt(30 p (1 - p)) = 0.066110.
    let sum_ev = s.outputs[0].event.as_ref().unwrap();
    let sd_sum_event = (sd_event * sd_event + 29.0).sqrt();
    let se_sum = sd_sum_event / (2e5 * p).sqrt();
    assert!((sum_ev.mean_event.unwrap() - mills).abs() < 4.0 * se_sum);
    let r_sum = sum_ev.correlation.unwrap();
    assert!((r_sum - rho / 30f64.sqrt()).abs() < 4.0 * sum_ev.se_correlation.unwrap());
    // The uniform is independent of the event.
    let u_ev = s.outputs[2].event.as_ref().unwrap();
    assert!(u_ev.correlation.unwrap().abs() < 4.0 * u_ev.se_correlation.unwrap());
}

#[test]
fn unknown_indicators_are_excluded_from_the_event() {
    // Indicator NaN when z0 < -2.5: expected share Φ(-2.5) = 0.0062097 (normal table); the
    // event probability is then P(z0 > 2 | z0 >= -2.5) = 0.0227501/0.9937903 = 0.0228923.
    let toy = Toy {
        threshold: 2.0,
        unknown_below: -2.5,
    };
    let settings = RunSettings {
        event_output: Some(3),
        ..RunSettings::new(9, 50_000)
    };
    let partial = run(&toy, &specs(), &settings, None, None, &NoObserver).unwrap();
    let s = summarize(&partial, 0.95).unwrap();
    let ev = s.event.unwrap();
    assert_eq!(ev.trials + ev.unknown, 50_000);
    let q = std_normal().cdf(-2.5);
    assert!((q - 0.0062097).abs() < 1e-7);
    let se = (q * (1.0 - q) / 5e4).sqrt();
    assert!((ev.unknown as f64 / 5e4 - q).abs() < 4.0 * se);
    let p = (1.0 - std_normal().cdf(2.0)) / (1.0 - q);
    assert!((p - 0.0228923).abs() < 1e-6);
    let prob = ev.probability.unwrap();
    assert!(prob.lower <= p && p <= prob.upper);
    // The indicator output counts the unknowns as non-finite; z0 keeps every sample.
    assert_eq!(s.outputs[3].capability.non_finite, ev.unknown);
    assert_eq!(s.outputs[1].capability.n, 50_000);
    // Event relation of z0 uses only known indicators: all event samples are finite.
    assert_eq!(
        s.outputs[1].event.as_ref().unwrap().event_samples,
        ev.events
    );
}

#[test]
fn bit_identical_across_thread_counts_and_repeats() {
    let settings = layout_settings(7);
    let one = pool(1).install(|| run_toy(&settings, None)).unwrap();
    let two = pool(2).install(|| run_toy(&settings, None)).unwrap();
    let three = pool(3).install(|| run_toy(&settings, None)).unwrap();
    assert_eq!(one, two);
    assert_eq!(one, three);
    let (m1, m2) = (one.moments(0).unwrap(), two.moments(0).unwrap());
    assert_eq!(m1.mean().to_bits(), m2.mean().to_bits());
    assert_eq!(m1.m2().to_bits(), m2.m2().to_bits());
    let s1 = serde_json::to_string(&summarize(&one, 0.95).unwrap()).unwrap();
    let s2 = serde_json::to_string(&summarize(&two, 0.95).unwrap()).unwrap();
    assert_eq!(s1, s2);
    // The same seed again gives the same bits; another seed different numbers.
    assert_eq!(run_toy(&settings, None).unwrap(), one);
    let other = run_toy(&layout_settings(8), None).unwrap();
    assert_ne!(
        other.moments(0).unwrap().mean().to_bits(),
        m1.mean().to_bits()
    );
    assert_ne!(
        other.sketch(2).unwrap().quantile(0.5),
        one.sketch(2).unwrap().quantile(0.5)
    );
}

#[test]
fn shards_merged_in_any_order_after_json_give_the_same_bits() {
    let settings = layout_settings(7);
    let single = run_toy(&settings, None).unwrap();
    // Shards of 15 groups into 3: groups 0..5, 5..10, 10..15.
    let shards: Vec<Partial> = (0..3)
        .map(|i| {
            let p = pool(2)
                .install(|| run_toy(&settings, Some(Shard { index: i, count: 3 })))
                .unwrap();
            assert_eq!(p.groups(), u64::from(i) * 5..u64::from(i + 1) * 5);
            let json = serde_json::to_string(&p).unwrap();
            let back: Partial = serde_json::from_str(&json).unwrap();
            assert_eq!(back, p);
            back
        })
        .collect();
    assert_eq!(shards[1].samples(), 35_000..70_000);
    let shuffled = [shards[2].clone(), shards[0].clone(), shards[1].clone()];
    let merged = merge(&shuffled).unwrap();
    assert_eq!(merged, single);
    assert_eq!(
        serde_json::to_string(&merged).unwrap(),
        serde_json::to_string(&single).unwrap()
    );
    assert_eq!(
        summarize(&merged, 0.95).unwrap(),
        summarize(&single, 0.95).unwrap()
    );
    // Partial merges are allowed and compose: (2 + 1) then 0.
    let tail = merge(&[shards[2].clone(), shards[1].clone()]).unwrap();
    assert_eq!(tail.groups(), 5..15);
    assert_eq!(merge(&[tail, shards[0].clone()]).unwrap(), single);
}

#[test]
fn value_stability_seed_42() {
    // Pins the numbers: ChaCha8 (stream per batch) and rand_distr's ziggurat normal are
    // portable, so these bits must not change across platforms or thread counts.
    let p = run_toy(&RunSettings::new(42, 100_000), None).unwrap();
    let m = p.moments(0).unwrap();
    assert_eq!(m.count(), 100_000);
    // Mean 0.009998522647836516 (its MC standard error is sqrt(30/1e5) = 0.017). The batch
    // statistics are two-pass block moments over chunks of 256 samples (before: a streaming
    // update per sample, which gave ...835628, 1e-13 relative away).
    assert_eq!(
        m.mean().to_bits(),
        0x3f84_7a1a_fe3f_0600,
        "mean {:e}",
        m.mean()
    );
    assert_eq!(m.mean(), 0.009998522647836516);
}

#[test]
fn merge_errors_name_the_problem() {
    let settings = layout_settings(1);
    let shard = |i| run_toy(&settings, Some(Shard { index: i, count: 3 })).unwrap();
    let (s0, s1, s2) = (shard(0), shard(1), shard(2));

    let err = merge(&[s2.clone(), s0.clone()]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "shard 2/3 is missing (run it with --shard 2/3): samples 35000..70000 (groups 5..10) not \
         covered"
    );
    let err = summarize(&s0, 0.95).unwrap_err();
    assert_eq!(
        err.to_string(),
        "shards 2/3 to 3/3 are missing: samples 35000..99877 (groups 5..15) not covered"
    );
    let err = summarize(&merge(&[s1.clone(), s2.clone()]).unwrap(), 0.95).unwrap_err();
    assert!(err.to_string().starts_with("shard 1/3 is missing"), "{err}");

    let err = merge(&[s1.clone(), s0.clone(), s1.clone()]).unwrap_err();
    assert_eq!(
        err,
        McError::Overlap {
            start: 35_000,
            end: 70_000,
            first_group: 5,
            end_group: 10
        }
    );
    // Shard 1/2 (groups 0..7) belongs to another split than shard 2/3 (groups 5..10).
    let half = run_toy(&settings, Some(Shard { index: 0, count: 2 })).unwrap();
    assert_eq!(
        merge(&[s1.clone(), half.clone()]).unwrap_err().to_string(),
        "partials come from different settings: shard count is 3 in one and 2 in another"
    );
    // Named parts: the message names the part that differs and the first one.
    let names = ["a.json".to_string(), "b.json".to_string()];
    assert_eq!(
        merge_named(&[s1.clone(), half], &names)
            .unwrap_err()
            .to_string(),
        "b.json does not belong to the run of a.json: partials come from different settings: \
         shard count is 3 in one and 2 in another"
    );
    // Partials of different input files (one tolerance changed) are refused even though their
    // outputs have the same names and specifications.
    let (a, b) = (
        s0.clone().with_source("aaaa"),
        s1.clone().with_source("bbbb"),
    );
    let c = s2.clone().with_source("aaaa");
    let names = ["p1".to_string(), "p2".to_string(), "p3".to_string()];
    let err = merge_named(&[a.clone(), b, c.clone()], &names).unwrap_err();
    assert_eq!(
        err.to_string(),
        "p2 does not belong to the run of p1: partials come from different input files \
         (fingerprints \"aaaa\" and \"bbbb\"); run every shard on the same file"
    );
    let whole = merge(&[a, s1.clone().with_source("aaaa"), c]).unwrap();
    assert_eq!(whole.source(), "aaaa");
    assert_eq!(whole.shards(), Some((0, 1, 1)));
    // A partial whose groups are not whole shards of its split is refused.
    let mut cut = s1.clone();
    cut.end_group -= 1;
    assert!(
        matches!(cut.check().unwrap_err(), McError::InvalidPartial(m) if m.contains("whole shards"))
    );

    let other_seed = run_toy(&layout_settings(2), Some(Shard { index: 1, count: 3 })).unwrap();
    let err = merge(&[s0.clone(), other_seed]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "partials come from different seeds 1 and 2"
    );

    let mut s = layout_settings(1);
    s.batch_size = 500;
    let other_batch = run_toy(&s, Some(Shard { index: 1, count: 3 })).unwrap();
    assert_eq!(
        merge(&[s0.clone(), other_batch]).unwrap_err().to_string(),
        "partials come from different settings: batch_size is 1000 in one and 500 in another"
    );
    let mut specs2 = specs();
    specs2[0].limits = SpecLimits::new(Some(-10.0), Some(10.0)).unwrap();
    let other_spec = run(
        &TOY,
        &specs2,
        &settings,
        Some(Shard { index: 1, count: 3 }),
        None,
        &NoObserver,
    )
    .unwrap();
    assert!(matches!(
        merge(&[s0.clone(), other_spec]).unwrap_err(),
        McError::SpecMismatch(_)
    ));
    let mut old = s1.clone();
    old.version = "0.0.1".into();
    assert!(matches!(
        merge(&[s0.clone(), old]).unwrap_err(),
        McError::VersionMismatch { .. }
    ));
    assert_eq!(merge(&[]).unwrap_err(), McError::NoParts);
    assert_eq!(s1.shards(), Some((1, 2, 3)));

    // A tampered file: one count changed.
    let mut json: serde_json::Value = serde_json::to_value(&s1).unwrap();
    json["stats"][0]["below_lsl"] = serde_json::json!(1_000_000);
    let bad: Partial = serde_json::from_value(json).unwrap();
    assert!(matches!(
        merge(&[s0, bad, s2]).unwrap_err(),
        McError::InvalidPartial(_)
    ));
}

#[test]
fn bad_settings_are_refused() {
    let ok = layout_settings(1);
    let err = |s: &RunSettings, shard| run_toy(s, shard).unwrap_err();
    assert_eq!(
        err(&RunSettings { samples: 0, ..ok }, None),
        McError::NoSamples
    );
    assert_eq!(
        err(
            &RunSettings {
                batch_size: 0,
                ..ok
            },
            None
        ),
        McError::BatchSize
    );
    assert_eq!(
        err(
            &RunSettings {
                group_batches: 0,
                ..ok
            },
            None
        ),
        McError::GroupBatches
    );
    assert_eq!(
        err(
            &RunSettings {
                event_output: Some(4),
                ..ok
            },
            None
        ),
        McError::EventOutput {
            index: 4,
            outputs: 4
        }
    );
    assert_eq!(
        err(&ok, Some(Shard { index: 3, count: 3 })),
        McError::ShardIndex { index: 3, count: 3 }
    );
    assert_eq!(
        err(&ok, Some(Shard { index: 0, count: 0 })),
        McError::ShardCount
    );
    let msg = err(
        &ok,
        Some(Shard {
            index: 0,
            count: 16,
        }),
    )
    .to_string();
    assert_eq!(
        msg,
        "cannot split a run of 15 groups (7000 samples each) into 16 shards: at most 15 \
         shards; lower the shard count, or the batch size or group size"
    );
    let three = &specs()[..3];
    assert_eq!(
        run(&TOY, three, &ok, None, None, &NoObserver).unwrap_err(),
        McError::OutputCount { specs: 3, model: 4 }
    );
    let mut nan_ref = specs();
    nan_ref[1].reference = f64::NAN;
    let e = run(&TOY, &nan_ref, &ok, None, None, &NoObserver).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("output \"z0\": quantile sketch reference"),
        "{e}"
    );
    // An event output that is not 0/1/NaN: output 1 (z0) as the indicator fails at sample 0.
    let e = run_toy(
        &RunSettings {
            event_output: Some(1),
            ..ok
        },
        None,
    )
    .unwrap_err();
    assert!(
        matches!(e, McError::EventValue { sample: 0, ref name, .. } if name == "z0"),
        "{e}"
    );
    assert!(matches!(
        summarize(&run_toy(&ok, None).unwrap(), 1.0),
        Err(McError::Confidence(_))
    ));
}

/// Two raw 32-bit draws per sample, as f64.
struct Raw;

impl SampleModel for Raw {
    type Scratch = ();
    fn outputs(&self) -> usize {
        2
    }
    fn scratch(&self) {}
    fn sample(&self, rng: &mut ChaCha8Rng, _: &mut (), out: &mut [f64]) {
        out[0] = f64::from(rng.next_u32());
        out[1] = f64::from(rng.next_u32());
    }
}

#[derive(Default)]
struct Recorder(Mutex<Vec<(u64, u64)>>);

impl Observer for Recorder {
    fn progress(&self, done: u64, total: u64) {
        self.0.lock().unwrap().push((done, total));
    }
}

#[test]
fn sink_receives_every_sample_once_in_order() {
    let settings = RunSettings {
        seed: 99,
        samples: 10_007,
        batch_size: 1000,
        group_batches: 3,
        event_output: None,
    };
    let spec = |name: &str| OutputSpec {
        name: name.into(),
        reference: 2f64.powi(31),
        limits: SpecLimits::none(),
    };
    let specs = [spec("a"), spec("b")];
    let mut seen: Vec<(u64, usize)> = Vec::new();
    let mut rows: Vec<f64> = Vec::new();
    let mut sink = |first: u64, batch: &[f64]| {
        seen.push((first, batch.len()));
        rows.extend_from_slice(batch);
    };
    let recorder = Recorder::default();
    let partial = pool(2)
        .install(|| run(&Raw, &specs, &settings, None, Some(&mut sink), &recorder))
        .unwrap();
    // 11 batches: 10 of 1000 samples and one of 7, in order.
    let expected: Vec<(u64, usize)> = (0..11)
        .map(|b| (b * 1000, if b < 10 { 2000 } else { 14 }))
        .collect();
    assert_eq!(seen, expected);
    // Independent regeneration of the documented streams: seed_from_u64(99), stream b.
    let mut regen = Vec::new();
    for b in 0..11u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(99);
        rng.set_stream(b);
        for _ in 0..(if b < 10 { 1000 } else { 7 }) {
            regen.push(f64::from(rng.next_u32()));
            regen.push(f64::from(rng.next_u32()));
        }
    }
    assert_eq!(rows, regen);
    // The statistics saw the same samples.
    let m = partial.moments(1).unwrap();
    let mean = rows.iter().skip(1).step_by(2).sum::<f64>() / 10_007.0;
    assert!((m.mean() - mean).abs() < 1e-6 * mean);
    assert_eq!(m.count(), 10_007);
    // Progress: starts at 0, never decreases, ends at the total.
    let calls = recorder.0.into_inner().unwrap();
    assert_eq!(calls.first(), Some(&(0, 10_007)));
    assert_eq!(calls.last(), Some(&(10_007, 10_007)));
    assert!(calls.windows(2).all(|w| w[0].0 <= w[1].0));
}

#[test]
fn partial_size_grows_only_with_groups() {
    // Batches of 1000 in groups of 10: 1e5 samples give 10 groups, 1e6 give 100.
    let size = |samples: u64| {
        let settings = RunSettings {
            batch_size: 1000,
            group_batches: 10,
            event_output: Some(3),
            ..RunSettings::new(3, samples)
        };
        let p = run_toy(&settings, None).unwrap();
        let total = serde_json::to_string(&p).unwrap().len();
        let sketches: usize = (0..4)
            .map(|j| serde_json::to_string(p.sketch(j).unwrap()).unwrap().len())
            .sum();
        (total, sketches, p.groups().end)
    };
    let (small, small_sketch, g_small) = size(100_000);
    let (large, large_sketch, g_large) = size(1_000_000);
    assert_eq!((g_small, g_large), (10, 100));
    // The sketches are bounded (their range grows like log n): far less than 10x.
    assert!(
        large_sketch < 2 * small_sketch,
        "{small_sketch} -> {large_sketch}"
    );
    // The rest is the group lists: the same size per group.
    let per_group_small = (small - small_sketch) as f64 / 10.0;
    let per_group_large = (large - large_sketch) as f64 / 100.0;
    assert!(
        (per_group_large / per_group_small - 1.0).abs() < 0.1,
        "{per_group_small} vs {per_group_large} bytes per group"
    );
    // Absolute bound: 4 outputs x (3 moments + pooled + co-moment) in a few KB per group.
    assert!(per_group_large < 5_000.0, "{per_group_large}");
    assert!(large < small * 10, "{small} -> {large}");
}

/// Twenty cheap outputs from one 64-bit draw: measures the runner's cost per sample beyond the
/// model. Run with `cargo test --release --lib montecarlo::tests::overhead -- --ignored
/// --nocapture`.
struct Twenty;

impl SampleModel for Twenty {
    type Scratch = ();
    fn outputs(&self) -> usize {
        20
    }
    fn scratch(&self) {}
    fn sample(&self, rng: &mut ChaCha8Rng, _: &mut (), out: &mut [f64]) {
        let u = rng.next_u64();
        for (j, o) in out.iter_mut().enumerate() {
            *o = (u.rotate_left(3 * j as u32) >> 11) as f64 * (1.0 / (1u64 << 53) as f64) - 0.5;
        }
    }
}

#[test]
#[ignore = "timing; run in release"]
fn overhead() {
    use crate::stats::{Moments, QuantileSketch};
    let n = 2_000_000u64;
    let specs: Vec<OutputSpec> = (0..20)
        .map(|j| OutputSpec {
            name: format!("o{j}"),
            reference: 0.0,
            limits: SpecLimits::new(Some(-0.49), Some(0.49)).unwrap(),
        })
        .collect();
    let settings = RunSettings::new(1, n);
    let per = |t: std::time::Instant| t.elapsed().as_secs_f64() / n as f64 * 1e9;
    // The model alone.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut out = [0.0; 20];
    let mut acc = 0.0;
    let t = std::time::Instant::now();
    for _ in 0..n {
        Twenty.sample(&mut rng, &mut (), &mut out);
        acc += out[7];
    }
    let model = per(t);
    // The model plus the bare statistics primitives: one Moments and one sketch per output.
    let mut moments = vec![Moments::new(); 20];
    let mut sketches = vec![QuantileSketch::new(0.0).unwrap(); 20];
    let t = std::time::Instant::now();
    for _ in 0..n {
        Twenty.sample(&mut rng, &mut (), &mut out);
        for ((m, s), &x) in moments.iter_mut().zip(sketches.iter_mut()).zip(&out) {
            m.push(x);
            s.push(x);
        }
    }
    let primitives = per(t) - model;
    acc += moments[3].mean() + sketches[3].count() as f64;
    // The runner on one thread, and on two.
    let t = std::time::Instant::now();
    let p = pool(1)
        .install(|| run(&Twenty, &specs, &settings, None, None, &NoObserver))
        .unwrap();
    let one = per(t);
    let t = std::time::Instant::now();
    let two = pool(2)
        .install(|| run(&Twenty, &specs, &settings, None, None, &NoObserver))
        .unwrap();
    let two_threads = per(t);
    eprintln!(
        "20 outputs, ns per sample: model {model:.1}; Moments + sketch pushes {primitives:.1}; \
         run on 1 thread {one:.1} (runner beyond model and pushes {:.1}); 2 threads \
         {two_threads:.1} [{acc:.1}]",
        one - model - primitives
    );
    assert_eq!(p, two);
    assert_eq!(p.moments(0).unwrap().count(), n);
    assert!(one < 3.0 * (model + primitives) + 100.0);
}
