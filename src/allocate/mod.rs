//! Tolerance allocation: the least-cost tolerance values within their ranges that meet every
//! target of the file (a Cpk on each measure and stack with limits, the jam probability).
//!
//! Each allocated tolerance's inputs are rescaled about their means (same shape and sigma
//! level), so its inputs' sigmas are proportional to its value t. The targets are written as
//! limits on a linearised sigma: a Cpk target c on a measure with mean mu allows
//! sigma <= min(USL - mu, mu - LSL) / (3 c), the jam target P allows a max-actuator-force
//! sigma <= (limit - F_nominal) / z with z = Phi^-1(1 - P). The linearised sigmas come from
//! the model's sensitivities (the HLM runs of `study::contrib`: exact for a linear chain,
//! secants through the 3-D model and through the force solver otherwise), so every target is
//! sum_i g_i t_i^2 + fixed <= S^2, a separable convex program ([`program::solve`]). The
//! result is verified by a full study at the allocated values (the jam probability through
//! the rare-event estimators when it is far below 10 / samples); a target the study finds
//! missed has its allowed sigma corrected by the ratio it missed by and the program is solved
//! again, a few times at most. Pure: no printing, no files; the same (file, seed, samples)
//! give the same allocation on any thread count.

pub mod cost;
pub mod program;

use std::ops::Range;

use crate::assembly::Assembly;
use crate::montecarlo::{self, NoObserver, RunSummary};
use crate::study::Coupling;
use crate::study::contrib::stacks;
use crate::study::rare::{self, RareMethod, RareSettings};
use crate::study::run::{Study, StudyError, force_contributions};
use cost::CostModel;
use program::Limit;

/// One text edit of the file that writes an allocated value: the token at `span` becomes
/// `scale * t + offset` (SI) written in `unit`.
#[derive(Debug, Clone, PartialEq)]
pub struct Edit {
    /// Byte range of the value token in [`Spec::text`].
    pub span: Range<usize>,
    /// Factor on the allocated value t (SI).
    pub scale: f64,
    /// Offset, SI.
    pub offset: f64,
    /// Unit written (after the number in a string, or implied by a plain number).
    pub unit: String,
    /// Factor from SI to `unit`.
    pub factor: f64,
    /// The token is a string `"X unit"` (else a plain number in `unit`).
    pub quoted: bool,
}

/// One allocatable tolerance, variation or stack contributor.
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    /// Its name as the file writes it: `part.feature.kind`, the variation's name,
    /// `STACK.CONTRIBUTOR`.
    pub name: String,
    /// The source name of its inputs in the assembly.
    pub source: String,
    /// Half-width of its inputs per unit of the value (SI).
    pub h_per_t: f64,
    /// Report unit of the value (the cost model's t is in it).
    pub unit: String,
    /// Factor from SI to `unit`.
    pub unit_factor: f64,
    /// Smallest value, SI.
    pub min: f64,
    /// Largest value, SI.
    pub max: f64,
    /// The value in the file, SI.
    pub file_value: f64,
    /// Cost of the value (t in `unit`).
    pub cost: CostModel,
    /// How the value is written back.
    pub edits: Vec<Edit>,
    /// Line of its `allocate` key in the file.
    pub line: usize,
}

/// What the file asks of `flapstack allocate`.
#[derive(Debug, Clone, PartialEq)]
pub struct Spec {
    /// The allocatable values, in file order.
    pub items: Vec<Item>,
    /// The Cpk target of each measure (by index), `None` for a measure without limits (a
    /// pretension's interference measure has one: below 0, no roller larger than its gap).
    pub cpk: Vec<Option<f64>>,
    /// The TOML text the edits' spans index (the file, or the TOML of a JSON file).
    pub text: String,
    /// The file names the text gives relative to its folder (stiffness files, the no-tooling
    /// variant): each token's span and the name, for a copy written elsewhere.
    pub paths: Vec<(Range<usize>, String)>,
    /// The span of the `[assembly] name` token and the name: the allocated file is named
    /// apart ([`allocated_name`]), so its studies have a report folder of their own.
    pub name: (Range<usize>, String),
}

/// The `[assembly] name` of the allocated file of the assembly `name`: `<name>_allocated`.
pub fn allocated_name(name: &str) -> String {
    format!("{name}_allocated")
}

/// Settings of an allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Monte Carlo samples of every verification study.
    pub samples: u64,
    /// Seed of every study (common random numbers between the iterations).
    pub seed: u64,
    /// Confidence level of the intervals.
    pub confidence: f64,
    /// Largest acceptable jam probability, if any.
    pub jam_target: Option<f64>,
    /// Rare-event method for a jam probability far below 10 / samples.
    pub rare: RareMethod,
    /// Verification studies after the first allocation, at most.
    pub max_corrections: usize,
}

/// Why the allocation could not run.
#[derive(Debug, thiserror::Error)]
pub enum AllocError {
    /// Nothing in the file carries `allocate`.
    #[error(
        "no tolerance, variation or stack contributor carries `allocate = {{ min, max, cost }}`: nothing to allocate"
    )]
    NothingToAllocate,
    /// No target to meet.
    #[error(
        "no target to meet: give measures or stacks limits (lsl/usl, with [study] cpk_target, default 1.33) or [study] jam_target with a coupled mechanism"
    )]
    NoTargets,
    /// An allocatable value with no inputs in the model.
    #[error(
        "`{0}` has no random inputs in the model (a zero tolerance, or one a drilling supersedes): it cannot be allocated"
    )]
    NoInputs(String),
    /// A study failed.
    #[error(transparent)]
    Study(#[from] StudyError),
    /// The rare-event estimate failed.
    #[error("rare-event estimate of P(jam): {0}")]
    Rare(String),
    /// The jam target of a mechanism whose actuators have limits of their own.
    #[error(
        "[study] jam_target: the actuators have limits of their own ({0}); allocation bounds the largest actuator force against one common limit. Give `actuator_limit` one value to allocate against it, or allocate for the capability targets and judge the jam with `flapstack run`"
    )]
    OwnLimits(String),
    /// A rescaled distribution refused.
    #[error("`{0}`: {1}")]
    Dist(String, String),
}

/// One allocated value, before and after.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AllocatedValue {
    /// Name as the file writes it (`STACK.CONTRIBUTOR` for a stack contributor).
    pub name: String,
    /// Report unit of the value and of the cost model's t.
    pub unit: String,
    /// Factor from SI to `unit`.
    pub unit_factor: f64,
    /// Cost model.
    pub cost_model: String,
    /// Range, SI.
    pub min_si: f64,
    /// Range, SI.
    pub max_si: f64,
    /// The file's value, SI.
    pub from_si: f64,
    /// The allocated value, SI.
    pub to_si: f64,
    /// Cost of the file's value.
    pub cost_from: f64,
    /// Cost of the allocated value.
    pub cost_to: f64,
    /// `min` or `max` when the allocated value sits on that bound.
    pub at_bound: Option<String>,
}

/// One target, before and after.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TargetResult {
    /// The measure or stack the Cpk target is on, or `jam`.
    pub name: String,
    /// `cpk` (at least `target`) or `jam_probability` (at most `target`).
    pub kind: String,
    /// The target.
    pub target: f64,
    /// At the file's values (the first study).
    pub before: Option<f64>,
    /// At the allocated values (the last verification study).
    pub achieved: Option<f64>,
    /// Confidence interval of `achieved`.
    pub ci_low: Option<f64>,
    /// Confidence interval of `achieved`.
    pub ci_high: Option<f64>,
    /// Met at the allocated values (the estimate on the right side of the target).
    pub met: bool,
    /// Binding: the allocation is held by this target (a positive price).
    pub binding: bool,
    /// False when no values within the ranges meet it (`reason` says why).
    pub feasible: bool,
    /// Cost saved per unit of relaxation: per unit of Cpk, per decade of P(jam).
    pub price: f64,
    /// What the price is per.
    pub price_unit: String,
    /// How the achieved value was estimated (`monte_carlo`, `importance_sampling`, ...).
    pub estimator: String,
    /// Why the target cannot be met, when it cannot.
    pub reason: Option<String>,
}

/// The allocation.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Allocation {
    /// Assembly name.
    pub assembly: String,
    /// Samples of every study.
    pub samples: u64,
    /// Seed of every study.
    pub seed: u64,
    /// Confidence level of the intervals.
    pub confidence: f64,
    /// Every allocated value, in file order.
    pub tolerances: Vec<AllocatedValue>,
    /// Total cost of the file's values.
    pub total_cost_from: f64,
    /// Total cost of the allocated values.
    pub total_cost_to: f64,
    /// Every target.
    pub targets: Vec<TargetResult>,
    /// Verification studies run after the first allocation (corrections of nonlinear
    /// targets).
    pub corrections: usize,
    /// Every feasible target met.
    pub all_met: bool,
    /// Some target no values within the ranges can meet.
    pub infeasible: bool,
    /// How it was done, in words.
    pub method: Vec<String>,
}

/// A target as the program sees it.
#[derive(Debug, Clone)]
enum Target {
    Cpk { measure: usize, target: f64 },
    Jam { target: f64 },
}

/// The assembly with each item's inputs at half-width `h_per_t * t[i]`.
pub fn assembly_at(asm: &Assembly, items: &[Item], t: &[f64]) -> Result<Assembly, AllocError> {
    let mut a = asm.clone();
    for (it, &v) in items.iter().zip(t) {
        for input in a.inputs.iter_mut().filter(|i| i.source == it.source) {
            input.dist = input
                .dist
                .with_half_width(it.h_per_t * v)
                .map_err(|e| AllocError::Dist(it.name.clone(), e.to_string()))?;
        }
    }
    a.sync_tolerance_limits();
    Ok(a)
}

/// Phi^-1(p) for p in (0, 1), by bisection of the normal CDF.
fn normal_quantile(p: f64) -> f64 {
    let (mut lo, mut hi) = (-40.0f64, 40.0f64);
    for _ in 0..200 {
        let m = 0.5 * (lo + hi);
        if crate::rare::normal_cdf(m) < p {
            lo = m
        } else {
            hi = m
        }
    }
    0.5 * (lo + hi)
}

/// What a verification study says about the targets.
struct Verified {
    /// Per target: (estimate, ci low, ci high, estimator).
    values: Vec<Option<(f64, f64, f64, String)>>,
    /// Per measure: the sample mean and within sigma.
    means: Vec<f64>,
    sigmas: Vec<f64>,
}

/// Round `x` (in a report unit) down to 4 significant digits, kept within `[lo, hi]`.
fn round_down(x: f64, lo: f64, hi: f64) -> f64 {
    if x >= hi {
        return hi;
    }
    if x <= 0.0 {
        return lo;
    }
    let e = x.log10().floor() as i32 - 3;
    let q = 10f64.powi(e);
    let r = (x / q * (1.0 + 1e-12)).floor() * q;
    r.clamp(lo, hi)
}

/// Allocate the tolerances of `spec` against its Cpk targets and the jam target.
pub fn allocate(
    name: &str,
    asm: &Assembly,
    coupling: Option<&Coupling>,
    spec: &Spec,
    s: &Settings,
) -> Result<Allocation, AllocError> {
    if spec.items.is_empty() {
        return Err(AllocError::NothingToAllocate);
    }
    for it in &spec.items {
        if !asm.inputs.iter().any(|i| i.source == it.source) {
            return Err(AllocError::NoInputs(it.name.clone()));
        }
    }
    let mut targets: Vec<Target> = spec
        .cpk
        .iter()
        .enumerate()
        .filter_map(|(m, c)| c.map(|target| Target::Cpk { measure: m, target }))
        .collect();
    if let (Some(c), Some(p)) = (coupling, s.jam_target) {
        if c.limits.differ() {
            return Err(AllocError::OwnLimits(c.limits.words()));
        }
        targets.push(Target::Jam { target: p });
    }
    if targets.is_empty() {
        return Err(AllocError::NoTargets);
    }
    let items = &spec.items;
    let n = items.len();
    // Display units: the program's variables are the values in each item's report unit.
    let lo: Vec<f64> = items.iter().map(|i| i.min * i.unit_factor).collect();
    let hi: Vec<f64> = items.iter().map(|i| i.max * i.unit_factor).collect();
    let costs: Vec<CostModel> = items.iter().map(|i| i.cost.clone()).collect();
    let file_x: Vec<f64> = items.iter().map(|i| i.file_value * i.unit_factor).collect();
    let to_si = |x: &[f64]| -> Vec<f64> {
        x.iter()
            .zip(items)
            .map(|(x, i)| x / i.unit_factor)
            .collect()
    };

    let before = verify(asm, coupling, &targets, s)?;
    let mut method = vec![
        "each allocated value rescales its inputs about their means (same shape and sigma level)"
            .to_string(),
        format!(
            "targets as limits on linearised sigmas from the HLM sensitivities at the current \
             values; least cost by the Lagrange dual of the separable program; every allocation \
             verified by a study of {} samples, seed {}",
            s.samples, s.seed
        ),
        "allocated values rounded down to 4 significant digits in their units, within their ranges"
            .to_string(),
    ];
    // Per target: a factor on the linearised sigma (the study's sigma over the linear one).
    let mut corr: Vec<f64> = vec![1.0; targets.len()];
    let mut means: Vec<f64> = before.means.clone();
    let mut x = file_x.clone();
    let mut sol_lambda = vec![0.0; targets.len()];
    let mut infeasible: Vec<Option<String>> = vec![None; targets.len()];
    let mut last = None;
    let mut corrections = 0;
    let mut rhs_used = vec![0.0; targets.len()];
    for round in 0..=s.max_corrections {
        let a = assembly_at(asm, items, &to_si(&x))?;
        // Sensitivities at the current values: per target, per source, the linear sigma.
        let (lin, sources) = linear_sigmas(&a, coupling, &targets)?;
        if round == 0 {
            // Start from the file's study: what the linearisation misses of the sample sigma.
            for (k, t) in targets.iter().enumerate() {
                if let Target::Cpk { measure, .. } = t {
                    let sl = total(&lin[k]);
                    if sl > 0.0 && before.sigmas[*measure] > 0.0 {
                        corr[k] = before.sigmas[*measure] / sl;
                    }
                }
            }
        }
        let mut limits = Vec::new();
        let mut limit_of = Vec::new();
        for (k, t) in targets.iter().enumerate() {
            let allowed = match t {
                Target::Cpk { measure, target } => {
                    let m = &a.measures[*measure];
                    let mu = means[*measure];
                    // A pretension's interference is held below 0 (no roller larger than
                    // its gap), as the study counts it.
                    let fit = a
                        .pretension
                        .iter()
                        .any(|p| p.interference_measure == *measure);
                    let limits = if fit {
                        (None, Some(0.0))
                    } else {
                        (m.lsl, m.usl)
                    };
                    let margin = match limits {
                        (Some(l), Some(u)) => (u - mu).min(mu - l),
                        (Some(l), None) => mu - l,
                        (None, Some(u)) => u - mu,
                        (None, None) => f64::INFINITY,
                    };
                    if margin <= 0.0 {
                        infeasible[k] = Some(format!(
                            "the mean of `{}` is {:.6} {}, on or outside its limits: the \
                             systematic part (nominals, mean shifts, a systematic deformation \
                             such as an assembly-state twist) that no tolerance removes",
                            m.name,
                            mu * m.unit_factor,
                            m.unit
                        ));
                        continue;
                    }
                    // Aim 0.1 % above the target so the study's estimate lands on its side.
                    margin / (3.0 * target * 1.001)
                }
                Target::Jam { target } => {
                    let c = coupling.expect("a jam target has a coupling");
                    let nominal = lin_nominal_force(&a, c)?;
                    let margin = c.limit_n() - nominal;
                    if margin <= 0.0 {
                        infeasible[k] = Some(format!(
                            "the max actuator force with every input at its mean is {:.1} N, at \
                             or above the limit {:.1} N: it comes from systematic values (the \
                             nominals, a systematic deformation such as the jack twist) that no \
                             tolerance removes",
                            nominal,
                            c.limit_n()
                        ));
                        continue;
                    }
                    margin / normal_quantile(1.0 - target * 0.999)
                }
            };
            // sigma^2 = corr^2 (sum_i g_i x_i^2 + fixed).
            let cf = corr[k] * corr[k];
            let mut g = vec![0.0; n];
            let mut fixed = 0.0;
            for (src, sig) in sources.iter().zip(&lin[k]) {
                match items.iter().position(|i| &i.source == src) {
                    Some(i) if x[i] > 0.0 => g[i] += cf * (sig / x[i]) * (sig / x[i]),
                    _ => fixed += cf * sig * sig,
                }
            }
            let rhs = allowed * allowed - fixed;
            let at_min: f64 = (0..n).map(|i| g[i] * lo[i] * lo[i]).sum();
            if rhs < at_min {
                let name = match t {
                    Target::Cpk { measure, .. } => {
                        format!("the Cpk of `{}`", a.measures[*measure].name)
                    }
                    Target::Jam { .. } => "P(jam)".to_string(),
                };
                infeasible[k] = Some(if rhs <= 0.0 {
                    format!(
                        "{name}: the sources without `allocate` alone give a sigma of {:.4e} \
                         (SI) against the {:.4e} the target allows; no allocated tolerance can \
                         remove it",
                        fixed.sqrt(),
                        allowed
                    )
                } else {
                    format!(
                        "{name}: with every allocated tolerance at its minimum the linearised \
                         sigma is {:.4e} (SI) against the {:.4e} the target allows; widen the \
                         ranges (smaller minimums) or relax the target",
                        (at_min + fixed).sqrt(),
                        allowed
                    )
                });
                continue;
            }
            rhs_used[k] = allowed * allowed;
            limits.push(Limit { g, rhs });
            limit_of.push(k);
        }
        let sol = program::solve(&costs, &lo, &hi, &limits)
            .map_err(|e| AllocError::Dist("allocation".into(), format!("{e:?}")))?;
        sol_lambda.iter_mut().for_each(|l| *l = 0.0);
        for (j, &k) in limit_of.iter().enumerate() {
            sol_lambda[k] = sol.lambda[j];
        }
        x = (0..n).map(|i| round_down(sol.x[i], lo[i], hi[i])).collect();
        let a = assembly_at(asm, items, &to_si(&x))?;
        let v = verify(&a, coupling, &targets, s)?;
        // Missed targets: correct their allowed sigma by the ratio they missed by.
        let mut missed = false;
        for (k, t) in targets.iter().enumerate() {
            if infeasible[k].is_some() {
                continue;
            }
            let Some((est, ..)) = &v.values[k] else {
                continue;
            };
            match t {
                Target::Cpk { target, .. } => {
                    if est < target {
                        missed = true;
                        corr[k] *= target / est.max(1e-9);
                    }
                }
                Target::Jam { target } => {
                    if est > target {
                        missed = true;
                        let zt = normal_quantile(1.0 - target);
                        let za = normal_quantile(1.0 - est.min(0.999_999));
                        corr[k] *= if za > 0.0 { zt / za } else { 2.0 };
                    }
                }
            }
        }
        means = v.means.clone();
        last = Some(v);
        if !missed || round == s.max_corrections {
            break;
        }
        corrections += 1;
    }
    let v = last.expect("one verification at least");
    let tol: Vec<AllocatedValue> = items
        .iter()
        .enumerate()
        .map(|(i, it)| AllocatedValue {
            name: it.name.clone(),
            unit: it.unit.clone(),
            unit_factor: it.unit_factor,
            cost_model: it.cost.name().to_string(),
            min_si: it.min,
            max_si: it.max,
            from_si: it.file_value,
            to_si: x[i] / it.unit_factor,
            cost_from: it.cost.cost(file_x[i]),
            cost_to: it.cost.cost(x[i]),
            at_bound: if x[i] <= lo[i] {
                Some("min".into())
            } else if x[i] >= hi[i] {
                Some("max".into())
            } else {
                None
            },
        })
        .collect();
    let total_cost_from = tol.iter().map(|t| t.cost_from).sum();
    let total_cost_to = tol.iter().map(|t| t.cost_to).sum();
    let results: Vec<TargetResult> = targets
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let (kind, target) = match t {
                Target::Cpk { target, .. } => ("cpk", *target),
                Target::Jam { target } => ("jam_probability", *target),
            };
            let after = &v.values[k];
            let met = after.as_ref().is_some_and(|(e, ..)| match t {
                Target::Cpk { .. } => *e >= target,
                Target::Jam { .. } => *e <= target,
            });
            // d cost / d (S^2) times d (S^2) / d (relaxation).
            let lam = sol_lambda[k];
            let s2 = rhs_used[k];
            let (price, price_unit) = match t {
                // S = margin / (3 c): d S^2 / d c = -2 S^2 / c.
                Target::Cpk { target, .. } => (lam * 2.0 * s2 / target, "per unit of Cpk"),
                // S = margin / z, z = Phi^-1(1 - P): d S^2 / d log10 P = 2 S^2 / z * P ln 10 /
                // phi(z).
                Target::Jam { target } => {
                    let z = normal_quantile(1.0 - target);
                    let phi = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
                    (
                        lam * 2.0 * s2 / z * target * std::f64::consts::LN_10 / phi,
                        "per decade of P(jam)",
                    )
                }
            };
            TargetResult {
                name: target_name(asm, t),
                kind: kind.into(),
                target,
                before: before.values[k].as_ref().map(|e| e.0),
                achieved: after.as_ref().map(|e| e.0),
                ci_low: after.as_ref().map(|e| e.1),
                ci_high: after.as_ref().map(|e| e.2),
                met,
                binding: lam > 0.0,
                feasible: infeasible[k].is_none(),
                price: if lam > 0.0 { price } else { 0.0 },
                price_unit: price_unit.into(),
                estimator: after
                    .as_ref()
                    .map(|e| e.3.clone())
                    .unwrap_or_else(|| "none".into()),
                reason: infeasible[k].clone(),
            }
        })
        .collect();
    if targets.iter().any(|t| matches!(t, Target::Jam { .. })) {
        method.push(
            "jam target: the max actuator force's sigma from HLM runs through the force solver; \
             P(jam) from the Monte Carlo, or from the rare-event estimator when the target is \
             below 10 / samples or the study saw fewer than 10 jams"
                .into(),
        );
    }
    let infeasible = results.iter().any(|r| !r.feasible);
    Ok(Allocation {
        assembly: name.to_string(),
        samples: s.samples,
        seed: s.seed,
        confidence: s.confidence,
        all_met: results.iter().filter(|r| r.feasible).all(|r| r.met),
        infeasible,
        tolerances: tol,
        total_cost_from,
        total_cost_to,
        targets: results,
        corrections,
        method,
    })
}

fn total(sig: &[f64]) -> f64 {
    sig.iter().map(|s| s * s).sum::<f64>().sqrt()
}

fn target_name(asm: &Assembly, t: &Target) -> String {
    match t {
        Target::Cpk { measure, .. } => asm.measures[*measure].name.clone(),
        Target::Jam { .. } => "jam".to_string(),
    }
}

/// The max actuator force with every input at its mean, N.
fn lin_nominal_force(a: &Assembly, c: &Coupling) -> Result<f64, AllocError> {
    let study = Study::new(a, Some(c))?;
    Ok(force_contributions(&study)
        .map(|f| f.nominal_n)
        .unwrap_or(0.0))
}

/// Per target, the linearised sigma contribution of each source (in the order of the returned
/// source names).
#[allow(clippy::type_complexity)]
fn linear_sigmas(
    a: &Assembly,
    coupling: Option<&Coupling>,
    targets: &[Target],
) -> Result<(Vec<Vec<f64>>, Vec<String>), AllocError> {
    let m = a.measures.len();
    let st = stacks(a, m, |values, out| {
        let mut s = a.scratch();
        s.values.copy_from_slice(values);
        if a.evaluate(&mut s, out).is_err() {
            out.iter_mut().for_each(|o| *o = f64::NAN);
        }
    });
    let names: Vec<String> = st.sources.iter().map(|s| s.source.clone()).collect();
    let force = match (
        coupling,
        targets.iter().any(|t| matches!(t, Target::Jam { .. })),
    ) {
        (Some(c), true) => {
            let study = Study::new(a, Some(c))?;
            force_contributions(&study)
        }
        _ => None,
    };
    let lin = targets
        .iter()
        .map(|t| match t {
            Target::Cpk { measure, .. } => st
                .sources
                .iter()
                .map(|s| {
                    let v = s.sigma[*measure];
                    if v.is_finite() { v } else { 0.0 }
                })
                .collect(),
            Target::Jam { .. } => names
                .iter()
                .map(|n| {
                    force
                        .as_ref()
                        .and_then(|f| f.contributors.iter().find(|c| &c.source == n))
                        .map(|c| c.sigma)
                        .filter(|s| s.is_finite())
                        .unwrap_or(0.0)
                })
                .collect(),
        })
        .collect();
    Ok((lin, names))
}

/// The study of `a`: each target's estimate with its interval.
fn verify(
    a: &Assembly,
    coupling: Option<&Coupling>,
    targets: &[Target],
    s: &Settings,
) -> Result<Verified, AllocError> {
    let jam = targets.iter().any(|t| matches!(t, Target::Jam { .. }));
    let study = Study::new(a, if jam { coupling } else { None })?;
    let partial = study.run(s.samples, s.seed, None, None, &NoObserver)?;
    let sum: RunSummary =
        montecarlo::summarize(&partial, s.confidence).map_err(StudyError::from)?;
    let m = a.measures.len();
    let means = (0..m).map(|k| sum.outputs[k].capability.mean).collect();
    let sigmas = (0..m)
        .map(|k| {
            let c = &sum.outputs[k].capability;
            c.sigma_within.unwrap_or(c.sigma_overall)
        })
        .collect();
    let mut values = Vec::with_capacity(targets.len());
    for t in targets {
        values.push(match t {
            Target::Cpk { measure, .. } => sum.outputs[*measure]
                .capability
                .cpk
                .map(|e| (e.value, e.lower, e.upper, "monte_carlo".to_string())),
            Target::Jam { target } => {
                let c = coupling.expect("a jam target has a coupling");
                let ev = sum.event.as_ref();
                let events = ev.map_or(0, |e| e.events);
                let trials = ev.map_or(0, |e| e.trials);
                let far = *target < 10.0 / s.samples as f64 || events < 10;
                if far {
                    let event = c.jam_event(m);
                    let settings = RareSettings {
                        method: s.rare,
                        seed: s.seed,
                        confidence: s.confidence,
                    };
                    let mut r = rare::estimate(&study, event, settings)
                        .map_err(|e| AllocError::Rare(e.to_string()))?;
                    let (lo, hi) = crate::stats::clopper_pearson(events, trials, s.confidence);
                    rare::cross_check_monte_carlo(&mut r, events, trials, (lo, hi));
                    let name = match s.rare {
                        RareMethod::ImportanceSampling => "importance_sampling",
                        RareMethod::SubsetSimulation => "subset_simulation",
                    };
                    Some((
                        r.result.probability,
                        r.result.ci_low,
                        r.result.ci_high,
                        name.to_string(),
                    ))
                } else {
                    ev.and_then(|e| e.probability)
                        .map(|p| (p.value, p.lower, p.upper, "monte_carlo".to_string()))
                }
            }
        });
    }
    Ok(Verified {
        values,
        means,
        sigmas,
    })
}
