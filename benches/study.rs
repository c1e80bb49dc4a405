//! Monte Carlo throughput of the shipped flap on the whole machine (rayon's default pool: both
//! cores here): geometry and statistics only (issue 3's bar: 1e6 samples/s on 2 cores), and
//! coupled to the force solver with 21 stroke steps (issue 4's bar: 5e5 samples/s).
//! One iteration is one run of 200 000 samples, the shipped file's `[study] samples`: the
//! throughput a user gets from `flapstack run assemblies/fowler_flap.toml` (per-run costs such as
//! the quantile sketches' first growth included, the report's finishing work excluded).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use flapstack::montecarlo::NoObserver;
use flapstack::study::run::Study;

const SAMPLES: u64 = 200_000;

fn bench(c: &mut Criterion) {
    let file =
        flapstack::input::load(Path::new("assemblies/fowler_flap.toml")).expect("shipped assembly");
    let asm = file.assembly.as_ref().expect("tolerance model");
    let coupling = file.coupling.as_ref().expect("coupled mechanism");
    let mut g = c.benchmark_group("study_fowler_flap");
    g.throughput(Throughput::Elements(SAMPLES));
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(10));
    let geometry = Study::new(asm, None).expect("study");
    g.bench_function("geometry_and_statistics", |b| {
        b.iter(|| {
            black_box(
                geometry
                    .run(SAMPLES, black_box(7), None, None, &NoObserver)
                    .expect("run"),
            )
        })
    });
    let coupled = Study::new(asm, Some(coupling)).expect("study");
    g.bench_function("coupled_21_steps", |b| {
        b.iter(|| {
            black_box(
                coupled
                    .run(SAMPLES, black_box(7), None, None, &NoObserver)
                    .expect("run"),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
