//! The four-sample pass of the assembly kernel against the one-sample evaluation: for every
//! shipped assembly, lane i of `evaluate4` must be bit for bit what `evaluate` gives sample i
//! (the Monte Carlo results may not depend on how samples are grouped), including samples whose
//! deviations are blown up far beyond their tolerances (large rotations take the exact
//! Rodrigues branch), samples that fail (NaN frames) and lanes whose twist is exactly zero next to lanes
//! with twist.

use flapstack::assembly::Assembly;
use flapstack::assembly::model::Effect;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

mod common;

use common::load_assembly as load;

/// Runs `groups` four-sample passes; returns (passes that succeeded, samples that failed alone).
fn compare(asm: &Assembly, groups: usize, seed: u64) -> (usize, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = asm.scratch();
    let m = asm.measures.len();
    let mut one = vec![0.0; m];
    let (mut ok_passes, mut failed_samples) = (0, 0);
    // Scale of the deviations per group: as drawn, 30x (rotations beyond the 0.01 rad series)
    // and 3000x.
    let scales = [1.0, 30.0, 3000.0];
    for g in 0..groups {
        let scale = scales[g % scales.len()];
        let mut rows = Vec::new();
        for lane in 0..4 {
            asm.draw(&mut rng, &mut s);
            for (k, input) in asm.inputs.iter().enumerate() {
                let mean = input.dist.mean();
                let mut v = mean + (s.values[k] - mean) * scale;
                // Twist exactly at its nominal (zero) in some lanes only.
                if matches!(input.effect, Effect::Variation { .. }) && (g + lane) % 3 == 0 {
                    v = mean;
                }
                if matches!(input.effect, Effect::Float { .. }) {
                    v = s.values[k];
                }
                // One lane of every third group has no finite location at all: its frames are
                // NaN, which the track-misalignment plane fit rejects.
                if g % 3 == 2
                    && lane == (g / 3) % 4
                    && matches!(
                        input.effect,
                        Effect::Translate { .. } | Effect::Rotate { .. }
                    )
                {
                    v = f64::NAN;
                }
                s.values[k] = v;
            }
            rows.push(s.values.clone());
            s.stash_lane(lane);
        }
        let pass = asm.evaluate4(&mut s);
        let mut any_failed = false;
        for (lane, row) in rows.iter().enumerate() {
            s.values.copy_from_slice(row);
            match asm.evaluate(&mut s, &mut one) {
                Ok(()) => {
                    if pass.is_ok() {
                        for (k, &x) in one.iter().enumerate() {
                            let y = s.lane_output(k, lane);
                            assert!(
                                x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()),
                                "group {g} lane {lane} measure {}: one-sample {x:e}, lane {y:e}",
                                asm.measures[k].name
                            );
                        }
                    }
                }
                Err(_) => {
                    any_failed = true;
                    failed_samples += 1;
                }
            }
        }
        match pass {
            Ok(()) => {
                assert!(
                    !any_failed,
                    "group {g}: the pass succeeded but a lane fails alone"
                );
                ok_passes += 1;
            }
            Err(e) => assert!(
                any_failed,
                "group {g}: the pass failed ({e}) but no lane does"
            ),
        }
    }
    (ok_passes, failed_samples)
}

#[test]
fn four_lanes_equal_one_sample_bit_for_bit() {
    for (name, groups) in [
        ("fowler_flap.toml", 600),
        ("fowler_flap_no_tooling.toml", 600),
        ("pin_hole_float.toml", 300),
        ("linear_stack.toml", 300),
    ] {
        let asm = load(name);
        let (ok, failed) = compare(&asm, groups, 7);
        // Only the groups with a NaN lane may fail.
        assert!(
            ok >= groups * 2 / 3,
            "{name}: {ok} of {groups} passes succeeded"
        );
        eprintln!("{name}: {ok} of {groups} passes succeeded, {failed} samples failed alone");
    }
}

#[test]
fn the_fowler_flap_exercises_failing_lanes() {
    // Samples with NaN frames fail (so a failed pass was compared lane by lane), and the others
    // build.
    let asm = load("fowler_flap.toml");
    let (ok, failed) = compare(&asm, 300, 11);
    assert_eq!(failed, 100, "one sample in every third group fails");
    assert!(ok >= 200, "{ok} of 300 passes succeeded");
}
