//! The mergeable result of a run or of one shard of it, and the merge of shards.
//!
//! A [`Partial`] keeps, per output, one [`Moments`] (and one [`PooledWithin`], one event-only
//! [`Moments`] and one [`CoMoment`]) per group of batches, plus one [`QuantileSketch`] and exact
//! counts. Totals are formed only when summarizing, by folding the group entries in group order;
//! a single run and any shard split therefore fold the very same list, and agree to the bit. The
//! sketch and the counts merge exactly (integer addition) in any grouping.
//!
//! Size: O(groups) small entries per output, plus one sketch per output whose counter range is
//! bounded (see `crate::stats::QuantileSketch`), so a partial does not grow with the number of
//! samples except through the group lists (one entry per batch_size · group_batches samples).

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::{CoMoment, Layout, McError, OutputSpec, RunSettings};
use crate::stats::{Moments, PooledWithin, QuantileSketch};

/// Version of the tool that wrote a partial; partials of different versions are not merged.
pub(crate) const VERSION: &str = env!("CARGO_PKG_VERSION");

/// Statistics of one output over the groups of a partial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct OutputStats {
    /// Moments of all samples, one entry per group (batches merged in batch order).
    pub groups: Vec<Moments>,
    /// Batch moments pooled as subgroups, one entry per group.
    pub within: Vec<PooledWithin>,
    /// Sketch of all samples.
    pub sketch: QuantileSketch,
    /// Finite samples strictly below LSL.
    pub below_lsl: u64,
    /// Finite samples strictly above USL.
    pub above_usl: u64,
    /// Non-finite samples.
    pub non_finite: u64,
    /// Moments of event samples only, one entry per group (empty without event output).
    pub event_groups: Vec<Moments>,
    /// Co-moment of (x - reference, event indicator), one entry per group (empty without event
    /// output).
    pub event_comoments: Vec<CoMoment>,
}

impl OutputStats {
    pub(crate) fn new(sketch: QuantileSketch) -> Self {
        Self {
            groups: Vec::new(),
            within: Vec::new(),
            sketch,
            below_lsl: 0,
            above_usl: 0,
            non_finite: 0,
            event_groups: Vec::new(),
            event_comoments: Vec::new(),
        }
    }
}

/// Exact counts of the event indicator.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct EventCounts {
    /// Samples with indicator 1.
    pub events: u64,
    /// Samples with indicator 0 or 1.
    pub trials: u64,
    /// Samples with indicator NaN.
    pub unknown: u64,
}

/// The mergeable result of a run or of one shard: settings, output specifications, the groups
/// covered and the per-group statistics. Serializes to JSON exactly (every f64 round-trips).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Partial {
    /// `CARGO_PKG_VERSION` of the tool that wrote it.
    pub(crate) version: String,
    /// Fingerprint of the input the samples were computed from (set by the caller with
    /// [`Partial::with_source`]; empty when none was given). Partials of different sources are
    /// not merged.
    pub(crate) source: String,
    /// Settings of the whole run.
    pub(crate) settings: RunSettings,
    /// Output specifications, one per model output.
    pub(crate) outputs: Vec<OutputSpec>,
    /// Number of shards of the split this partial belongs to (1 once complete); its groups are
    /// whole shards of that split. Partials of different splits are not merged.
    pub(crate) shard_count: u32,
    /// First group covered.
    pub(crate) first_group: u64,
    /// End (exclusive) of the groups covered.
    pub(crate) end_group: u64,
    /// Event counts (present exactly when the settings name an event output).
    pub(crate) events: Option<EventCounts>,
    /// Statistics per output.
    pub(crate) stats: Vec<OutputStats>,
}

impl Partial {
    /// Version of flapstack that produced this partial.
    pub fn version(&self) -> &str {
        &self.version
    }

    /// The same partial, labelled with the fingerprint of the input it was computed from.
    pub fn with_source(mut self, fingerprint: &str) -> Self {
        self.source = fingerprint.to_string();
        self
    }

    /// Fingerprint of the input the partial was computed from (empty when unlabelled).
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The split this partial belongs to: (first shard, end shard exclusive, shard count),
    /// shards 0-based; `None` for an inconsistent partial.
    pub fn shards(&self) -> Option<(u32, u32, u32)> {
        let layout = Layout::new(&self.settings).ok()?;
        let s = layout.shards_covering(&self.groups(), self.shard_count)?;
        Some((s.start, s.end, self.shard_count))
    }

    /// Settings of the whole run.
    pub fn settings(&self) -> &RunSettings {
        &self.settings
    }

    /// Output specifications.
    pub fn outputs(&self) -> &[OutputSpec] {
        &self.outputs
    }

    /// Groups covered (0-based, end exclusive).
    pub fn groups(&self) -> Range<u64> {
        self.first_group..self.end_group
    }

    /// Samples covered (0-based indices, end exclusive).
    pub fn samples(&self) -> Range<u64> {
        Layout::new(&self.settings)
            .map(|l| l.group_samples(self.groups()))
            .unwrap_or(0..0)
    }

    /// True when the partial covers every sample of the run.
    pub fn is_complete(&self) -> bool {
        Layout::new(&self.settings)
            .is_ok_and(|l| self.first_group == 0 && self.end_group == l.groups)
    }

    /// Moments of all samples of output `output`, groups folded in group order; `None` for an
    /// output index out of range.
    pub fn moments(&self, output: usize) -> Option<Moments> {
        self.stats.get(output).map(|s| fold_moments(&s.groups))
    }

    /// Quantile sketch of output `output`; `None` for an index out of range.
    pub fn sketch(&self, output: usize) -> Option<&QuantileSketch> {
        self.stats.get(output).map(|s| &s.sketch)
    }

    /// Checks that the contents are consistent with the settings (for partials read from files)
    /// and returns the layout.
    pub(crate) fn check(&self) -> Result<Layout, McError> {
        let bad = |msg: String| Err(McError::InvalidPartial(msg));
        let layout = Layout::new(&self.settings)?;
        let k = self.outputs.len();
        if k == 0 || self.stats.len() != k {
            return bad(format!(
                "{} output specifications and {} output statistics; need the same number, at \
                 least 1",
                k,
                self.stats.len()
            ));
        }
        if let Some(e) = self.settings.event_output
            && e >= k
        {
            return Err(McError::EventOutput {
                index: e,
                outputs: k,
            });
        }
        if self.settings.event_output.is_some() != self.events.is_some() {
            return bad("event counts must be present exactly when an event output is set".into());
        }
        if self.first_group >= self.end_group || self.end_group > layout.groups {
            return bad(format!(
                "group range {}..{} is empty or leaves the run's {} groups",
                self.first_group, self.end_group, layout.groups
            ));
        }
        if layout
            .shards_covering(&self.groups(), self.shard_count)
            .is_none()
        {
            return bad(format!(
                "group range {}..{} is not made of whole shards of a split into {} shards",
                self.first_group, self.end_group, self.shard_count
            ));
        }
        let groups = self.end_group - self.first_group;
        let samples = layout.group_samples(self.groups());
        let covered = samples.end - samples.start;
        if let Some(ev) = self.events
            && (ev.events > ev.trials || ev.trials.checked_add(ev.unknown) != Some(covered))
        {
            return bad(format!(
                "event counts {ev:?} are inconsistent with the {covered} samples covered"
            ));
        }
        let with_events = self.events.is_some();
        for (spec, s) in self.outputs.iter().zip(&self.stats) {
            let name = &spec.name;
            let lists = [
                s.groups.len(),
                s.within.len(),
                if with_events {
                    s.event_groups.len()
                } else {
                    groups as usize
                },
                if with_events {
                    s.event_comoments.len()
                } else {
                    groups as usize
                },
            ];
            let stray_event_lists =
                !with_events && (!s.event_groups.is_empty() || !s.event_comoments.is_empty());
            if lists.iter().any(|&l| l as u64 != groups) || stray_event_lists {
                return bad(format!(
                    "output {name:?}: per-group lists of lengths {lists:?} for {groups} groups"
                ));
            }
            let (mut finite, mut non_finite) = (0u64, 0u64);
            for (i, m) in s.groups.iter().enumerate() {
                let g = self.first_group + i as u64;
                let r = layout.group_samples(g..g + 1);
                if m.count() + m.non_finite() != r.end - r.start {
                    return bad(format!(
                        "output {name:?}: group {g} holds {} samples, the layout gives {}",
                        m.count() + m.non_finite(),
                        r.end - r.start
                    ));
                }
                finite += m.count();
                non_finite += m.non_finite();
            }
            if s.sketch.count() != finite
                || s.sketch.non_finite() != non_finite
                || s.non_finite != non_finite
                || s.below_lsl + s.above_usl > finite
                || s.sketch.reference() != spec.reference
            {
                return bad(format!(
                    "output {name:?}: sketch ({} finite, {} non-finite, reference {}) or counts \
                     (below {}, above {}, non-finite {}) disagree with the group moments ({finite} \
                     finite, {non_finite} non-finite, reference {})",
                    s.sketch.count(),
                    s.sketch.non_finite(),
                    s.sketch.reference(),
                    s.below_lsl,
                    s.above_usl,
                    s.non_finite,
                    spec.reference
                ));
            }
            if !s.event_comoments.iter().all(CoMoment::is_valid) {
                return bad(format!("output {name:?}: non-finite co-moment"));
            }
        }
        Ok(layout)
    }
}

/// Folds group moments in group order from an empty accumulator.
pub(crate) fn fold_moments(groups: &[Moments]) -> Moments {
    let mut total = Moments::new();
    groups.iter().for_each(|m| total.merge(m));
    total
}

/// Folds pooled within-subgroup sums in group order.
pub(crate) fn fold_within(groups: &[PooledWithin]) -> PooledWithin {
    let mut total = PooledWithin::new();
    groups.iter().for_each(|p| total.merge(p));
    total
}

/// Folds co-moments in group order.
pub(crate) fn fold_comoments(groups: &[CoMoment]) -> CoMoment {
    let mut total = CoMoment::new();
    groups.iter().for_each(|c| total.merge(c));
    total
}

/// Refuses two partials of different runs, naming the first difference.
fn same_run(a: &Partial, b: &Partial) -> Result<(), McError> {
    if a.version != b.version {
        return Err(McError::VersionMismatch {
            a: a.version.clone(),
            b: b.version.clone(),
        });
    }
    if a.source != b.source {
        return Err(McError::SourceMismatch {
            a: a.source.clone(),
            b: b.source.clone(),
        });
    }
    let (sa, sb) = (&a.settings, &b.settings);
    if sa.seed != sb.seed {
        return Err(McError::SeedMismatch {
            a: sa.seed,
            b: sb.seed,
        });
    }
    let differ = |field: &'static str, x: String, y: String| {
        Err(McError::SettingsMismatch { field, a: x, b: y })
    };
    if sa.samples != sb.samples {
        return differ("samples", sa.samples.to_string(), sb.samples.to_string());
    }
    if sa.batch_size != sb.batch_size {
        return differ(
            "batch_size",
            sa.batch_size.to_string(),
            sb.batch_size.to_string(),
        );
    }
    if sa.group_batches != sb.group_batches {
        return differ(
            "group_batches",
            sa.group_batches.to_string(),
            sb.group_batches.to_string(),
        );
    }
    if a.shard_count != b.shard_count {
        return differ(
            "shard count",
            a.shard_count.to_string(),
            b.shard_count.to_string(),
        );
    }
    if sa.event_output != sb.event_output {
        return differ(
            "event_output",
            format!("{:?}", sa.event_output),
            format!("{:?}", sb.event_output),
        );
    }
    if a.outputs.len() != b.outputs.len() {
        return Err(McError::SpecMismatch(format!(
            "{} outputs in one, {} in another",
            a.outputs.len(),
            b.outputs.len()
        )));
    }
    for (i, (x, y)) in a.outputs.iter().zip(&b.outputs).enumerate() {
        if x != y {
            return Err(McError::SpecMismatch(format!(
                "output {i} is {x:?} in one and {y:?} in another"
            )));
        }
    }
    Ok(())
}

/// Merges partials of one run, given in any order, into one partial covering their union.
///
/// Refuses partials of different versions, sources, seeds, settings, shard splits or output
/// specifications, partials that overlap and partials that leave a gap between them (naming the
/// samples and the shards). The parts need not cover the whole run;
/// [`summarize`](super::summarize) requires that.
pub fn merge(parts: &[Partial]) -> Result<Partial, McError> {
    merge_parts(parts, None)
}

/// [`merge`], with a name for each part (e.g. its file path): an error about one part names
/// it, and a part that does not belong to the run of the first is named with the first.
pub fn merge_named(parts: &[Partial], names: &[String]) -> Result<Partial, McError> {
    merge_parts(parts, Some(names))
}

fn merge_parts(parts: &[Partial], names: Option<&[String]>) -> Result<Partial, McError> {
    let Some(first) = parts.first() else {
        return Err(McError::NoParts);
    };
    let name = |i: usize| {
        names
            .and_then(|n| n.get(i).cloned())
            .unwrap_or_else(|| format!("partial {}", i + 1))
    };
    let in_part = |i: usize, e: McError| match names {
        Some(_) => McError::InPart {
            part: name(i),
            source: Box::new(e),
        },
        None => e,
    };
    let layout = first.check().map_err(|e| in_part(0, e))?;
    for (i, p) in parts.iter().enumerate().skip(1) {
        same_run(first, p).map_err(|e| match names {
            Some(_) => McError::Differs {
                part: name(i),
                first: name(0),
                source: Box::new(e),
            },
            None => e,
        })?;
        p.check().map_err(|e| in_part(i, e))?;
    }
    let mut order: Vec<&Partial> = parts.iter().collect();
    order.sort_by_key(|p| p.first_group);
    let split = first.shard_count;
    for w in order.windows(2) {
        let (a, b) = (w[0], w[1]);
        if b.first_group < a.end_group {
            let groups = b.first_group..a.end_group.min(b.end_group);
            let samples = layout.group_samples(groups.clone());
            return Err(McError::Overlap {
                start: samples.start,
                end: samples.end,
                first_group: groups.start,
                end_group: groups.end,
            });
        }
        if b.first_group > a.end_group {
            return Err(layout.missing(a.end_group..b.first_group, split));
        }
    }
    let mut merged = order[0].clone();
    for p in &order[1..] {
        merged.end_group = p.end_group;
        if let (Some(m), Some(e)) = (merged.events.as_mut(), p.events) {
            m.events += e.events;
            m.trials += e.trials;
            m.unknown += e.unknown;
        }
        for (m, s) in merged.stats.iter_mut().zip(&p.stats) {
            m.groups.extend_from_slice(&s.groups);
            m.within.extend_from_slice(&s.within);
            m.event_groups.extend_from_slice(&s.event_groups);
            m.event_comoments.extend_from_slice(&s.event_comoments);
            m.below_lsl += s.below_lsl;
            m.above_usl += s.above_usl;
            m.non_finite += s.non_finite;
            // Both sketches were checked to have the output's reference, and their resolution
            // is the default of every run; a mismatch is a corrupted file.
            m.sketch
                .merge(&s.sketch)
                .map_err(|e| McError::InvalidPartial(e.to_string()))?;
        }
    }
    if merged.is_complete() {
        merged.shard_count = 1;
    }
    Ok(merged)
}
