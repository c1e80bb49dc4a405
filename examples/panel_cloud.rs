//! Force-only throughput of the general panel solver over a Monte Carlo-like cloud, with the
//! contact solver's work per solve:
//! `cargo run --release --example panel_cloud -- [SAMPLES] [CLEARANCE_MM] [PANEL]`.
//! Panels: the shipped slat (`assemblies/slat_two_track.toml`, 4 rollers x 1 actuator, arc
//! tracks), the shipped three-track flap (3 x 2), and two larger flaps from the panel FE model:
//! four tracks with two rollers on each outer track (6 x 3) and four tracks with two rollers
//! each (8 x 4). Cloud: track angles N(0, 0.5 deg), misfits N(0, 0.1 mm), every clearance
//! CLEARANCE_MM (default 0.3 mm), stiffness scale N(1, 0.02), seeded. Prints solves per second
//! on one thread and on the rayon pool (RAYON_NUM_THREADS to choose), the steps that needed
//! the exhaustive contact search, and the mean contact-state solves per step. PANEL (a part of
//! a panel's name, e.g. `8x4`) runs that panel alone.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use flapstack::fe::PanelModel;
use flapstack::fe::shipped::{benchmark_solver, four_track_six_rollers};
use flapstack::mechanism::{PanelSolver, SampleInputs};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

fn shipped(path: &str) -> (PanelSolver, SampleInputs) {
    let file = flapstack::input::load(Path::new(path)).expect("shipped assembly");
    let mech = file.mechanism.expect("mechanism section");
    (mech.solver(), mech.nominal())
}

fn cloud(nominal: &SampleInputs, n: usize, clearance_m: f64) -> Vec<SampleInputs> {
    let mut rng = ChaCha8Rng::seed_from_u64(20261213);
    let angle = Normal::new(0.0, 0.5f64.to_radians()).expect("valid sigma");
    let misfit = Normal::new(0.0, 0.1e-3).expect("valid sigma");
    let scale = Normal::new(1.0, 0.02).expect("valid sigma");
    (0..n)
        .map(|_| {
            let mut x = *nominal;
            for i in 0..x.rollers() {
                x.misalign_rad[i] = angle.sample(&mut rng);
                x.offset_m[i] = misfit.sample(&mut rng);
                x.clearance_m[i] = clearance_m;
            }
            x.stiffness_scale = scale.sample(&mut rng);
            x
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let samples: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let clearance_mm: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.3);
    let only = args.get(3).cloned().unwrap_or_default();
    let eight = PanelModel::bare(
        (0.0, 0.9),
        (0.0, 3.6),
        (4, 24),
        flapstack::fe::frame::AL7050,
        flapstack::fe::shipped::FLAP_STRUCTURE,
    )
    .with_rollers_and_actuators(
        &[
            [0.2, 0.2, -0.12],
            [0.7, 0.2, -0.12],
            [0.2, 1.3, -0.12],
            [0.7, 1.3, -0.12],
            [0.2, 2.3, -0.12],
            [0.7, 2.3, -0.12],
            [0.2, 3.4, -0.12],
            [0.7, 3.4, -0.12],
        ],
        &[
            [0.25, 0.75, -0.15],
            [0.25, 1.8, -0.15],
            [0.25, 2.85, -0.15],
            [0.25, 3.3, -0.15],
        ],
        2,
    );
    let six =
        four_track_six_rollers(&[[0.25, 0.75, -0.15], [0.25, 1.8, -0.15], [0.25, 2.85, -0.15]]);
    let panels = [
        (
            "slat_two_track.toml 4x1",
            shipped("assemblies/slat_two_track.toml"),
        ),
        (
            "three_track_flap.toml 3x2",
            shipped("assemblies/three_track_flap.toml"),
        ),
        (
            "FE flap 6x3",
            (benchmark_solver(&six, 6, 3), SampleInputs::aligned(6)),
        ),
        (
            "FE flap 8x4",
            (benchmark_solver(&eight, 8, 4), SampleInputs::aligned(8)),
        ),
    ];
    for (name, (solver, nominal)) in panels.iter().filter(|(name, _)| name.contains(&only)) {
        let xs = cloud(nominal, samples, clearance_mm * 1e-3);
        let t = Instant::now();
        let mut fallback = 0u64;
        let mut iterations = 0u64;
        // A digest of the bits of every solve's peaks (the largest actuator force and its
        // stroke, each roller's largest reaction), to tell two builds' results apart.
        let mut digest = 0u64;
        for x in &xs {
            let s = black_box(solver.solve(black_box(x)));
            fallback += u64::from(s.fallback_steps);
            iterations += u64::from(s.contact_iterations);
            let mut h = s.max_actuator_force_n.to_bits() ^ s.max_stroke_m.to_bits().rotate_left(7);
            for f in s.per_roller_max_n.as_slice() {
                h = h.rotate_left(13) ^ f.to_bits();
            }
            digest = digest.rotate_left(5) ^ h;
        }
        let one = samples as f64 / t.elapsed().as_secs_f64();
        let t = Instant::now();
        let check: f64 = xs
            .par_iter()
            .map(|x| black_box(solver.solve(black_box(x))).max_actuator_force_n)
            .sum();
        let pool = samples as f64 / t.elapsed().as_secs_f64();
        let steps = (samples * solver.steps().len()) as f64;
        println!(
            "{name}: {samples} samples, clearance {clearance_mm} mm: {one:.3e} solves/s on 1 thread, {pool:.3e} on {} threads; exhaustive-search steps {fallback} of {steps}, {:.2} contact-state solves per step (mean max actuator force {:.1} N; digest {digest:016x})",
            rayon::current_num_threads(),
            iterations as f64 / steps,
            check / samples as f64
        );
    }
}
