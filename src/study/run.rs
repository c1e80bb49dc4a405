//! Running a study: the Monte Carlo over the coupled model (or a shard of it), and turning the
//! (merged) partial result into a [`StudyResult`] with capability, contributions, pretension and
//! jam probability. Pure: no printing, no files.

use super::contrib::{Linearise, Stacks, stacks, stacks_with};
use super::result::{
    Contributor, Envelope, ForceContributions, Histogram, LeftOut, LeftOutOutput, MeasureResult,
    MechanismResult, PretensionResult, RollerFit, StudyResult, Timing,
};
use super::{Coupling, StudyModel};
use crate::assembly::Assembly;
use crate::montecarlo::{
    self, McError, Observer, OutputSpec, Partial, RunSettings, RunSummary, Shard, Sink,
};
use crate::stats::{SpecLimits, clopper_pearson};

/// Why a study could not run.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The file has no tolerance model.
    #[error(
        "the assembly has no parts, moves and measures to study (it may still be swept or solved)"
    )]
    NoModel,
    /// Monte Carlo error (settings, shards, merge).
    #[error(transparent)]
    MonteCarlo(#[from] McError),
    /// Specification limits the statistics refuse.
    #[error("measure `{0}`: {1}")]
    Limits(String, String),
}

/// Batches per group: a run splits into shards of whole groups (16 x 4096 = 65536 samples).
pub const GROUP_BATCHES: u32 = 16;

/// A study ready to run: the model and its outputs.
pub struct Study<'a> {
    /// Tolerance model.
    pub assembly: &'a Assembly,
    /// Coupled mechanism.
    pub coupling: Option<&'a Coupling>,
    /// Drawn measure values: the coupling's misalignments and offsets are deviations from them.
    drawn: Vec<f64>,
    outputs: Vec<OutputSpec>,
}

impl<'a> Study<'a> {
    /// Prepare a study; `coupling` couples the force solver.
    pub fn new(
        assembly: &'a Assembly,
        coupling: Option<&'a Coupling>,
    ) -> Result<Study<'a>, StudyError> {
        let drawn: Vec<f64> = assembly.measures.iter().map(|m| m.drawn).collect();
        let mut outputs = Vec::new();
        let interference: Vec<usize> = assembly
            .pretension
            .iter()
            .map(|p| p.interference_measure)
            .collect();
        for (i, m) in assembly.measures.iter().enumerate() {
            // Interference measures count samples above zero (a roller larger than its gap).
            let (lsl, usl) = if interference.contains(&i) {
                (None, Some(0.0))
            } else {
                (m.lsl, m.usl)
            };
            let limits = SpecLimits::new(lsl, usl)
                .map_err(|e| StudyError::Limits(m.name.clone(), e.to_string()))?;
            outputs.push(OutputSpec {
                name: m.name.clone(),
                reference: m.nominal,
                limits,
            });
        }
        if let Some(c) = coupling {
            let model = StudyModel {
                assembly,
                coupling: Some(c),
                drawn: &drawn,
            };
            let mut scratch = assembly.scratch();
            assembly.set_nominal(&mut scratch);
            let mut out = vec![0.0; model.output_count()];
            model.evaluate(&mut scratch, &mut out);
            let m = assembly.measures.len();
            for (k, (name, _)) in c.output_names().iter().enumerate() {
                let limits = match c.output_usl(k) {
                    Some(usl) => SpecLimits::new(None, Some(usl))
                        .map_err(|e| StudyError::Limits(name.to_string(), e.to_string()))?,
                    None => SpecLimits::none(),
                };
                let reference = if out[m + k].is_finite() {
                    out[m + k]
                } else {
                    0.0
                };
                outputs.push(OutputSpec {
                    name: name.to_string(),
                    reference,
                    limits,
                });
            }
        }
        Ok(Study {
            assembly,
            coupling,
            drawn,
            outputs,
        })
    }

    /// The model the runner samples.
    pub fn model(&self) -> StudyModel<'_> {
        StudyModel {
            assembly: self.assembly,
            coupling: self.coupling,
            drawn: &self.drawn,
        }
    }

    /// Output specifications, in model order.
    pub fn outputs(&self) -> &[OutputSpec] {
        &self.outputs
    }

    /// Monte Carlo settings for `samples` and `seed`.
    pub fn settings(&self, samples: u64, seed: u64) -> RunSettings {
        let mut s = RunSettings::new(seed, samples);
        // Groups of 16 batches (65536 samples) are the unit of sharding.
        s.group_batches = GROUP_BATCHES;
        if let Some(c) = self.coupling {
            s.event_output = Some(self.assembly.measures.len() + c.output_count() - 1);
        }
        s
    }

    /// Run the Monte Carlo (or one shard of it).
    pub fn run(
        &self,
        samples: u64,
        seed: u64,
        shard: Option<Shard>,
        sink: Option<Sink<'_>>,
        observer: &dyn Observer,
    ) -> Result<Partial, StudyError> {
        let settings = self.settings(samples, seed);
        Ok(montecarlo::run(
            &self.model(),
            &self.outputs,
            &settings,
            shard,
            sink,
            observer,
        )?)
    }
}

/// Histogram of an output from its quantile sketch: 400 equally spaced quantiles binned into
/// `bins` equal-width bins between the 0.1 % and 99.9 % quantiles (widened to min/max when
/// those are close), counts scaled to the sample count.
fn histogram(partial: &Partial, output: usize, bins: usize) -> Histogram {
    let Some(sk) = partial.sketch(output) else {
        return Histogram {
            edges: vec![],
            counts: vec![],
        };
    };
    let n = sk.count();
    // The 400 quantiles the counts are read from and the two range ends, in one sweep.
    let q = 400;
    let mut ps: Vec<f64> = (0..q).map(|k| (k as f64 + 0.5) / q as f64).collect();
    ps.extend([0.001, 0.999]);
    let values = sk.quantiles(&ps);
    let (Some(lo), Some(hi)) = (values[q], values[q + 1]) else {
        return Histogram {
            edges: vec![],
            counts: vec![],
        };
    };
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (
            lo - 1e-12f64.max(lo.abs() * 1e-9),
            hi + 1e-12f64.max(hi.abs() * 1e-9),
        )
    };
    let w = (hi - lo) / bins as f64;
    let edges: Vec<f64> = (0..=bins).map(|i| lo + w * i as f64).collect();
    let mut counts = vec![0f64; bins];
    for value in &values[..q] {
        if let Some(v) = *value {
            if v < lo || v > hi {
                continue;
            }
            let b = (((v - lo) / w) as usize).min(bins - 1);
            counts[b] += n as f64 / q as f64;
        }
    }
    Histogram {
        edges,
        counts: counts.into_iter().map(|c| c.round() as u64).collect(),
    }
}

/// Percentile bands of the actuator force along the stroke over the first `n` samples of the
/// run (regenerated from batch 0's random stream, so they are samples of the run itself).
fn envelope(study: &Study, c: &Coupling, seed: u64, n: usize) -> Envelope {
    let asm = study.assembly;
    // The measures of the run's first n samples, drawn as the runner draws them (chunk by chunk
    // from batch 0's stream).
    let model = super::StudyModel {
        assembly: asm,
        coupling: None,
        drawn: &study.drawn,
    };
    let k = asm.measures.len();
    let mut rows = vec![0.0f64; n * k];
    let mut rng = montecarlo::batch_rng(seed, 0);
    let mut scratch = asm.scratch();
    for chunk in rows.chunks_mut(montecarlo::CHUNK * k) {
        montecarlo::SampleModel::sample_rows(&model, &mut rng, &mut scratch, chunk);
    }
    let steps = c.solver.steps().len();
    let mut per_step: Vec<Vec<f64>> = vec![Vec::with_capacity(n); steps];
    let mut count = 0;
    let mut samples = Vec::with_capacity(n);
    for meas in rows.chunks_exact(k) {
        if meas.iter().any(|v| v.is_nan()) {
            continue;
        }
        let x = c.inputs(meas, &study.drawn);
        samples.push((x.stiffness_scale, x.misalign_rad[0]));
        let (hist, _) = c.solver.history(&x);
        for (k, h) in hist.iter().enumerate() {
            per_step[k].push(h.actuator_n.iter().fold(0.0f64, |m, f| m.max(f.abs())));
        }
        count += 1;
    }
    let q = |v: &mut Vec<f64>, p: f64| -> f64 {
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_by(|a, b| a.total_cmp(b));
        let i = ((v.len() - 1) as f64 * p).round() as usize;
        v[i]
    };
    let mut e = Envelope {
        samples: count,
        stroke_m: c.solver.steps().iter().map(|s| s.stroke_m).collect(),
        p05_n: vec![],
        p50_n: vec![],
        p95_n: vec![],
        max_n: vec![],
        misalignment_samples: samples,
    };
    for v in per_step.iter_mut() {
        e.p05_n.push(q(v, 0.05));
        e.p50_n.push(q(v, 0.5));
        e.p95_n.push(q(v, 0.95));
        e.max_n.push(q(v, 1.0));
    }
    e
}

/// The contributors of output `k` of `st`, largest variance share first (zero shares left
/// out).
fn contributors_of(st: &Stacks, k: usize) -> Vec<Contributor> {
    st.shares(k)
        .into_iter()
        .filter(|(_, share)| *share > 0.0)
        .map(|(i, share)| {
            let s = &st.sources[i];
            Contributor {
                source: s.source.clone(),
                variance_share: share,
                sigma: s.sigma[k],
                low: s.low[k],
                median: s.median[k],
                high: s.high[k],
            }
        })
        .collect()
}

/// The HLM stack of the max actuator force (output 0 of the coupling, after the measures):
/// every source's runs through the assembly and the coupling's solver.
pub fn force_contributions(study: &Study) -> Option<ForceContributions> {
    study.coupling?;
    let asm = study.assembly;
    let model = study.model();
    let k = asm.measures.len();
    let st = stacks_with(
        asm,
        model.output_count(),
        Linearise::SecantOrDeparture,
        |values, out| {
            let mut s = asm.scratch();
            s.values.copy_from_slice(values);
            model.evaluate(&mut s, out);
        },
    );
    Some(ForceContributions {
        nominal_n: st.sources.first().map_or(f64::NAN, |s| s.median[k]),
        worst_case_half_n: st.worst_case[k],
        rss_sigma_n: st.rss_sigma[k],
        contributors: contributors_of(&st, k),
    })
}

/// Facts about the file the result names.
pub struct Provenance<'a> {
    /// Assembly name.
    pub name: &'a str,
    /// Description.
    pub description: &'a str,
    /// File fingerprint.
    pub fingerprint: &'a str,
    /// Input warnings and notes, each with its severity.
    pub warnings: Vec<crate::diagnostic::InputWarning>,
    /// Model assumptions in words.
    pub assumptions: Vec<String>,
    /// The factor every tolerance spread of the study's assembly was multiplied by
    /// ([`Assembly::scale_spreads`]; 1: the file's tolerances).
    pub tolerance_scale: f64,
}

/// The provenance label of a run's partial results ([`Partial::with_source`]): the file
/// fingerprint, and ` tolerance_scale=K` after it when the run scaled every spread by K != 1,
/// so partials of different scales are never merged.
pub fn partial_source(fingerprint: &str, tolerance_scale: f64) -> String {
    if tolerance_scale == 1.0 {
        fingerprint.to_string()
    } else {
        format!("{fingerprint} tolerance_scale={tolerance_scale}")
    }
}

/// The file fingerprint and tolerance scale of a [`partial_source`] label (the scale `None`
/// when its text is not a number).
pub fn parse_partial_source(source: &str) -> (&str, Option<f64>) {
    match source.split_once(" tolerance_scale=") {
        Some((fingerprint, k)) => (fingerprint, k.parse().ok()),
        None => (source, Some(1.0)),
    }
}

/// The assumption a study with scaled spreads states.
pub fn tolerance_scale_assumption(k: f64) -> String {
    format!(
        "Tolerance scale {k}: every tolerance spread x {k} (each random tolerance and variation \
         half-width, about its mean, with the same shape); systematic values unchanged (nominals, \
         the mean shifts of asymmetric tolerances, each variation's nominal), and so are the mating \
         floats of hole/pin and slot/pin clearances and the specification limits. What remains as \
         k shrinks is what no tightening of the tolerances removes."
    )
}

/// Every roller's pretension (paper section 4) from a complete partial and its summary.
pub fn pretension(
    asm: &Assembly,
    partial: &Partial,
    summary: &RunSummary,
    confidence: f64,
) -> Vec<PretensionResult> {
    asm.pretension
        .iter()
        .map(|p| {
            let sk = partial.sketch(p.assembling_measure);
            let q = sk.and_then(|s| s.quantile(0.00135)).unwrap_or(f64::NAN);
            let min = sk.and_then(|s| s.min()).unwrap_or(f64::NAN);
            let o = &summary.outputs[p.interference_measure];
            let n = o.capability.n;
            let (lo, hi) = clopper_pearson(o.above_usl, n, confidence);
            PretensionResult {
                name: p.name.clone(),
                roller_min_diameter_m: p.roller_min_diameter,
                always_assembling_diameter_m: q,
                min_assembling_diameter_m: min,
                pretension_m: p.roller_min_diameter - q,
                interference_probability: (
                    if n > 0 {
                        o.above_usl as f64 / n as f64
                    } else {
                        0.0
                    },
                    lo,
                    hi,
                ),
                interference_measure: p.interference_measure,
                assembling_measure: p.assembling_measure,
                systematic_m: asm.measures[p.interference_measure].nominal,
                solver_roller: None,
            }
        })
        .collect()
}

/// Turn a complete (merged) partial into the study result.
pub fn finish(
    study: &Study,
    partial: &Partial,
    confidence: f64,
    prov: Provenance,
    timing: Timing,
) -> Result<StudyResult, StudyError> {
    let summary = montecarlo::summarize(partial, confidence)?;
    let asm = study.assembly;
    let m = asm.measures.len();
    let st = stacks(asm, m, |values, out| {
        let mut s = asm.scratch();
        s.values.copy_from_slice(values);
        if asm.evaluate(&mut s, out).is_err() {
            out.iter_mut().for_each(|o| *o = f64::NAN);
        }
    });
    let measures: Vec<MeasureResult> = asm
        .measures
        .iter()
        .enumerate()
        .map(|(i, meas)| {
            let contributors = contributors_of(&st, i);
            MeasureResult {
                name: meas.name.clone(),
                unit: meas.unit.clone(),
                unit_factor: meas.unit_factor,
                nominal: meas.nominal,
                lsl: meas.lsl,
                usl: meas.usl,
                mc: summary.outputs[i].clone(),
                worst_case_half: st.worst_case[i],
                rss_sigma: st.rss_sigma[i],
                contributors,
                histogram: histogram(partial, i, 40),
            }
        })
        .collect();
    let mut pretension = pretension(asm, partial, &summary, confidence);
    if let Some(c) = study.coupling {
        for (r, f) in c.map.fit.iter().enumerate() {
            if let Some(k) = f {
                pretension[*k].solver_roller = Some(r + 1);
            }
        }
    }
    let mechanism = match (study.coupling, &summary.event) {
        (Some(c), Some(jam)) => {
            let o = &summary.outputs;
            let mut driver_idx: Vec<usize> = Vec::new();
            let map = &c.map;
            for k in map
                .misalign
                .iter()
                .chain(&map.offset)
                .chain(&map.clearance)
                .flatten()
            {
                driver_idx.push(*k);
            }
            if let Some(k) = map.stiffness_scale {
                driver_idx.push(k);
            }
            driver_idx.extend(map.actuator_offset.iter().flatten());
            driver_idx.extend(map.aero_load);
            driver_idx.extend(map.friction);
            if let Some((_, k)) = &map.flight {
                driver_idx.push(*k);
            }
            let drivers = driver_idx
                .iter()
                .map(|&k| {
                    let r = o[k].event.as_ref();
                    (
                        o[k].name.clone(),
                        r.map(|r| r.mean_all).unwrap_or(o[k].capability.mean),
                        r.and_then(|r| r.mean_event),
                        r.and_then(|r| r.correlation),
                    )
                })
                .collect();
            let roller_fit = (0..c.rollers())
                .map(|r| {
                    let dof = c.roller_dofs[r].clone();
                    match (map.fit[r], map.offset[r], map.clearance[r]) {
                        (Some(k), _, _) => {
                            let p = &pretension[k];
                            let cap = &summary.outputs[p.interference_measure].capability;
                            RollerFit {
                                roller: r + 1,
                                dof,
                                source: format!("pretension {}", p.name),
                                fit_mean_m: Some(cap.mean),
                                fit_sigma_m: Some(cap.sigma_overall),
                                interference_probability: Some(p.interference_probability),
                            }
                        }
                        (None, off, cl) => {
                            let name = |k: Option<usize>, file: String| match k {
                                Some(k) => asm.measures[k].name.clone(),
                                None => file,
                            };
                            let source = if off.is_none() && cl.is_none() {
                                "file".to_string()
                            } else {
                                format!(
                                    "measures {} / {}",
                                    name(off, "file offset".into()),
                                    name(cl, "file clearance".into())
                                )
                            };
                            RollerFit {
                                roller: r + 1,
                                dof,
                                source,
                                fit_mean_m: None,
                                fit_sigma_m: None,
                                interference_probability: None,
                            }
                        }
                    }
                })
                .collect();
            Some(MechanismResult {
                roller_fit,
                actuator_limit_n: c.limit_n(),
                actuator_limits_n: if c.limits.differ() {
                    c.limits.as_slice().to_vec()
                } else {
                    Vec::new()
                },
                utilisation: c
                    .limits
                    .differ()
                    .then(|| o[m + c.output_count() - 2].clone()),
                stroke_steps: c.solver.steps().len(),
                roller_dofs: c.roller_dofs.clone(),
                actuator_dofs: c.actuator_dofs.clone(),
                max_force: o[m].clone(),
                actuator_max: o[m + 1..m + 1 + c.actuators()].to_vec(),
                peak_stroke: o[m + 1 + c.actuators()].clone(),
                roller_max: o[m + 2 + c.actuators()..m + 2 + c.actuators() + c.rollers()].to_vec(),
                jam: jam.clone(),
                drivers,
                force_contributions: force_contributions(study).unwrap_or_default(),
                envelope: envelope(
                    study,
                    c,
                    partial.settings().seed,
                    2000.min(partial.settings().samples as usize),
                ),
            })
        }
        _ => None,
    };
    let measured_inputs = super::result::MeasuredInput::of(asm);
    let correlations = asm.achieved_rank_correlations(partial.settings().seed, 1 << 16);
    let mut result = StudyResult {
        tool_version: env!("CARGO_PKG_VERSION").to_string(),
        assembly: prov.name.to_string(),
        description: prov.description.to_string(),
        file_fingerprint: prov.fingerprint.to_string(),
        seed: partial.settings().seed,
        samples: partial.settings().samples,
        method: "monte_carlo".to_string(),
        confidence,
        jam_target: asm.study.jam_target,
        tolerance_scale: prov.tolerance_scale,
        assumptions: {
            let mut v = prov.assumptions;
            if prov.tolerance_scale != 1.0 {
                v.push(tolerance_scale_assumption(prov.tolerance_scale));
            }
            v.extend(measured_inputs.iter().map(|m| m.sentence()));
            v.extend(correlations.iter().map(|c| {
                format!(
                    "Inputs `{}` and `{}` are correlated through a Gaussian copula (each keeps \
                     its own distribution): rho {:.3} of their normal scores, rank correlation \
                     {:.3} implied for continuous marginals, {:.3} achieved over {} draws.",
                    c.a, c.b, c.rho, c.rank_target, c.rank_achieved, c.draws
                )
            }));
            v
        },
        warnings: prov.warnings,
        measures,
        pretension,
        left_out: left_out(study, partial, &summary),
        mechanism,
        rare_event: None,
        verdict: Default::default(),
        timing,
        measured_inputs,
        correlations,
    };
    result.verdict = crate::study::verdict::Verdict::of(&result);
    Ok(result)
}

/// Samples of the run's first batch examined for why samples cannot be assembled.
const PROBE_SAMPLES: usize = 4096;

/// The outputs with samples left out and, when some are, why the run's first samples that
/// cannot be assembled fail (each step's error, counted).
fn left_out(study: &Study, partial: &Partial, summary: &RunSummary) -> Option<LeftOut> {
    let outputs: Vec<LeftOutOutput> = summary
        .outputs
        .iter()
        .filter(|o| o.capability.non_finite > 0)
        .map(|o| LeftOutOutput {
            name: o.name.clone(),
            n: o.capability.n,
            left_out: o.capability.non_finite,
        })
        .collect();
    if outputs.is_empty() {
        return None;
    }
    let model = study.model();
    let probe =
        PROBE_SAMPLES.min(usize::try_from(partial.settings().samples).unwrap_or(usize::MAX));
    let mut rng = montecarlo::batch_rng(partial.settings().seed, 0);
    let mut scratch = study.assembly.scratch();
    let mut counts: Vec<(String, u64)> = Vec::new();
    let mut failed = 0u64;
    let mut first = 0;
    while first < probe {
        let rows = montecarlo::CHUNK.min(probe - first);
        model.assembly_failures(&mut rng, &mut scratch, rows, &mut |_, e| {
            failed += 1;
            match counts.iter_mut().find(|(m, _)| *m == e.0) {
                Some((_, c)) => *c += 1,
                None => counts.push((e.0, 1)),
            }
        });
        first += rows;
    }
    // Most frequent first; ties in order of first appearance (the sort is stable).
    counts.sort_by_key(|c| std::cmp::Reverse(c.1));
    let other = counts.iter().skip(5).map(|c| c.1).sum();
    counts.truncate(5);
    Some(LeftOut {
        outputs,
        probe_samples: probe as u64,
        probe_unassembled: failed,
        reasons: counts,
        other_reasons: other,
    })
}
