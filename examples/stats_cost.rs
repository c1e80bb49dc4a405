//! The cost per sample of the Monte Carlo's statistics on one output: the quantile sketch's
//! `push_slice` and the moments with limit counts (`Moments::from_slice_with_limits`), in
//! chunks of 256 as the runner takes them, over a seeded normal column.
//!
//!     cargo run --release --example stats_cost -- [samples] [runs]
//!
//! Prints the median over `runs` of the nanoseconds per sample of each.

use std::hint::black_box;
use std::time::Instant;

use flapstack::stats::{Moments, QuantileSketch};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(1 << 22);
    let runs: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(5);
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(20261225);
    // A measure of nominal 1 mm with sigma 0.03 mm, in m.
    let normal = Normal::new(1e-3, 3e-5).expect("a valid normal");
    let xs: Vec<f64> = (0..n).map(|_| normal.sample(&mut rng)).collect();
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut sketch_ns = Vec::new();
    let mut moments_ns = Vec::new();
    for _ in 0..runs {
        let mut s = QuantileSketch::new(1e-3).expect("a finite reference");
        let t = Instant::now();
        for c in xs.chunks(256) {
            s.push_slice(black_box(c));
        }
        sketch_ns.push(t.elapsed().as_secs_f64() * 1e9 / n as f64);
        black_box(s.count());
        let t = Instant::now();
        let mut total = Moments::new();
        let mut out = 0u64;
        for c in xs.chunks(256) {
            let (m, b, a) = Moments::from_slice_with_limits(black_box(c), 0.9e-3, 1.1e-3);
            total.merge(&m);
            out += b + a;
        }
        moments_ns.push(t.elapsed().as_secs_f64() * 1e9 / n as f64);
        black_box((total, out));
    }
    println!(
        "{n} samples, chunks of 256, median of {runs}: sketch push {:.2} ns/sample, moments with limits {:.2} ns/sample",
        median(sketch_ns),
        median(moments_ns)
    );
}
