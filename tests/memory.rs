//! Memory does not grow with samples: the peak resident set size `flapstack run` reports in
//! summary.json (Linux `VmHWM`) for 1e7 samples is within 10 % of that for 1e5.
//!
//! The statistics stream (moments, quantile sketches, counts); nothing is kept per sample
//! unless `--samples-out` asks for it. What still grows is small and logarithmic: a sketch
//! adds a binade of buckets (2 KiB a side) when a sample lands in a new one, so tiny and
//! extreme deviations of a longer run add a few tens of KiB per sketch (at most 820 KB each).
//!
//! Both checks run in CI: a one-block assembly written here (the smallest engine path: a
//! tolerance, a placement, a measure with limits, every statistic) and the shipped linear
//! stack. In the test profile (opt-level 1) 1e7 samples of the linear stack took 303 s before
//! the four-lane sampler and 14.5 s since (it was `#[ignore]`d until then).

use std::path::{Path, PathBuf};

mod cli_common;
use cli_common::{s, succeeds, summary};

/// One fixed block whose top face has a profile tolerance; the measure is its height.
const ONE_BLOCK: &str = r#"
[assembly]
name = "one_block"
description = "One fixed block, a profile tolerance on its top; the measure is its height"

[[part]]
name = "block"
datums = ["bottom", "back", "left"]
feature = [
  { name = "bottom", kind = "plane", origin = "0, 0, 0 mm", normal = [0, 0, -1] },
  { name = "back", kind = "plane", origin = "0, 0, 0 mm", normal = [-1, 0, 0] },
  { name = "left", kind = "plane", origin = "0, 0, 0 mm", normal = [0, -1, 0] },
  { name = "top", kind = "plane", origin = "10, 10, 20 mm", normal = [0, 0, 1] },
]
tolerance = [{ feature = "top", kind = "profile", value = "0.10 mm", datums = "A" }]

[[move]]
kind = "fixed"
part = "block"

[[measure]]
name = "height"
kind = "distance"
from = "block.bottom"
to = "block.top"
direction = [0, 0, 1]
lsl = "19.95 mm"
usl = "20.05 mm"
"#;

/// Run `flapstack run FILE --samples N` on 2 threads; (peak RSS bytes, samples, seconds).
fn peak_rss(file: &Path, name: &str, samples: u64) -> Option<(u64, u64, f64)> {
    let out_dir = tempfile::tempdir().unwrap();
    let n = samples.to_string();
    succeeds(&[
        "run",
        s(file),
        "--samples",
        &n,
        "--threads",
        "2",
        "--out",
        s(out_dir.path()),
    ]);
    let v = summary(out_dir.path(), name);
    let t = &v["timing"];
    let rss = t.get("peak_rss_bytes")?.as_u64().unwrap();
    Some((
        rss,
        v["samples"].as_u64().unwrap(),
        t["elapsed_s"].as_f64().unwrap(),
    ))
}

fn check(file: &Path, name: &str, small: u64, large: u64) {
    let Some((a, na, ta)) = peak_rss(file, name, small) else {
        if cfg!(target_os = "linux") {
            panic!("Linux has /proc/self/status: peak_rss_bytes must be reported");
        }
        eprintln!("no peak RSS on this platform: not checked");
        return;
    };
    let (b, nb, tb) = peak_rss(file, name, large).unwrap();
    assert_eq!((na, nb), (small, large));
    let ratio = b as f64 / a as f64;
    eprintln!(
        "{name}: peak RSS {:.2} MiB for {small} samples ({ta:.1} s), {:.2} MiB for {large} \
         ({tb:.1} s): ratio {ratio:.4}",
        a as f64 / 1_048_576.0,
        b as f64 / 1_048_576.0
    );
    // A plausible process size (a few MiB; far below a per-sample 8 bytes x 1e7 = 76 MiB).
    assert!((1 << 20..1 << 28).contains(&a), "{a} bytes");
    assert!((ratio - 1.0).abs() <= 0.10, "peak RSS grew by {ratio:.3}x");
}

#[test]
fn peak_rss_for_1e7_samples_is_within_10_percent_of_1e5() {
    let dir = tempfile::tempdir().unwrap();
    let file: PathBuf = dir.path().join("one_block.toml");
    std::fs::write(&file, ONE_BLOCK).unwrap();
    check(&file, "one_block", 100_000, 10_000_000);
}

#[test]
fn linear_stack_peak_rss_for_1e7_samples_is_within_10_percent_of_1e5() {
    check(
        Path::new("assemblies/linear_stack.toml"),
        "linear_stack",
        100_000,
        10_000_000,
    );
}
