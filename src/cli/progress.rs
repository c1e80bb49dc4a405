//! A run's progress on stderr: a bar on a terminal, plain lines elsewhere, none with
//! `--quiet`.

use std::io::IsTerminal;
use std::time::Instant;

use flapstack::montecarlo::Observer;

/// A run's progress on stderr: a bar on a terminal, plain lines elsewhere (a log file, where
/// a Slurm task writes), none with `--quiet`.
pub(crate) struct Progress {
    bar: Option<indicatif::ProgressBar>,
    lines: Option<Lines>,
}

/// Plain progress lines, one per `every` at most: elapsed time, samples done, rate.
struct Lines {
    start: Instant,
    every: std::time::Duration,
    /// Elapsed time of the next line.
    next: std::sync::Mutex<std::time::Duration>,
}

impl Progress {
    /// Clears the bar (the plain lines need no end).
    pub(crate) fn finish(&self) {
        if let Some(pb) = &self.bar {
            pb.finish_and_clear();
        }
    }
}

impl Observer for Progress {
    fn progress(&self, done: u64, total: u64) {
        if let Some(pb) = &self.bar {
            pb.set_length(total);
            pb.set_position(done);
        }
        if let Some(l) = &self.lines {
            let elapsed = l.start.elapsed();
            let mut next = l.next.lock().unwrap_or_else(|e| e.into_inner());
            if elapsed < *next || done == 0 {
                return;
            }
            *next = elapsed + l.every;
            eprintln!("{}", progress_line(elapsed.as_secs_f64(), done, total));
        }
    }
}

/// One plain progress line.
fn progress_line(elapsed_s: f64, done: u64, total: u64) -> String {
    let rate = if elapsed_s > 0.0 {
        done as f64 / elapsed_s
    } else {
        0.0
    };
    let left = if rate > 0.0 {
        format!(
            ", about {:.0} s left",
            total.saturating_sub(done) as f64 / rate
        )
    } else {
        String::new()
    };
    format!(
        "progress: {elapsed_s:.1} s elapsed, {done} of {total} samples ({:.1} %), {rate:.0} \
         samples/s{left}",
        100.0 * done as f64 / total.max(1) as f64
    )
}

/// Seconds between two plain progress lines: 10, or `FLAPSTACK_PROGRESS_EVERY_S` (a number of
/// seconds >= 0, for tests and for logs that want more or fewer lines).
fn progress_every() -> std::time::Duration {
    std::env::var("FLAPSTACK_PROGRESS_EVERY_S")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0)
        .map_or(std::time::Duration::from_secs(10), |s| {
            std::time::Duration::from_secs_f64(s.min(1e9))
        })
}

/// The progress of a run of `samples` samples.
pub(crate) fn progress(samples: u64, quiet: bool) -> Progress {
    if quiet {
        return Progress {
            bar: None,
            lines: None,
        };
    }
    if !std::io::stderr().is_terminal() {
        let every = progress_every();
        return Progress {
            bar: None,
            lines: Some(Lines {
                start: Instant::now(),
                every,
                next: std::sync::Mutex::new(every),
            }),
        };
    }
    if samples < 200_000 {
        return Progress {
            bar: None,
            lines: None,
        };
    }
    let pb = indicatif::ProgressBar::new(samples);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} {bar:40} {pos}/{len} samples ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    Progress {
        bar: Some(pb),
        lines: None,
    }
}
