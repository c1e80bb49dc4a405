//! Monte Carlo throughput of the four-contributor gap stack with statistics (moments, limit
//! counts, quantile sketch): the 1D chain (`assemblies/gap_stack.toml`) and the same stack of
//! 3-D parts located plane on plane (`assemblies/gap_stack_3d.toml`), on one thread and on
//! the whole machine (rayon's default pool). One iteration is one run of 1e7 samples.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use flapstack::montecarlo::NoObserver;
use flapstack::study::run::Study;

const SAMPLES: u64 = 10_000_000;

fn bench(c: &mut Criterion) {
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("one-thread pool");
    for (file, label) in [
        ("assemblies/gap_stack.toml", "chain_1d"),
        ("assemblies/gap_stack_3d.toml", "planes_3d"),
    ] {
        let f = flapstack::input::load(Path::new(file)).expect("shipped assembly");
        let asm = f.assembly.as_ref().expect("tolerance model");
        let study = Study::new(asm, None).expect("study");
        let mut g = c.benchmark_group(format!("gap_stack_{label}"));
        g.throughput(Throughput::Elements(SAMPLES));
        g.sample_size(10);
        g.measurement_time(Duration::from_secs(if label == "chain_1d" {
            5
        } else {
            20
        }));
        g.bench_function("all_threads", |b| {
            b.iter(|| {
                black_box(
                    study
                        .run(SAMPLES, black_box(7), None, None, &NoObserver)
                        .expect("run"),
                )
            })
        });
        g.bench_function("one_thread", |b| {
            b.iter(|| {
                one.install(|| {
                    black_box(
                        study
                            .run(SAMPLES, black_box(7), None, None, &NoObserver)
                            .expect("run"),
                    )
                })
            })
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
