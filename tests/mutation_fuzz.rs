//! Seeded mutation test of the reader, the validator and the study: every shipped assembly is
//! mutated (numbers replaced by extreme values or buried in deep nesting, strings replaced by
//! hostile ones, lines deleted, duplicated or swapped, the text cut short) and each mutant is
//! read. A mutant must never
//! panic; a refused one must name its line; an accepted one must run a small study to a result
//! or to an error, never a panic, and what the study refuses must be one of the refusals that
//! `flapstack check` (which runs the same small study) reports.
//!
//! Deterministic (a fixed seed, a fixed number of mutants per file) and bounded in time: a few
//! seconds in the test profile.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use flapstack::montecarlo::NoObserver;
use flapstack::study::run::Study;

/// Mutants per shipped file.
const MUTANTS: usize = 500;
/// Samples of the study run on each accepted mutant.
const SAMPLES: u64 = 64;

/// SplitMix64: a small, fixed generator, so the mutants are the same on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    fn pick<'a>(&mut self, v: &[&'a str]) -> &'a str {
        v[self.below(v.len())]
    }
}

const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "-0",
    "1e308",
    "-1e308",
    "1e-308",
    "1e24",
    "99999999999999999999",
    "9200000000000000000",
    "0.0000001",
    "nan",
    "inf",
    "3.5",
];

const STRINGS: &[&str] = &[
    "",
    "x",
    "=1+1",
    "a,b\\\"c\\nd",
    "1e308 mm",
    "-5 mm",
    "0 mm",
    "45",
    "nan mm",
    "1 furlong",
    "ü",
    "../missing.toml",
];

/// Byte ranges of the runs of digits in `text` (candidates for a number mutation).
fn digit_runs(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let s = i;
            while i < b.len() && (b[i].is_ascii_digit() || b[i] == b'.') {
                i += 1;
            }
            out.push((s, i));
        } else {
            i += 1;
        }
    }
    out
}

/// Byte ranges of the contents of the double-quoted strings of `text`.
fn strings(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'"' {
            let s = i + 1;
            let mut j = s;
            while j < b.len() && b[j] != b'"' && b[j] != b'\n' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            if j < b.len() && b[j] == b'"' {
                out.push((s, j));
            }
            i = j + 1;
        } else {
            i += 1;
        }
    }
    out
}

fn mutate(text: &str, rng: &mut Rng) -> String {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    match rng.below(8) {
        7 => {
            // A value buried in deep nesting (thousands of levels: a hostile file).
            let runs = digit_runs(text);
            let (s, e) = runs[rng.below(runs.len())];
            let depth = 1 + rng.below(30_000);
            let (open, close) = if rng.below(2) == 0 {
                ("[".repeat(depth), "]".repeat(depth))
            } else {
                ("{\"a\": ".repeat(depth), "}".repeat(depth))
            };
            format!("{}{open}{}{close}{}", &text[..s], &text[s..e], &text[e..])
        }
        0 | 1 => {
            let runs = digit_runs(text);
            let (s, e) = runs[rng.below(runs.len())];
            format!("{}{}{}", &text[..s], rng.pick(NUMBERS), &text[e..])
        }
        2 => {
            let runs = strings(text);
            let (s, e) = runs[rng.below(runs.len())];
            format!("{}{}{}", &text[..s], rng.pick(STRINGS), &text[e..])
        }
        3 => {
            let k = rng.below(lines.len());
            lines
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != k)
                .map(|(_, l)| *l)
                .collect()
        }
        4 => {
            let k = rng.below(lines.len());
            let mut v = lines.clone();
            v.insert(k, lines[k]);
            v.concat()
        }
        5 => {
            let (a, b) = (rng.below(lines.len()), rng.below(lines.len()));
            let mut v = lines.clone();
            v.swap(a, b);
            v.concat()
        }
        _ => {
            let mut cut = rng.below(text.len());
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text[..cut].to_string()
        }
    }
}

fn shipped() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml" || e == "json"))
        .collect();
    v.sort();
    v
}

/// What a mutant came to.
#[derive(Default, Debug)]
struct Tally {
    refused: usize,
    accepted: usize,
    study_ok: usize,
    study_refused: usize,
}

#[test]
fn mutants_of_the_shipped_files_never_panic_and_refusals_name_the_line() {
    let t0 = std::time::Instant::now();
    let mut rng = Rng(20_261_224);
    let mut tally = Tally::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for path in shipped() {
        let text = std::fs::read_to_string(&path).unwrap();
        for k in 0..MUTANTS {
            let mutant = mutate(&text, &mut rng);
            let what = format!("{} mutant {k}", path.display());
            let read = catch_unwind(AssertUnwindSafe(|| {
                flapstack::input::parse(&path, mutant.clone())
            }));
            let file = match read {
                Err(_) => panic!("{what}: the reader panicked on\n{mutant}"),
                Ok(Err(e)) => {
                    tally.refused += 1;
                    assert!(
                        e.location.line > 0,
                        "{what}: refusal without a line: {e}\n{mutant}"
                    );
                    continue;
                }
                Ok(Ok(f)) => f,
            };
            tally.accepted += 1;
            let Some(asm) = &file.assembly else { continue };
            let studied = catch_unwind(AssertUnwindSafe(|| {
                pool.install(|| {
                    let study = Study::new(asm, file.coupling.as_ref())?;
                    study.run(SAMPLES, asm.study.seed, None, None, &NoObserver)
                })
            }));
            match studied {
                Err(_) => panic!("{what}: the study panicked on\n{mutant}"),
                Ok(Ok(_)) => tally.study_ok += 1,
                Ok(Err(e)) => {
                    tally.study_refused += 1;
                    eprintln!("{what}: read, but the study refuses it: {e}");
                }
            }
        }
    }
    eprintln!("{tally:?} in {:.1} s", t0.elapsed().as_secs_f64());
    // The mutations reach both sides: some mutants are refused, some read and studied.
    assert!(tally.refused > 0 && tally.study_ok > 0, "{tally:?}");
    // What the study refuses, the reader refused first, with its line.
    assert_eq!(tally.study_refused, 0, "{tally:?}");
}

/// Mutants per `[[stack]]` file.
const STACK_MUTANTS: usize = 300;

/// Keys a `[[stack]]` contributor may be given, with hostile values.
const STACK_KEYS: &[&str] = &[
    "sigma_level = 1e-300",
    "sigma_level = 1e300",
    "sigma_level = 0.001",
    "sigma_level = 0.5",
    "dist = \"truncated_normal\"",
    "dist = \"truncated_normal\", sigma_level = 1e-9",
    "tol = 1e300",
    "tol = 1e15",
    "tol = -1",
    "plus = 1e300, minus = 0",
    "sigma = 1e300",
    "nominal = 1e300",
    "nominal = -1e300",
    "sign = 0",
    "measure = \"gap\"",
];

/// The `[[stack]]` files of the corpus: the gap stack, and the four-block stack with a chain
/// that reads one of its 3-D measures.
fn stack_files() -> Vec<(PathBuf, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies");
    let gap = dir.join("gap_stack.toml");
    let linear = dir.join("linear_stack.toml");
    let chain = "\n[[stack]]\nname = \"shim_gap\"\nlsl = 0.1\nusl = 0.3\ncontributors = [\n  \
                 { measure = \"lid_gap\" },\n  { name = \"shim\", nominal = 0.30, plus = 0.02, \
                 minus = 0.04, dist = \"triangular\", sign = -1 },\n]\n";
    vec![
        (gap.clone(), std::fs::read_to_string(&gap).unwrap()),
        (
            linear.clone(),
            std::fs::read_to_string(&linear).unwrap() + chain,
        ),
    ]
}

/// A `[[stack]]` mutant: a contributor given a hostile key (or a number of the chain replaced
/// by an extreme one), or one of the general mutations.
fn mutate_stack(text: &str, rng: &mut Rng) -> String {
    let opens: Vec<usize> = text
        .match_indices("{ ")
        .map(|(i, _)| i + 2)
        .filter(|&i| text[..i].contains("[[stack]]"))
        .collect();
    match rng.below(4) {
        0 | 1 if !opens.is_empty() => {
            let at = opens[rng.below(opens.len())];
            format!("{}{}, {}", &text[..at], rng.pick(STACK_KEYS), &text[at..])
        }
        2 => {
            let start = text.find("[[stack]]").unwrap_or(0);
            let runs: Vec<(usize, usize)> = digit_runs(text)
                .into_iter()
                .filter(|r| r.0 > start)
                .collect();
            if runs.is_empty() {
                return mutate(text, rng);
            }
            let (s, e) = runs[rng.below(runs.len())];
            format!("{}{}{}", &text[..s], rng.pick(NUMBERS), &text[e..])
        }
        _ => mutate(text, rng),
    }
}

/// Checks that every number of a study's result is finite or says why not: an output with
/// samples left out is listed in `left_out`, and an output's mean and sigma are finite
/// whenever it has finite samples. Returns what is wrong, if anything.
fn unsaid_non_finite(r: &flapstack::study::result::StudyResult) -> Option<String> {
    let listed = |name: &str| {
        r.left_out
            .as_ref()
            .is_some_and(|l| l.outputs.iter().any(|o| o.name == name))
    };
    for m in &r.measures {
        let c = &m.mc.capability;
        if c.non_finite > 0 && !listed(&m.name) {
            return Some(format!(
                "{}: {} samples left out without a word",
                m.name, c.non_finite
            ));
        }
        if c.n > 0 && !(c.mean.is_finite() && c.sigma_overall.is_finite()) {
            return Some(format!(
                "{}: mean {} sigma {} on {} finite samples",
                m.name, c.mean, c.sigma_overall, c.n
            ));
        }
        if !(m.worst_case_half.is_finite() || m.worst_case_half.is_nan() && c.non_finite > 0) {
            return Some(format!("{}: worst case {}", m.name, m.worst_case_half));
        }
    }
    None
}

#[test]
fn mutants_of_the_stack_files_never_panic_and_no_output_is_silently_non_finite() {
    let t0 = std::time::Instant::now();
    let mut rng = Rng(20_261_225);
    let mut tally = Tally::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for (path, text) in stack_files() {
        for k in 0..STACK_MUTANTS {
            let mutant = mutate_stack(&text, &mut rng);
            let what = format!("{} stack mutant {k}", path.display());
            let read = catch_unwind(AssertUnwindSafe(|| {
                flapstack::input::parse(&path, mutant.clone())
            }));
            let file = match read {
                Err(_) => panic!("{what}: the reader panicked on\n{mutant}"),
                Ok(Err(e)) => {
                    tally.refused += 1;
                    assert!(
                        e.location.line > 0,
                        "{what}: refusal without a line: {e}\n{mutant}"
                    );
                    continue;
                }
                Ok(Ok(f)) => f,
            };
            tally.accepted += 1;
            let Some(asm) = &file.assembly else { continue };
            let t = std::time::Instant::now();
            let studied = catch_unwind(AssertUnwindSafe(|| {
                pool.install(|| -> Result<_, flapstack::study::run::StudyError> {
                    let study = Study::new(asm, file.coupling.as_ref())?;
                    let p = study.run(SAMPLES, asm.study.seed, None, None, &NoObserver)?;
                    let timing = flapstack::study::result::Timing {
                        elapsed_s: 0.0,
                        samples_per_s: 0.0,
                        threads: 1,
                        date: String::new(),
                        peak_rss_bytes: None,
                    };
                    let prov = flapstack::study::run::Provenance {
                        name: &file.name,
                        description: &file.description,
                        fingerprint: &file.fingerprint,
                        warnings: vec![],
                        assumptions: vec![],
                        tolerance_scale: 1.0,
                    };
                    flapstack::study::run::finish(&study, &p, asm.study.confidence, prov, timing)
                })
            }));
            // A sampler that rejects has a bounded cost: no mutant's small study is slow.
            assert!(
                t.elapsed().as_secs_f64() < 5.0,
                "{what}: the study took {:?}\n{mutant}",
                t.elapsed()
            );
            match studied {
                Err(_) => panic!("{what}: the study panicked on\n{mutant}"),
                Ok(Ok(r)) => {
                    tally.study_ok += 1;
                    if let Some(why) = unsaid_non_finite(&r) {
                        panic!("{what}: {why}\n{mutant}");
                    }
                }
                Ok(Err(e)) => {
                    tally.study_refused += 1;
                    eprintln!("{what}: read, but the study refuses it: {e}");
                }
            }
        }
    }
    eprintln!("{tally:?} in {:.1} s", t0.elapsed().as_secs_f64());
    assert!(tally.refused > 0 && tally.study_ok > 0, "{tally:?}");
    assert_eq!(tally.study_refused, 0, "{tally:?}");
}

/// Mutants per shipped punch file.
const PUNCH_MUTANTS: usize = 300;

/// Numbers as a punch writes them, extreme ones included.
const PUNCH_NUMBERS: &[&str] = &[
    "0.0",
    "1.0D+308",
    "-1.0D+308",
    "1.0D-308",
    "9.9+307",
    "1.0E+16",
    "-6.2925+7",
    "1.5-3",
    ".5+2",
    "1.0D",
    "NaN",
    "0",
    "99999999",
    "100000000",
    "-3",
];

/// Card names a hostile punch may carry instead of the one written.
const CARDS: &[&str] = &["DMIG", "DMIG*", "GRID", "*", "+", "ENDDATA", "DMIGX", ""];

/// A mutant of a punch file: a number, a card name or a field changed, or a line removed,
/// duplicated or swapped, or the text cut short.
fn mutate_punch(text: &str, rng: &mut Rng) -> String {
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    let data: Vec<usize> = (0..lines.len())
        .filter(|&i| !lines[i].starts_with('$'))
        .collect();
    let k = data[rng.below(data.len())];
    let mut v: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    match rng.below(7) {
        0 | 1 => {
            // A number of a data line replaced (a value, a grid or a component).
            let line = v[k].clone();
            let runs = digit_runs(&line);
            if let Some(&(s, e)) = runs.get(rng.below(runs.len().max(1))) {
                let (s, e) = widen_number(&line, s, e);
                let n = rng.pick(PUNCH_NUMBERS);
                v[k] = format!("{}{n}{}", &line[..s], &line[e..]);
            }
        }
        2 => {
            // The card name (columns 1-8) replaced.
            let line = v[k].clone();
            let cut = line.len().min(8);
            v[k] = format!("{:<8}{}", rng.pick(CARDS), &line[cut..]);
        }
        3 => {
            // A field shifted by inserting or removing a character.
            let line = v[k].clone();
            let at = rng.below(line.trim_end().len().max(1));
            v[k] = if rng.below(2) == 0 {
                format!("{} {}", &line[..at], &line[at..])
            } else if at < line.len() && line.is_char_boundary(at + 1) {
                format!("{}{}", &line[..at], &line[at + 1..])
            } else {
                line
            };
        }
        4 => {
            v.remove(k);
        }
        5 => {
            let other = data[rng.below(data.len())];
            if rng.below(2) == 0 {
                let dup = v[k].clone();
                v.insert(other, dup);
            } else {
                v.swap(k, other);
            }
        }
        _ => {
            let mut cut = rng.below(text.len());
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            return text[..cut].to_string();
        }
    }
    v.concat()
}

/// The whole number around the digits `s..e`: sign, exponent and its sign.
fn widen_number(line: &str, mut s: usize, mut e: usize) -> (usize, usize) {
    let b = line.as_bytes();
    if s > 0 && (b[s - 1] == b'-' || b[s - 1] == b'+' || b[s - 1] == b'.') {
        s -= 1;
    }
    if e < b.len() && (b[e] == b'D' || b[e] == b'E') {
        e += 1;
    }
    if e < b.len() && (b[e] == b'+' || b[e] == b'-') {
        e += 1;
        while e < b.len() && b[e].is_ascii_digit() {
            e += 1;
        }
    }
    (s, e)
}

#[test]
fn mutants_of_the_shipped_punch_files_never_panic_and_refusals_name_the_line() {
    let t0 = std::time::Instant::now();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies");
    let cases = [
        ("paper_table1_stiffness.pch", "paper_table2_dmig.toml"),
        ("three_track_flap_panel.pch", "three_track_flap.toml"),
        ("slat_two_track_panel.pch", "slat_two_track.toml"),
    ];
    let tmp = tempfile::tempdir().unwrap();
    let mut rng = Rng(20_261_225);
    let (mut refused, mut accepted) = (0usize, 0usize);
    for (pch, toml) in cases {
        let text = std::fs::read_to_string(dir.join(pch)).unwrap();
        let assembly = tmp.path().join(toml);
        std::fs::copy(dir.join(toml), &assembly).unwrap();
        for k in 0..PUNCH_MUTANTS {
            let mutant = mutate_punch(&text, &mut rng);
            std::fs::write(tmp.path().join(pch), &mutant).unwrap();
            let what = format!("{pch} mutant {k}");
            let read = catch_unwind(AssertUnwindSafe(|| flapstack::input::load(&assembly)));
            match read {
                Err(_) => panic!("{what}: the reader panicked on\n{mutant}"),
                Ok(Err(e)) => {
                    refused += 1;
                    assert!(
                        e.location.line > 0,
                        "{what}: refusal without a line: {e}\n{mutant}"
                    );
                }
                Ok(Ok(f)) => {
                    accepted += 1;
                    // What is accepted is a usable panel: every figure finite.
                    let m = f.mechanism.as_ref().expect("a mechanism");
                    let s = &m.spec().stiffness;
                    assert!(
                        s.reduced().iter().all(|x| x.is_finite()),
                        "{what}: a non-finite condensed matrix\n{mutant}"
                    );
                    let d = s.diagnostics();
                    assert!(
                        [
                            d.max_abs_entry_n_per_m,
                            d.min_eigenvalue_n_per_m,
                            d.max_eigenvalue_n_per_m,
                            d.kuu_condition,
                            d.sww_max_n_per_m,
                        ]
                        .iter()
                        .all(|x| x.is_finite()),
                        "{what}: {d:?}\n{mutant}"
                    );
                }
            }
        }
    }
    eprintln!(
        "punch mutants: {refused} refused, {accepted} accepted in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    assert!(refused > 0 && accepted > 0);
}
