//! The result of a study as plain data: what `summary.json` holds and the report is rendered
//! from. Every value is SI unless its name says otherwise; each measure carries the unit and
//! factor used to display it.

use crate::montecarlo::{EventSummary, OutputSummary};
use crate::rare::RareEventResult;
use serde::{Deserialize, Serialize};

/// Run timing (the only fields that differ between runs of the same file and seed).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Timing {
    /// Wall time of the Monte Carlo, s.
    pub elapsed_s: f64,
    /// Samples per second.
    pub samples_per_s: f64,
    /// Worker threads used.
    pub threads: usize,
    /// Date and time of the run (UTC, RFC 3339).
    pub date: String,
    /// Peak resident set size of the process up to the end of the study (bytes; Linux
    /// `VmHWM`, read by the command line), absent where unknown.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub peak_rss_bytes: Option<u64>,
}

/// One source's contribution to a measure.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Contributor {
    /// Tolerance, variation source or float.
    pub source: String,
    /// Share of the measure's linearised variance, 0..1.
    pub variance_share: f64,
    /// Linearised sigma contribution, SI.
    pub sigma: f64,
    /// HLM: measure value with the source at its low end, SI.
    pub low: f64,
    /// HLM: ... at its median (nominal), SI.
    pub median: f64,
    /// HLM: ... at its high end, SI.
    pub high: f64,
}

/// A histogram of a measure (from the quantile sketch), for charts.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Histogram {
    /// Bin edges, SI (len = counts + 1).
    pub edges: Vec<f64>,
    /// Samples per bin.
    pub counts: Vec<u64>,
}

/// Everything about one measure.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeasureResult {
    /// Name.
    pub name: String,
    /// Display unit (e.g. `mm`, `deg`).
    pub unit: String,
    /// Factor from SI to the display unit.
    pub unit_factor: f64,
    /// Nominal value, SI.
    pub nominal: f64,
    /// Lower specification limit, SI.
    pub lsl: Option<f64>,
    /// Upper specification limit, SI.
    pub usl: Option<f64>,
    /// Monte Carlo statistics and capability (SI).
    pub mc: OutputSummary,
    /// Linearised worst-case half-width from the HLM runs, SI.
    pub worst_case_half: f64,
    /// RSS sigma from the HLM runs, SI.
    pub rss_sigma: f64,
    /// Contributors, largest variance share first.
    pub contributors: Vec<Contributor>,
    /// Histogram of the samples.
    pub histogram: Histogram,
}

/// The pretension of one roller (paper section 4).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PretensionResult {
    /// Roller name.
    pub name: String,
    /// Roller minimum diameter (nominal minus lower size tolerance), m.
    pub roller_min_diameter_m: f64,
    /// Diameter that assembles in 99.865 % of assemblies (the 0.135 % quantile of the
    /// assembling diameter), m: "the roller diameter that always assembles".
    pub always_assembling_diameter_m: f64,
    /// Smallest assembling diameter seen in the run, m.
    pub min_assembling_diameter_m: f64,
    /// Pretension = roller minimum diameter - always-assembling diameter, m (> 0: interference
    /// the system carries as a preload spring).
    pub pretension_m: f64,
    /// Probability that a sampled roller is larger than its gap (interference > 0), with its
    /// Clopper-Pearson interval (low, high).
    pub interference_probability: (f64, f64, f64),
    /// Index of the interference measure in `measures`.
    pub interference_measure: usize,
    /// Index of the assembling-diameter measure in `measures`.
    pub assembling_measure: usize,
    /// The systematic part, m: the interference with every input at its mean, which the
    /// pretension tends to as every tolerance spread goes to zero (what a systematic
    /// assembly-state deformation or a mean shift leaves, and no tightening removes).
    pub systematic_m: f64,
    /// The roller (1-based) whose force-solver fit is this pretension's, if any.
    pub solver_roller: Option<usize>,
}

/// What the force solver took as one roller's fit in its track.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RollerFit {
    /// Roller number (1-based, roller order).
    pub roller: usize,
    /// The roller's normal DOF name.
    pub dof: String,
    /// Where its offset and clearance come from: `pretension NAME` (its misfit and clearance,
    /// the sampled fit), `measures OFFSET / CLEARANCE`, or `file` (the [mechanism] values).
    pub source: String,
    /// The sampled fit the solver used, m (> 0 an interference it carries as a preload, < 0 a
    /// clearance): its mean and sigma, from the pretension's interference measure; `None` when
    /// the offset and clearance are not one sampled quantity.
    pub fit_mean_m: Option<f64>,
    /// Its sigma, m.
    pub fit_sigma_m: Option<f64>,
    /// P(fit > 0) with its interval (low, high).
    pub interference_probability: Option<(f64, f64, f64)>,
}

/// The coupled mechanism: max actuator force and jam probability.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MechanismResult {
    /// The largest actuator force limit, N: the common limit of every actuator unless
    /// `actuator_limits_n` gives one each.
    pub actuator_limit_n: f64,
    /// Each actuator's force limit, N, when they differ (empty: `actuator_limit_n` for all).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub actuator_limits_n: Vec<f64>,
    /// With limits of their own, the largest force-to-limit ratio over the actuators and the
    /// stroke (jammed above 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub utilisation: Option<OutputSummary>,
    /// Stroke steps per sample.
    pub stroke_steps: usize,
    /// Each roller's normal DOF name as the file gives it, in roller order (the order of
    /// `roller_max` and of every per-roller list).
    pub roller_dofs: Vec<String>,
    /// Each actuator's DOF name as the file gives it (the order of `actuator_max`).
    pub actuator_dofs: Vec<String>,
    /// Max |actuator force| over the stroke and all actuators, N.
    pub max_force: OutputSummary,
    /// Per actuator max |force|, N.
    pub actuator_max: Vec<OutputSummary>,
    /// Stroke position of the peak, m.
    pub peak_stroke: OutputSummary,
    /// Per roller max |normal reaction|, N.
    pub roller_max: Vec<OutputSummary>,
    /// Per roller, the fit the solver used (roller order).
    pub roller_fit: Vec<RollerFit>,
    /// Jam event: count, probability and exact interval, drivers.
    pub jam: EventSummary,
    /// Which solver inputs drive jamming: (measure name, mean over all, mean over jammed,
    /// correlation with the jam indicator).
    pub drivers: Vec<(String, f64, Option<f64>, Option<f64>)>,
    /// Which tolerances and variation sources drive the max actuator force (and so the jam):
    /// HLM runs of each source through the solver, the others at nominal.
    #[serde(default)]
    pub force_contributions: ForceContributions,
    /// Force history envelope over a subset of samples: stroke (m), and per step the 5 %, 50 %
    /// and 95 % quantiles and the max of the max |actuator force|, N.
    pub envelope: Envelope,
}

impl MechanismResult {
    /// Whether the actuators have limits of their own.
    pub fn own_limits(&self) -> bool {
        !self.actuator_limits_n.is_empty()
    }

    /// Actuator `a`'s force limit (0-based), N.
    pub fn limit_of(&self, a: usize) -> f64 {
        self.actuator_limits_n
            .get(a)
            .copied()
            .unwrap_or(self.actuator_limit_n)
    }

    /// The output whose exceedance is the jam, with its limit (the result's side of
    /// `Coupling::jam_event`): the largest force above the
    /// common limit, or the utilisation above 1 when the actuators have limits of their own.
    pub fn jam_output(&self) -> (&'static str, f64) {
        if self.own_limits() {
            (UTILISATION_OUTPUT, 1.0)
        } else {
            ("max_actuator_force", self.actuator_limit_n)
        }
    }

    /// The limits in words, as [`ActuatorLimits::words`](crate::mechanism::ActuatorLimits::words).
    pub fn limits_words(&self) -> String {
        if self.own_limits() {
            crate::mechanism::ActuatorLimits::per_actuator(&self.actuator_limits_n).words()
        } else {
            crate::mechanism::ActuatorLimits::uniform(1, self.actuator_limit_n).words()
        }
    }
}

/// The HLM stack of the max actuator force over the stroke: each source at its low end, its
/// median and its high end with every other input at nominal (the mean of a symmetric
/// distribution), through the assembly and the force solver. Each input's half-range is the
/// secant |high - low| / 2 where the force is monotone across the input's range, the larger
/// departure from the force at nominal where it turns back (a minimum there, e.g. aligned
/// tracks without load); its sigma is that times the input's sigma over its half-width, summed
/// in quadrature over the source's inputs; shares are of the sum of those variances.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ForceContributions {
    /// Max actuator force with every input at nominal, N.
    pub nominal_n: f64,
    /// Linearised worst-case half-width (sum of the inputs' half-ranges), N.
    pub worst_case_half_n: f64,
    /// Linearised RSS sigma (root sum of the sources' sigma contributions squared), N.
    pub rss_sigma_n: f64,
    /// Sources with a share above zero, largest first (SI: N).
    pub contributors: Vec<Contributor>,
}

/// Percentile bands of the actuator force along the stroke.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Envelope {
    /// Samples the envelope is drawn from (the first samples of the run).
    pub samples: usize,
    /// Stroke at each step, m.
    pub stroke_m: Vec<f64>,
    /// 5 % quantile per step, N.
    pub p05_n: Vec<f64>,
    /// Median per step, N.
    pub p50_n: Vec<f64>,
    /// 95 % quantile per step, N.
    pub p95_n: Vec<f64>,
    /// Max per step, N.
    pub max_n: Vec<f64>,
    /// The same samples as (panel stiffness scale, misalignment of track 1 = the solver's
    /// roller-1 input, rad), for the design-procedure chart.
    pub misalignment_samples: Vec<(f64, f64)>,
}

/// The whole study.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StudyResult {
    /// flapstack version.
    pub tool_version: String,
    /// Assembly name.
    pub assembly: String,
    /// Assembly description.
    pub description: String,
    /// Fingerprint (FNV-1a 64) of the assembly file text.
    pub file_fingerprint: String,
    /// Seed.
    pub seed: u64,
    /// Samples.
    pub samples: u64,
    /// Method: `monte_carlo`.
    pub method: String,
    /// Confidence level of every interval.
    pub confidence: f64,
    /// Largest acceptable jam probability, if the study sets one (`[study] jam_target`).
    pub jam_target: Option<f64>,
    /// Factor on every tolerance spread (`run --tolerance-scale`; 1: the file's tolerances).
    #[serde(default = "one")]
    pub tolerance_scale: f64,
    /// The verdict: jam against its target, worst capability, pretension, force margin, each
    /// with its words (what the terminal and the report print).
    #[serde(default)]
    pub verdict: Verdict,
    /// Model assumptions in words.
    pub assumptions: Vec<String>,
    /// Input warnings (to act on) and notes (facts about the input), each with its severity.
    pub warnings: Vec<crate::diagnostic::InputWarning>,
    /// Measures.
    pub measures: Vec<MeasureResult>,
    /// Pretension per roller.
    pub pretension: Vec<PretensionResult>,
    /// The coupled mechanism, if any.
    pub mechanism: Option<MechanismResult>,
    /// A rare-event estimate (jam or a measure beyond a limit), when asked for.
    pub rare_event: Option<RareEvent>,
    /// The samples some output has no finite value for, left out of its statistics, and why;
    /// `None` when every output has every sample.
    #[serde(default)]
    pub left_out: Option<LeftOut>,
    /// Timing (differs between runs; everything else is reproducible bit for bit).
    pub timing: Timing,
    /// Inputs drawn from measured data: the data, its fit and the drawing's zone.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub measured_inputs: Vec<MeasuredInput>,
    /// Correlated pairs (Gaussian copula): the correlation given, the rank correlation it
    /// implies and the rank correlation of the drawn values.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub correlations: Vec<crate::assembly::copula::AchievedPair>,
}

/// An input drawn from measured data.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MeasuredInput {
    /// The input's name.
    pub input: String,
    /// The drawing's zone [low, high] as deviations, in the data's unit (worst case and
    /// limits keep it).
    pub zone: [f64; 2],
    /// The data and how it is drawn.
    pub data: crate::assembly::distribution::Measured,
}

impl MeasuredInput {
    /// Every input of the assembly drawn from measured data.
    pub fn of(asm: &crate::assembly::Assembly) -> Vec<MeasuredInput> {
        asm.inputs
            .iter()
            .filter_map(|i| {
                let m = i.dist.report()?;
                let f = m.unit_si;
                let (lo, hi) = i.dist.worst_case();
                Some(MeasuredInput {
                    input: i.name.clone(),
                    zone: [lo / f, hi / f],
                    data: m.clone(),
                })
            })
            .collect()
    }

    /// The input in words, for the report's assumptions.
    pub fn sentence(&self) -> String {
        let m = &self.data;
        let u = &m.unit;
        let how = if m.model == "empirical" {
            format!(
                "resampled as measured (empirical; the mean is known to +/- {:.3} {u} at 95 %)",
                0.5 * (m.mean_interval[1] - m.mean_interval[0])
            )
        } else {
            let p: Vec<String> = m
                .params
                .iter()
                .map(|(k, v)| format!("{k} {v:.4}"))
                .collect();
            let ad = m
                .anderson_darling
                .map(|a| format!(", Anderson-Darling A^2 {a:.3}"))
                .unwrap_or_default();
            format!("drawn from a fitted {} ({}{ad})", m.model, p.join(", "))
        };
        format!(
            "Input `{}` comes from measured data ({}): n = {}, mean {:.4} {u}, sigma {:.4} {u} \
             (95 % interval {:.4} .. {:.4} {u}), {how}; its drawn zone {:.4} .. {:.4} {u} stays \
             the worst case and limits.",
            self.input,
            m.origin,
            m.n,
            m.mean,
            m.sigma,
            m.sigma_interval[0],
            m.sigma_interval[1],
            self.zone[0],
            self.zone[1]
        )
    }
}

/// Samples left out of some statistics: how many, for which outputs, and why.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LeftOut {
    /// The outputs (measures, then the coupled outputs) with samples left out: each with the
    /// samples its statistics and capability figures were computed on and those left out.
    pub outputs: Vec<LeftOutOutput>,
    /// Samples of the run's first batch examined for the reason (every one of them, drawn as
    /// the run drew them).
    pub probe_samples: u64,
    /// Of those, the samples that cannot be assembled.
    pub probe_unassembled: u64,
    /// Why they cannot be assembled: the step that failed and its error, with how many of the
    /// probe's samples failed so, most frequent first (at most five; the rest in
    /// `other_reasons`).
    pub reasons: Vec<(String, u64)>,
    /// Probe samples that failed for another reason than those listed.
    pub other_reasons: u64,
}

/// One output's samples used and left out.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LeftOutOutput {
    /// Output name.
    pub name: String,
    /// Samples with a finite value: what its statistics are computed on.
    pub n: u64,
    /// Samples without one, left out.
    pub left_out: u64,
}

fn one() -> f64 {
    1.0
}

// The verdict as a value (its rules are in `study::verdict`).

/// Process capability target: a measure with Cpk below it fails.
pub const CPK_TARGET: f64 = 1.33;

/// Pass, fail, or neither.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// The criterion holds.
    Met,
    /// The criterion does not hold.
    NotMet,
    /// The interval contains the target: more samples (or a rare-event estimate) would tell.
    Inconclusive,
    /// Nothing to judge (no target, no limits, no estimate).
    NotJudged,
}

/// What a study's outputs say, each part with its words.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// The jam probability against its target; absent without a coupled mechanism.
    pub jam: Option<JamVerdict>,
    /// The worst capability and every measure's judgement.
    pub capability: CapabilityVerdict,
    /// The roller with the largest pretension; absent without `[[pretension]]`.
    pub pretension: Option<PretensionVerdict>,
    /// The max actuator force against its limit; absent without a coupled mechanism.
    pub force: Option<ForceVerdict>,
}

/// Where a jam interval comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JamBasis {
    /// The Monte Carlo count with its Clopper-Pearson interval.
    MonteCarlo,
    /// A converged rare-event estimate of the jam with its interval.
    RareEvent,
}

/// The jam probability against `[study] jam_target`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JamVerdict {
    /// Met, not met, inconclusive, or not judged (no target or no estimate).
    pub status: Status,
    /// The estimate the status is judged on.
    pub basis: JamBasis,
    /// The probability and its interval (low, high) at the study's confidence; absent when no
    /// sample solved.
    pub probability: Option<(f64, f64, f64)>,
    /// The target, if the study sets one.
    pub target: Option<f64>,
    /// The verdict in words.
    pub words: String,
}

/// How one measure fares against its limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Judgement {
    /// No specification limit: not judged.
    NoLimits,
    /// The interference measure of a designed-in pretension: judged by its clearance band.
    DesignedIn,
    /// Cpk at or above the target.
    Capable,
    /// Cpk below the target.
    BelowTarget,
    /// Zero sigma (no Cpk), every sample within the limits.
    ConstantWithin,
    /// Zero sigma (no Cpk), samples outside the limits.
    ConstantOutside,
    /// Limits but no finite sample.
    NoSamples,
}

impl Judgement {
    /// Whether the measure fails the capability target.
    pub fn fails(self) -> bool {
        matches!(self, Judgement::BelowTarget | Judgement::ConstantOutside)
    }

    /// Whether the measure is judged at all.
    pub fn judged(self) -> bool {
        !matches!(
            self,
            Judgement::NoLimits | Judgement::DesignedIn | Judgement::NoSamples
        )
    }
}

/// The worst capability.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CapabilityVerdict {
    /// Met (every judged measure capable), not met, or not judged (no measure judged).
    pub status: Status,
    /// The Cpk target.
    pub target: f64,
    /// The worst judged measure (index into `measures`).
    pub worst: Option<usize>,
    /// Its Cpk and interval (low, high), when it has one.
    pub worst_cpk: Option<(f64, f64, f64)>,
    /// Every measure's judgement, in measure order.
    pub measures: Vec<Judgement>,
    /// Names of the failing measures, in measure order.
    pub failing: Vec<String>,
    /// How many measures are judged.
    pub judged: usize,
    /// The verdict in words.
    pub words: String,
}

impl Default for CapabilityVerdict {
    fn default() -> Self {
        CapabilityVerdict {
            status: Status::NotJudged,
            target: CPK_TARGET,
            worst: None,
            worst_cpk: None,
            measures: Vec::new(),
            failing: Vec::new(),
            judged: 0,
            words: String::new(),
        }
    }
}

/// The roller with the largest pretension.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PretensionVerdict {
    /// Index into `pretension`.
    pub roller: usize,
    /// Its pretension, m (> 0 an interference).
    pub pretension_m: f64,
    /// Its systematic part, m.
    pub systematic_m: f64,
    /// Whether the interference is designed in (systematic part > 0).
    pub designed_in: bool,
    /// Designed in: its clearance band's judgement; otherwise its interference's (against 0).
    pub status: Status,
    /// The verdict in words.
    pub words: String,
}

/// The max actuator force over the stroke against the actuator limit (with limits of their
/// own: the actuator with the smallest margin to its own limit).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ForceVerdict {
    /// Actuator limit, N (that actuator's own limit when they differ).
    pub limit_n: f64,
    /// 99.865 % quantile of the max actuator force (of that actuator's), N.
    pub q99865_n: f64,
    /// Margin to the limit at that quantile (limit - quantile), N; negative beyond it.
    pub margin_n: f64,
    /// The source with the largest share of the force's HLM variance, with that share.
    pub driver: Option<(String, f64)>,
    /// The verdict in words.
    pub words: String,
}

// A rare-event estimate as a value (the estimation is in `study::rare`).

/// The event to estimate: output `output` beyond `lower` / `upper` (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventSpec {
    /// Output index in the study's outputs (`Study::outputs`).
    pub output: usize,
    /// The event includes output < lower.
    pub lower: Option<f64>,
    /// The event includes output > upper.
    pub upper: Option<f64>,
}

impl EventSpec {
    /// The side(s) this event covers (`None` when it has no limit).
    pub fn side(&self) -> Option<EventSide> {
        match (self.lower, self.upper) {
            (Some(_), Some(_)) => Some(EventSide::Outside),
            (Some(_), None) => Some(EventSide::Below),
            (None, Some(_)) => Some(EventSide::Above),
            (None, None) => None,
        }
    }
}

/// The name of the utilisation output (actuators with limits of their own).
pub const UTILISATION_OUTPUT: &str = "max_actuator_utilisation";

crate::choices::choices! {
    /// A rare-event method, named as `--method` spells it.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum RareMethod {
        /// A pilot subset simulation, FORM design points from its failing samples, then
        /// importance sampling around them.
        ImportanceSampling = "is",
        /// Subset simulation (Au & Beck), with FORM and importance sampling as its cross-check.
        SubsetSimulation = "subset",
    }
}

impl RareMethod {
    /// The method in words.
    pub fn label(self) -> &'static str {
        match self {
            RareMethod::ImportanceSampling => "FORM + importance sampling",
            RareMethod::SubsetSimulation => "subset simulation",
        }
    }

    /// The `--method` choices: `mc` (the Monte Carlo alone), then every rare-event method.
    pub fn cli_choices() -> Vec<&'static str> {
        std::iter::once(MONTE_CARLO_ONLY)
            .chain(RareMethod::NAMES.iter().copied())
            .collect()
    }
}

/// The `--method` spelling of the Monte Carlo alone (no rare-event estimate).
pub const MONTE_CARLO_ONLY: &str = "mc";

/// Which side(s) of the specification the event is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventSide {
    /// Output above its upper limit.
    Above,
    /// Output below its lower limit.
    Below,
    /// Output outside [lower, upper]: both sides.
    Outside,
}

/// One input's part of a design point's direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputDirection {
    /// Input name (a tolerance or variation source).
    pub input: String,
    /// Component of the unit direction α (towards failure); α² is the input's share of
    /// the FORM variance at this design point.
    pub alpha: f64,
    /// Design-point coordinate in standard-normal units (sigmas of the input).
    pub u: f64,
}

/// A design point in the named inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NamedDesignPoint {
    /// Reliability index |u*|.
    pub beta: f64,
    /// FORM probability Φ(-beta) of this failure mode alone.
    pub form_probability: f64,
    /// Share of the estimated probability carried by this mode (from the importance samples).
    pub probability_share: Option<f64>,
    /// The inputs with α² >= 1e-3, largest |α| first.
    pub direction: Vec<InputDirection>,
}

/// A rare-event estimate of the study model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RareEvent {
    /// Output name (a measure, or `max_actuator_force` for the jam).
    pub output: String,
    /// Which side(s) of the limits the event is.
    pub side: EventSide,
    /// Lower limit (SI) when the event includes output < lower.
    pub lower: Option<f64>,
    /// Upper limit (SI) when the event includes output > upper.
    pub upper: Option<f64>,
    /// Method.
    pub method: RareMethod,
    /// Design points found, most probable first, in the named inputs.
    pub design_points: Vec<NamedDesignPoint>,
    /// The estimate with its CoV, interval, cross-checks and raw design points.
    pub result: RareEventResult,
}

impl RareEvent {
    /// The sentence an estimate below [`crate::rare::TAIL_FLOOR`] carries, with the reliability
    /// index of its most probable design point (`None` above the floor).
    pub fn tail_note(&self) -> Option<String> {
        let beta = self.design_points.iter().map(|p| p.beta).reduce(f64::min);
        crate::rare::tail_note(self.result.probability, beta)
    }
}
