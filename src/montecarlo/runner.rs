//! The parallel sampling loop: batches in parallel, statistics merged in a fixed order.
//!
//! A run walks its batches in waves of a few batches per thread. Within a wave, rayon runs the
//! batches; each batch draws from its own stream ([`batch_rng`]), allocates the model's scratch
//! once, and fills small per-batch [`Moments`] (split by event class) per output. The per-batch
//! results come back tagged with their index and are merged on the calling thread in batch order
//! into the current group; a finished group is appended to the [`Partial`]. The quantile
//! sketches and limit counts are filled directly by the rayon workers, one set per worker for
//! the whole run, and summed into the [`Partial`] at the end: exact integer addition, so the
//! split of samples between workers changes no bit, and no sketch is allocated per batch or per
//! wave. Memory: one sketch set per worker and the per-batch results of one wave (plus the rows
//! handed to the sink, when one is given), never anything proportional to the number of
//! samples.

use rand::rngs::ChaCha8Rng;
use rayon::prelude::*;

use super::partial::{EventCounts, OutputStats, VERSION};
use super::{CoMoment, Layout, McError, OutputSpec, Partial, RunSettings, Shard, batch_rng};
use crate::stats::{Moments, PooledWithin, QuantileSketch};

/// Batches per rayon thread in one wave: each wave ends in a barrier (its batches are merged in
/// order on the calling thread), so waves are long; a wave keeps only per-batch statistics, a
/// few kB per batch. (16 rather than 4: a run of the shipped 200 000 samples has 2 waves
/// instead of 7, and ran 1-7 % faster in interleaved runs.)
const WAVE_BATCHES_PER_THREAD: usize = 16;
/// The same when a sink is given: each batch of the wave then also keeps its rows (a few MB).
const WAVE_BATCHES_PER_THREAD_WITH_ROWS: usize = 4;

/// Samples per statistics chunk of a batch: the chunk's outputs (a few tens of kB) stay in cache
/// between sampling and the column passes.
pub const CHUNK: usize = 256;

/// A model the runner can sample: one call of [`SampleModel::sample`] is one Monte Carlo sample.
pub trait SampleModel: Sync {
    /// Working memory of one batch (solver buffers), allocated once per batch.
    type Scratch: Send;
    /// Number of values produced per sample.
    fn outputs(&self) -> usize;
    /// Fresh scratch for one batch; reused for every sample of that batch.
    fn scratch(&self) -> Self::Scratch;
    /// Draws one sample from `rng` and writes every one of its outputs into `out`
    /// (`out.len() == self.outputs()`). NaN marks a failed evaluation.
    fn sample(&self, rng: &mut ChaCha8Rng, scratch: &mut Self::Scratch, out: &mut [f64]);
    /// Draws `out.len() / self.outputs()` consecutive samples (one chunk of a batch), row-major.
    /// The default is one [`SampleModel::sample`] per row; a model may draw a chunk its own way
    /// (several samples per pass, streams of its own seeded from `rng`), provided the rows are
    /// a function of `rng`'s state and the row count alone.
    fn sample_rows(&self, rng: &mut ChaCha8Rng, scratch: &mut Self::Scratch, out: &mut [f64]) {
        let k = self.outputs();
        for row in out.chunks_exact_mut(k) {
            self.sample(rng, scratch, row);
        }
    }
}

/// Receives progress reports of a run. Called from the thread that called [`run`] only.
pub trait Observer {
    /// `done_samples` of the `total_samples` of this run (or shard) are finished.
    fn progress(&self, _done_samples: u64, _total_samples: u64) {}
}

/// Receives each batch's outputs: the index of its first sample and its row-major values
/// (`outputs` values per sample).
pub type Sink<'a> = &'a mut dyn FnMut(u64, &[f64]);

/// An observer that ignores every report.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoObserver;

impl Observer for NoObserver {}

/// Event class of a sample: index into the per-class moments.
const NO_EVENT: usize = 0;
const EVENT: usize = 1;
const UNKNOWN: usize = 2;

/// Statistics of one output over one batch.
struct BatchOutput {
    /// All finite samples.
    all: Moments,
    /// Finite samples with indicator 1 (event runs only).
    event: Moments,
    /// Co-moment of (x - reference, indicator) (event runs only).
    co: CoMoment,
}

/// The result of one batch, merged on the calling thread.
struct BatchStats {
    /// Batch index.
    index: u64,
    /// First sample index.
    first_sample: u64,
    /// Per output.
    outputs: Vec<BatchOutput>,
    /// Row-major outputs (only when a sink is given).
    rows: Option<Vec<f64>>,
    /// Event counts of the batch.
    events: EventCounts,
    /// First sample whose indicator was neither 0, 1 nor NaN.
    bad_event: Option<(u64, f64)>,
}

/// What the rayon workers of one wave fill: per-batch results.
struct Wave {
    batches: Vec<BatchStats>,
}

impl Wave {
    fn new() -> Self {
        Self {
            batches: Vec::new(),
        }
    }

    /// Appends `other` (the batches are sorted later).
    fn append(mut self, mut other: Wave) -> Wave {
        if self.batches.is_empty() {
            return other;
        }
        self.batches.append(&mut other.batches);
        self
    }
}

/// The exact accumulators of one rayon worker, kept for the whole run: quantile sketches and
/// limit counts per output. Their sums are integer additions, so which worker took which
/// sample changes nothing; keeping them per worker (rather than per wave) saves cloning and
/// merging some MB of sketch counters every wave and keeps them warm in the worker's cache.
struct Exact {
    sketches: Vec<QuantileSketch>,
    below: Vec<u64>,
    above: Vec<u64>,
}

impl Exact {
    fn new(template: &[QuantileSketch]) -> Self {
        Self {
            sketches: template.to_vec(),
            below: vec![0; template.len()],
            above: vec![0; template.len()],
        }
    }
}

/// One [`Exact`] per rayon worker of the pool the run is in, each locked only by its worker
/// (one uncontended lock per chunk).
struct PerWorker(Vec<std::sync::Mutex<Exact>>);

impl PerWorker {
    fn new(template: &[QuantileSketch]) -> Self {
        let n = rayon::current_num_threads().max(1);
        Self(
            (0..n)
                .map(|_| std::sync::Mutex::new(Exact::new(template)))
                .collect(),
        )
    }

    /// The calling worker's accumulators (a thread outside the pool shares the first).
    fn mine(&self) -> std::sync::MutexGuard<'_, Exact> {
        let i = rayon::current_thread_index().unwrap_or(0) % self.0.len();
        // A poisoned lock means a worker panicked mid-push; the run is lost anyway.
        self.0[i].lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// Everything a batch worker needs, shared by reference.
struct Plan<'a, M> {
    model: &'a M,
    layout: Layout,
    seed: u64,
    /// LSL per output, -inf without one.
    lsl: Vec<f64>,
    /// USL per output, +inf without one.
    usl: Vec<f64>,
    /// Reference per output (shift of the co-moments).
    reference: Vec<f64>,
    event: Option<usize>,
    keep_rows: bool,
    /// Sketches and limit counts, per worker.
    exact: PerWorker,
}

impl<M: SampleModel> Plan<'_, M> {
    /// Runs batch `b`, pushing its samples into the worker's sketches and counts.
    fn run_batch(&self, b: u64, wave: &mut Wave) {
        let k = self.lsl.len();
        let range = self.layout.batch_samples(b);
        let n = (range.end - range.start) as usize;
        let mut rng = batch_rng(self.seed, b);
        let mut scratch = self.model.scratch();
        // Samples are produced in chunks; each chunk's statistics are taken column by column
        // (two-pass block moments, no division per sample) and merged in chunk order.
        let chunk = CHUNK.min(n.max(1));
        let mut rows = vec![f64::NAN; if self.keep_rows { n * k } else { chunk * k }];
        let mut acc = BatchAcc::new(k, chunk);
        let mut start = 0;
        while start < n {
            let len = chunk.min(n - start);
            let block = if self.keep_rows {
                &mut rows[start * k..(start + len) * k]
            } else {
                &mut rows[..len * k]
            };
            self.model.sample_rows(&mut rng, &mut scratch, block);
            acc.chunk(self, block, range.start + start as u64);
            start += len;
        }
        let outputs = acc
            .classes
            .into_iter()
            .zip(&self.reference)
            .map(|([none, event, unknown], &r)| {
                // Fixed order: no-event, event, unknown.
                let mut all = none.clone();
                all.merge(&event);
                all.merge(&unknown);
                let co = if self.event.is_some() {
                    let mut co = CoMoment::of_class(&none, 0.0, r);
                    co.merge(&CoMoment::of_class(&event, 1.0, r));
                    co
                } else {
                    CoMoment::new()
                };
                BatchOutput { all, event, co }
            })
            .collect();
        wave.batches.push(BatchStats {
            index: b,
            first_sample: range.start,
            outputs,
            rows: self.keep_rows.then_some(rows),
            events: acc.events,
            bad_event: acc.bad_event,
        });
    }
}

/// The statistics of one batch while its chunks come in, with the chunk buffers they need.
struct BatchAcc {
    /// The current chunk, column-major: column j is `cols[j * len..(j + 1) * len]`.
    cols: Vec<f64>,
    /// Event class per row of the current chunk (event runs only).
    class_of: Vec<usize>,
    /// Rows of each event class in sample order (mixed-class chunks only).
    members: [Vec<usize>; 3],
    /// One class's values of one column (mixed-class chunks only).
    gathered: Vec<f64>,
    /// Per output, moments per event class.
    classes: Vec<[Moments; 3]>,
    events: EventCounts,
    bad_event: Option<(u64, f64)>,
}

impl BatchAcc {
    fn new(k: usize, chunk: usize) -> Self {
        Self {
            cols: vec![0.0; chunk * k],
            class_of: vec![NO_EVENT; chunk],
            members: Default::default(),
            gathered: vec![0.0; chunk],
            classes: vec![Default::default(); k],
            events: EventCounts::default(),
            bad_event: None,
        }
    }

    /// Takes the statistics of one chunk (`block`, row-major, first sample `first`): event
    /// classes, then per column the sketch, the limit counts and the per-class moments.
    /// Not inlined, so that a profile shows the statistics' cost apart from the model's.
    #[inline(never)]
    fn chunk<M>(&mut self, plan: &Plan<'_, M>, block: &[f64], first: u64) {
        let k = plan.lsl.len();
        let len = block.len() / k;
        let mut count = [0usize; 3];
        match plan.event {
            None => count[NO_EVENT] = len,
            Some(e) => {
                for (i, out) in block.chunks_exact(k).enumerate() {
                    let y = out[e];
                    let c = if y == 0.0 {
                        self.events.trials += 1;
                        NO_EVENT
                    } else if y == 1.0 {
                        self.events.trials += 1;
                        self.events.events += 1;
                        EVENT
                    } else {
                        self.events.unknown += 1;
                        if !y.is_nan() && self.bad_event.is_none() {
                            self.bad_event = Some((first + i as u64, y));
                        }
                        UNKNOWN
                    };
                    self.class_of[i] = c;
                    count[c] += 1;
                }
            }
        }
        // A chunk of one class (every chunk of a run without event output) takes each column
        // whole; otherwise each class gathers its rows from the column.
        let single = count.iter().position(|&c| c == len);
        if single.is_none() {
            for m in &mut self.members {
                m.clear();
            }
            for (i, &c) in self.class_of[..len].iter().enumerate() {
                self.members[c].push(i);
            }
        }
        // One output: the rows are its column.
        let cols: &[f64] = if k == 1 {
            block
        } else {
            transpose(block, k, &mut self.cols[..len * k]);
            &self.cols[..len * k]
        };
        let mut exact = plan.exact.mine();
        let exact = &mut *exact;
        for (j, column) in cols.chunks_exact(len).enumerate() {
            let (lsl, usl) = (plan.lsl[j], plan.usl[j]);
            exact.sketches[j].push_slice(column);
            let moments = &mut self.classes[j];
            let (mut below, mut above) = (0, 0);
            let mut add = |c: usize, xs: &[f64]| {
                let (m, b, a) = Moments::from_slice_with_limits(xs, lsl, usl);
                moments[c].merge(&m);
                below += b;
                above += a;
            };
            match single {
                Some(c) => add(c, column),
                None => {
                    for (c, rows_c) in self.members.iter().enumerate() {
                        if rows_c.is_empty() {
                            continue;
                        }
                        let gathered = &mut self.gathered[..rows_c.len()];
                        for (g, &i) in gathered.iter_mut().zip(rows_c) {
                            *g = column[i];
                        }
                        add(c, gathered);
                    }
                }
            }
            exact.below[j] += below;
            exact.above[j] += above;
        }
    }
}

/// Writes the row-major `rows` (`k` values per row) column-major into `cols`: column j is
/// `cols[j * len..(j + 1) * len]` with `len = rows.len() / k`. Two columns per sweep over the
/// rows: each row gives one contiguous pair, stored into both columns.
fn transpose(rows: &[f64], k: usize, cols: &mut [f64]) {
    let len = rows.len() / k;
    let mut pairs = cols.chunks_exact_mut(2 * len);
    for (p, pair) in pairs.by_ref().enumerate() {
        let j = 2 * p;
        let (c0, c1) = pair.split_at_mut(len);
        for ((d0, d1), row) in c0.iter_mut().zip(c1.iter_mut()).zip(rows.chunks_exact(k)) {
            let two = &row[j..j + 2];
            (*d0, *d1) = (two[0], two[1]);
        }
    }
    if k % 2 == 1 {
        let last = pairs.into_remainder();
        for (d, row) in last.iter_mut().zip(rows.chunks_exact(k)) {
            *d = row[k - 1];
        }
    }
}

/// Statistics of one output over the batches of the current group.
#[derive(Default)]
struct GroupOutput {
    all: Moments,
    within: PooledWithin,
    event: Moments,
    co: CoMoment,
}

/// Runs `settings.samples` samples of `model` (or the groups of `shard` only) and returns the
/// mergeable statistics.
///
/// `outputs` describes each model output. `sink`, when given, receives every batch's outputs
/// (row-major, `outputs.len()` values per sample) with the index of its first sample, in batch
/// order, from the calling thread. `observer` gets progress reports from the calling thread.
/// The result is bit-identical for any rayon thread count, and merging the partials of any
/// shard split gives the bits of the unsharded run.
///
/// Errors on invalid settings or shard, outputs that do not match the model, a non-finite
/// reference, or an event output that gives a value other than 0, 1 or NaN.
pub fn run<M: SampleModel>(
    model: &M,
    outputs: &[OutputSpec],
    settings: &RunSettings,
    shard: Option<Shard>,
    mut sink: Option<Sink<'_>>,
    observer: &dyn Observer,
) -> Result<Partial, McError> {
    let layout = Layout::new(settings)?;
    let k = model.outputs();
    if k == 0 {
        return Err(McError::NoOutputs);
    }
    if outputs.len() != k {
        return Err(McError::OutputCount {
            specs: outputs.len(),
            model: k,
        });
    }
    if let Some(e) = settings.event_output
        && e >= k
    {
        return Err(McError::EventOutput {
            index: e,
            outputs: k,
        });
    }
    let shard = shard.unwrap_or(Shard { index: 0, count: 1 });
    let groups = layout.shard_groups(shard)?;
    let template = outputs
        .iter()
        .map(|o| {
            QuantileSketch::new(o.reference).map_err(|source| McError::Output {
                name: o.name.clone(),
                source,
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let plan = Plan {
        model,
        layout,
        seed: settings.seed,
        lsl: outputs
            .iter()
            .map(|o| o.limits.lsl().unwrap_or(f64::NEG_INFINITY))
            .collect(),
        usl: outputs
            .iter()
            .map(|o| o.limits.usl().unwrap_or(f64::INFINITY))
            .collect(),
        reference: outputs.iter().map(|o| o.reference).collect(),
        event: settings.event_output,
        keep_rows: sink.is_some(),
        exact: PerWorker::new(&template),
    };
    let event_name = settings.event_output.map(|e| outputs[e].name.clone());
    let mut partial = Partial {
        version: VERSION.to_string(),
        source: String::new(),
        settings: *settings,
        outputs: outputs.to_vec(),
        shard_count: shard.count,
        first_group: groups.start,
        end_group: groups.end,
        events: settings.event_output.map(|_| EventCounts::default()),
        stats: template.iter().cloned().map(OutputStats::new).collect(),
    };
    let batches = layout.group_batches(groups.clone());
    let samples = layout.group_samples(groups);
    let total = samples.end - samples.start;
    let per_thread = if plan.keep_rows {
        WAVE_BATCHES_PER_THREAD_WITH_ROWS
    } else {
        WAVE_BATCHES_PER_THREAD
    };
    let wave_len = (per_thread * rayon::current_num_threads()).max(1) as u64;
    let mut group: Vec<GroupOutput> = (0..k).map(|_| GroupOutput::default()).collect();
    observer.progress(0, total);
    let mut next = batches.start;
    while next < batches.end {
        let end = next.saturating_add(wave_len).min(batches.end);
        // A usize range is an indexed parallel iterator: splits keep batch order (a batch is
        // milliseconds of work, so rayon may split down to single batches).
        let mut wave = (0..(end - next) as usize)
            .into_par_iter()
            .fold(Wave::new, |mut w, i| {
                plan.run_batch(next + i as u64, &mut w);
                w
            })
            .reduce(Wave::new, Wave::append);
        // rayon keeps the order of an indexed iterator; sorting makes that independent of it.
        wave.batches.sort_unstable_by_key(|b| b.index);
        for bs in &wave.batches {
            if let Some((sample, value)) = bs.bad_event {
                return Err(McError::EventValue {
                    name: event_name.clone().unwrap_or_default(),
                    sample,
                    value,
                });
            }
            if let (Some(sink), Some(rows)) = (sink.as_mut(), bs.rows.as_ref()) {
                sink(bs.first_sample, rows);
            }
            if let Some(ev) = partial.events.as_mut() {
                ev.events += bs.events.events;
                ev.trials += bs.events.trials;
                ev.unknown += bs.events.unknown;
            }
            for (g, o) in group.iter_mut().zip(&bs.outputs) {
                g.all.merge(&o.all);
                g.within.push_subgroup(&o.all);
                g.event.merge(&o.event);
                g.co.merge(&o.co);
            }
            let last_of_group = bs.index + 1 == batches.end
                || layout.group_of_batch(bs.index + 1) != layout.group_of_batch(bs.index);
            if last_of_group {
                for (s, g) in partial.stats.iter_mut().zip(group.iter_mut()) {
                    let g = std::mem::take(g);
                    s.non_finite += g.all.non_finite();
                    s.groups.push(g.all);
                    s.within.push(g.within);
                    if plan.event.is_some() {
                        s.event_groups.push(g.event);
                        s.event_comoments.push(g.co);
                    }
                }
            }
        }
        let done = layout.batch_samples(end - 1).end - samples.start;
        observer.progress(done, total);
        next = end;
    }
    for worker in plan.exact.0 {
        let w = worker.into_inner().unwrap_or_else(|e| e.into_inner());
        for (j, s) in partial.stats.iter_mut().enumerate() {
            // Every sketch of the run is cloned from one template (same reference and
            // resolution), so the merge cannot fail.
            s.sketch
                .merge(&w.sketches[j])
                .expect("sketches share one template");
            s.below_lsl += w.below[j];
            s.above_usl += w.above[j];
        }
    }
    Ok(partial)
}
