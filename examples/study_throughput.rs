//! Monte Carlo throughput of a shipped assembly, geometry and statistics only or coupled to the
//! force solver: `cargo run --release --example study_throughput -- FILE [SAMPLES] [geometry|coupled]`.
//! Prints samples per second on the rayon pool's threads (RAYON_NUM_THREADS to choose).
//! `FLAPSTACK_RUNS=R` repeats the run R times in the same process (as criterion does) and
//! prints every run's rate and their median.

use std::path::Path;
use std::time::Instant;

use flapstack::montecarlo::NoObserver;
use flapstack::study::run::Study;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .map(String::as_str)
        .unwrap_or("assemblies/fowler_flap.toml");
    let samples: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1 << 20);
    let coupled = args.get(3).map(String::as_str) == Some("coupled");
    let file = match flapstack::input::load(Path::new(path)) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let Some(asm) = file.assembly.as_ref() else {
        eprintln!("{path}: no tolerance model");
        std::process::exit(1);
    };
    let coupling = if coupled {
        file.coupling.as_ref()
    } else {
        None
    };
    let study = Study::new(asm, coupling).expect("study of a shipped file");
    let runs: usize = std::env::var("FLAPSTACK_RUNS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1)
        .max(1);
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs {
        let t = Instant::now();
        let _partial = study
            .run(samples, 1, None, None, &NoObserver)
            .expect("run of a shipped file");
        times.push(t.elapsed().as_secs_f64());
    }
    if runs > 1 {
        let rates: Vec<String> = times
            .iter()
            .map(|s| format!("{:.3e}", samples as f64 / s))
            .collect();
        println!("runs: {} samples/s", rates.join(" "));
    }
    times.sort_by(f64::total_cmp);
    let s = times[runs / 2];
    println!(
        "{path}: {samples} samples, {} outputs, {} threads, {:.3} s{}, {:.4e} samples/s ({})",
        study.outputs().len(),
        rayon::current_num_threads(),
        s,
        if runs > 1 { " (median run)" } else { "" },
        samples as f64 / s,
        if coupled {
            "coupled"
        } else {
            "geometry and statistics"
        }
    );
}
