//! Per-sample cost of the panel force solver on the shipped flap (21 stroke steps, 0.27 mm
//! clearance, linear contact, aero load, friction), as the Monte Carlo calls it.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let file =
        flapstack::input::load(Path::new("assemblies/fowler_flap.toml")).expect("shipped assembly");
    let mech = file.mechanism.expect("mechanism section");
    let solver = mech.solver();
    let mut x = mech.nominal();
    let mut g = c.benchmark_group("panel_solver");
    g.throughput(Throughput::Elements(1));
    // A realistic Monte Carlo sample: all four tracks slightly misaligned and offset.
    x.misalign_rad = [0.8f64, -0.3, 0.5, -1.1].map(f64::to_radians);
    x.offset_m = [0.05e-3, -0.12e-3, 0.02e-3, 0.2e-3];
    g.bench_function("fowler_flap_21_steps_clearance_linear", |b| {
        b.iter(|| black_box(solver.solve(black_box(&x))))
    });
    let mut rigid_spec = mech.spec().clone();
    rigid_spec.contact = flapstack::mechanism::ContactLaw::Rigid;
    let rigid = flapstack::mechanism::Mechanism::new(rigid_spec)
        .unwrap()
        .solver();
    g.bench_function("fowler_flap_21_steps_clearance_rigid", |b| {
        b.iter(|| black_box(rigid.solve(black_box(&x))))
    });
    let mut hertz_spec = mech.spec().clone();
    hertz_spec.contact = flapstack::mechanism::ContactLaw::PowerLaw {
        coefficient: 1e13,
        exponent: 1.5,
    };
    let hertz = flapstack::mechanism::Mechanism::new(hertz_spec)
        .unwrap()
        .solver();
    g.bench_function("fowler_flap_21_steps_clearance_hertz", |b| {
        b.iter(|| black_box(hertz.solve(black_box(&x))))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
