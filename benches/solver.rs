//! Per-sample cost of the panel force solver on the shipped flap (21 stroke steps, 0.27 mm
//! clearance, aero load, friction; linear, rigid and Hertz contact), as the Monte Carlo calls it.
//!
//! `cargo bench --bench solver` runs the criterion measurements: the fixed sample under each
//! law, and the linear law over the Monte Carlo-like cloud below; then the general solver on
//! the three-track flap (3 rollers, 2 actuators, `assemblies/three_track_flap.toml`) and on a
//! 6-roller, 3-actuator panel from the same FE model (a four-track flap with two rollers on
//! each outer track), each over its own cloud. For load-independent figures
//! (the machine's cores are shared), the same binary has a counting mode for callgrind:
//! `FLAPSTACK_SOLVES=10000 valgrind --tool=callgrind target/release/deps/solver-<hash>` solves
//! that many samples per contact law and exits (`FLAPSTACK_LAW=linear|rigid|hertz` picks one
//! law; `FLAPSTACK_SAMPLES=fixed` repeats the criterion sample instead of a Monte Carlo cloud).

use criterion::{Criterion, Throughput, criterion_group};
use flapstack::mechanism::{ContactLaw, Mechanism, PanelSolver, SampleInputs};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Uniform};
use std::hint::black_box;
use std::path::Path;

/// The shipped mechanism and the criterion sample: all four tracks slightly misaligned and
/// offset, 0.27 mm clearance (the upper end of the paper's band).
fn setup() -> (Mechanism, SampleInputs) {
    let file =
        flapstack::input::load(Path::new("assemblies/fowler_flap.toml")).expect("shipped assembly");
    let mech = file.mechanism.expect("mechanism section");
    let mut x = mech.nominal();
    x.misalign_rad = [0.8f64, -0.3, 0.5, -1.1].map(f64::to_radians).into();
    x.offset_m = [0.05e-3, -0.12e-3, 0.02e-3, 0.2e-3].into();
    x.clearance_m = [0.27e-3; 4].into();
    (mech, x)
}

/// The shipped mechanism with another contact law.
fn with_law(mech: &Mechanism, law: ContactLaw) -> PanelSolver {
    let mut spec = mech.spec().clone();
    spec.contact = law;
    Mechanism::new(spec).expect("valid law").solver()
}

const HERTZ: ContactLaw = ContactLaw::PowerLaw {
    coefficient: 1e13,
    exponent: 1.5,
};

fn bench(c: &mut Criterion) {
    let (mech, x) = setup();
    let solver = mech.solver();
    let mut g = c.benchmark_group("panel_solver");
    g.throughput(Throughput::Elements(1));
    g.bench_function("fowler_flap_21_steps_clearance_linear", |b| {
        b.iter(|| black_box(solver.solve(black_box(&x))))
    });
    let rigid = with_law(&mech, ContactLaw::Rigid);
    g.bench_function("fowler_flap_21_steps_clearance_rigid", |b| {
        b.iter(|| black_box(rigid.solve(black_box(&x))))
    });
    // The same solver over a Monte Carlo-like cloud (cycled), for the cost averaged over the
    // contact-state changes a population of samples makes.
    let samples = cloud(&x, 4096);
    let mut next = 0;
    g.bench_function("fowler_flap_21_steps_clearance_linear_cloud", |b| {
        b.iter(|| {
            next = (next + 1) % samples.len();
            black_box(solver.solve(black_box(&samples[next])))
        })
    });
    let hertz = with_law(&mech, HERTZ);
    g.bench_function("fowler_flap_21_steps_clearance_hertz", |b| {
        b.iter(|| black_box(hertz.solve(black_box(&x))))
    });
    for (name, solver, base) in [general_3x2(), general_6x3()] {
        let samples = cloud(&base, 4096);
        let mut next = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                next = (next + 1) % samples.len();
                black_box(solver.solve(black_box(&samples[next])))
            })
        });
    }
    g.finish();
}

/// The three-track flap of the shipped example (3 rollers, 2 actuators, its FE panel).
fn general_3x2() -> (&'static str, PanelSolver, SampleInputs) {
    let file = flapstack::input::load(Path::new("assemblies/three_track_flap.toml"))
        .expect("shipped assembly");
    let mech = file.mechanism.expect("mechanism section");
    let x = mech.nominal();
    ("three_track_flap_3x2_linear_cloud", mech.solver(), x)
}

/// A four-track flap with two rollers on each outer track (6 rollers, 3 actuators) from the
/// panel FE model, with the shipped flap's stroke, aero load, contact law and friction.
fn general_6x3() -> (&'static str, PanelSolver, SampleInputs) {
    use flapstack::fe::shipped::{benchmark_solver, four_track_six_rollers};
    let m = four_track_six_rollers(&[[0.25, 0.75, -0.15], [0.25, 1.8, -0.15], [0.25, 2.85, -0.15]]);
    let solver = benchmark_solver(&m, 6, 3);
    let mut x = SampleInputs::aligned(6);
    x.clearance_m = flapstack::mechanism::PerRoller::filled(6, 0.27e-3);
    ("four_track_flap_6x3_linear_cloud", solver, x)
}

/// Monte Carlo-like samples around the nominal: track angles N(0, 0.5 deg), misfits
/// N(0, 0.1 mm), clearances U(0.10, 0.27 mm) (the paper's band), stiffness N(1, 0.02).
fn cloud(nominal: &SampleInputs, n: usize) -> Vec<SampleInputs> {
    let mut rng = ChaCha8Rng::seed_from_u64(20261213);
    let angle = Normal::new(0.0, 0.5f64.to_radians()).expect("valid sigma");
    let misfit = Normal::new(0.0, 0.1e-3).expect("valid sigma");
    let clearance = Uniform::new(0.10e-3, 0.27e-3).expect("valid range");
    let scale = Normal::new(1.0, 0.02).expect("valid sigma");
    (0..n)
        .map(|_| {
            let mut x = *nominal;
            for i in 0..x.rollers() {
                x.misalign_rad[i] = angle.sample(&mut rng);
                x.offset_m[i] = misfit.sample(&mut rng);
                x.clearance_m[i] = clearance.sample(&mut rng);
            }
            x.stiffness_scale = scale.sample(&mut rng);
            x
        })
        .collect()
}

/// Counting mode for callgrind: solve `n` samples per selected law, print a checksum and the
/// mean number of contact-state updates per solve.
fn count(n: usize) {
    let (mech, x) = setup();
    let law = std::env::var("FLAPSTACK_LAW").unwrap_or_default();
    let samples = if std::env::var("FLAPSTACK_SAMPLES").as_deref() == Ok("fixed") {
        vec![x; n]
    } else {
        cloud(&x, n)
    };
    let spec = mech.spec().contact;
    let laws = [
        ("linear", spec),
        ("rigid", ContactLaw::Rigid),
        ("hertz", HERTZ),
    ];
    for (name, l) in laws {
        if !law.is_empty() && law != name {
            continue;
        }
        let solver = with_law(&mech, l);
        let (mut sum, mut updates, mut hash) = (0.0, 0u64, 0xcbf2_9ce4_8422_2325u64);
        for s in &samples {
            let r = black_box(solver.solve(black_box(s)));
            sum += r.max_actuator_force_n;
            updates += u64::from(r.contact_iterations);
            // FNV-1a over the summary's forces' bits, to compare two builds' results exactly.
            let forces = [r.max_actuator_force_n, r.max_stroke_m]
                .into_iter()
                .chain(r.per_actuator_max_n.iter().copied())
                .chain(r.per_roller_max_n.iter().copied());
            for v in forces.map(f64::to_bits).chain([r.max_step as u64]) {
                hash = (hash ^ v).wrapping_mul(0x100_0000_01b3);
            }
        }
        println!(
            "{name}: {n} solves, mean max actuator force {:.6} N, mean contact-state updates {:.3}, summary bits hash {hash:016x}",
            sum / n as f64,
            updates as f64 / n as f64
        );
    }
}

criterion_group!(benches, bench);

fn main() {
    if let Some(n) = std::env::var("FLAPSTACK_SOLVES")
        .ok()
        .and_then(|v| v.parse().ok())
    {
        count(n);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
