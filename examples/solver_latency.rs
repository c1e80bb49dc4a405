//! Per-solve time of the panel force solver on the criterion bench's fixed sample (the shipped
//! flap, all four tracks misaligned and offset, 21 steps, 0.27 mm clearance), on one thread:
//! `cargo run --release --example solver_latency -- [FILE] [BATCHES] [SOLVES_PER_BATCH]`.
//! Times the batches one by one and prints the fastest batch's and the median batch's time per
//! solve. On a machine whose cores are shared the fastest batch is the figure least disturbed
//! by other load; `cargo bench --bench solver` gives criterion's mean and interval.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .map(String::as_str)
        .unwrap_or("assemblies/fowler_flap.toml");
    let batches: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let per_batch: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let mech = match flapstack::input::load(Path::new(path)) {
        Ok(f) => match f.mechanism {
            Some(m) => m,
            None => {
                eprintln!("{path}: no mechanism section");
                std::process::exit(1);
            }
        },
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let solver = mech.solver();
    // The criterion bench's sample (benches/solver.rs).
    let mut x = mech.nominal();
    x.misalign_rad = [0.8f64, -0.3, 0.5, -1.1].map(f64::to_radians).into();
    x.offset_m = [0.05e-3, -0.12e-3, 0.02e-3, 0.2e-3].into();
    x.clearance_m = [0.27e-3; 4].into();
    let mut per_solve_ns = Vec::with_capacity(batches);
    let mut check = 0.0;
    for _ in 0..batches.max(1) {
        let t = Instant::now();
        for _ in 0..per_batch.max(1) {
            check += black_box(solver.solve(black_box(&x))).max_actuator_force_n;
        }
        per_solve_ns.push(t.elapsed().as_secs_f64() * 1e9 / per_batch.max(1) as f64);
    }
    per_solve_ns.sort_by(f64::total_cmp);
    let median = per_solve_ns[per_solve_ns.len() / 2];
    println!(
        "{path}: fixed sample, {} batches of {} solves: fastest batch {:.1} ns/solve, median {:.1} ns/solve (max actuator force {:.3} N)",
        per_solve_ns.len(),
        per_batch.max(1),
        per_solve_ns[0],
        median,
        check / (per_solve_ns.len() * per_batch.max(1)) as f64
    );
}
