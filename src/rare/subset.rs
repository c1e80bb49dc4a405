//! Subset simulation (Au & Beck 2001): the rare-event estimator that needs no
//! design point, so it copes with non-smooth margins (max over stroke steps,
//! contact switching) and with several disjoint failure regions.
//!
//! P(F) is written as a product of conditional probabilities of nested events
//! F_j = {g(u) <= b_j}, b_1 > b_2 > ... > b_m = 0. Level 0 draws N independent
//! standard-normal samples; threshold b_{j+1} is the p0-quantile of the level's
//! margins (midpoint of the ⌊p0 N⌋-th and next order statistic), and the samples
//! with g <= b_{j+1} seed Markov chains that fill level j+1 with N samples
//! distributed as φ(u | F_{j+1}). When the quantile is <= 0 the last level's
//! fraction of failing samples closes the product.
//!
//! Two chain samplers ([`McmcSampler`]): Au & Beck's component-wise modified
//! Metropolis, and the adaptive conditional sampling (aCS) of Papaioannou, Betz,
//! Zwirglmaier & Straub (2015), the default. Measured over 40 seeds, aCS gives the
//! smaller spread and a reported CoV that matches it, also for two disjoint lobes
//! (beta - |u_0|) and for the chi-square sphere, where modified Metropolis chains
//! rarely cross between regions and its reported CoV came out 1.6 to 2 times too small.
//!
//! Thresholds from a pilot (the default, `pilot_samples_per_level` > 0): a run whose
//! thresholds are the quantiles of its own samples overestimates: its levels are positively
//! correlated (a level whose samples happen to sit deep in the failure region seeds the next
//! level deep), and its chain lengths N/hits and thresholds depend on the level's samples.
//! Measured over 400 seeds at P = 6.4e-10 (four modes, 1000 per level): +7 to +12 %, three
//! standard errors. So an adaptive pilot run (its own random streams) fixes the thresholds
//! and the aCS scales, and an independent final run keeps them, with floor(p0 N) chains of
//! fixed lengths whose seeds are drawn from the samples below the threshold, each chain's
//! seed uniform over them ([`resample_seeds`]). The expected hit fraction of a level given
//! the one before is then that level's empirical measure pushed through one fixed kernel, a
//! Feynman-Kac particle system, whose product of level fractions is unbiased for any N (Del
//! Moral 2004, Thm 7.4.2; Cérou, Del Moral, Furon & Guyader 2012). Measured over 2000 seeds
//! at 1.3e-5, 1.5e-7 and 6.4e-10: +0.6, +0.9 and +1.9 %, each within 1.1 standard errors.
//! Without a pilot the run is Au & Beck's adaptive one (it stays the importance-sampling
//! pilot: there only its failing samples matter).
//!
//! Ties (a plateau of the margin) are handled by keeping every sample with
//! g <= b as a seed and using the actual fraction as the level probability; chain
//! lengths are then N/seeds, rounded so they add up to N.
//!
//! CoV: Au & Beck's formula per level, δ_j² = (1 - P_j)/(N P_j)·(1 + γ_j). Their
//! γ_j = 2 Σ_k (1 - k/N_s) ρ_j(k) sums the lag-k correlations of the next-level
//! indicator along each chain, i.e. it is the variance of the chains' indicator sums
//! about N_s P_j, chains taken independent. Chains grown from seeds of the same chain
//! of the level before are not independent (their seeds are consecutive states of one
//! chain, often the same state), so here the sums are taken over *families* of
//! chains with a common parent: 1 + γ_j = N Var(P̂_j)/(P_j(1 - P_j)) with Var(P̂_j) the
//! between-family variance (with one chain per family this is Au & Beck's γ);
//! γ_0 = 0 (independent samples), γ clipped at 0 from below. Au & Beck's total
//! δ² = Σ δ_j² treats the levels as uncorrelated, which leaves the stated CoV too small
//! (a level's seeds descend from the previous level's samples). The levels' correlation
//! runs through common ancestry: every sample descends from one level-0 sample (its
//! lineage); ln P̂ ≈ Σ_j (P̂_j - P_j)/P_j is a sum over lineages g of
//! T_g = Σ_j T_gj, T_gj = Σ_{i in g, level j} (1[g_i <= b_{j+1}] - P_j)/(N P_j), lineages
//! taken independent.
//!
//! Without a pilot (adaptive thresholds) the stated CoV is the larger of Au & Beck's and
//! the *lineage* CoV, Var(ln P̂) ≈ Σ_g T_g², and the interval log-normal about the
//! estimate. Measured over 100 seeds at N = 2000 (plane at beta 6, P ≈ 1e-9; two modes at
//! beta 6; four modes at 5.5/5.7): 95 % intervals cover the exact value in 88, 93 and 94
//! runs (85, 90 and 93 with Au & Beck's CoV alone).
//!
//! With a pilot the final run is unbiased, and its CoV and interval use that:
//! - v = Σ_j δ_j² + Σ_g (T_g² - Σ_j T_gj²) estimates Var(ln P̂): the levels' variances
//!   from the chain families (Au & Beck), their covariances from the lineages. The
//!   lineages alone (Σ_g T_g², the diagonal too) put the levels' own variances on the few
//!   level-0 samples that the final level's failures descend from (7 on average at
//!   6.4e-10 below), and are mostly too small.
//! - The CoV is sqrt(v/(1 - v)): p̂² v estimates the variance of P̂ and, as
//!   E[P̂²] = Var(P̂) + P², p̂² (1 - v) estimates P². v itself (p̂² v over p̂²) is the
//!   variance relative to the run's own estimate, which is small where p̂ is small: P̂ is
//!   skewed, and a run below the mean also finds a smaller variance.
//! - The interval takes ln P̂ normal with variance s² = ln(1 + CoV²) = -ln(1 - v) and, P̂
//!   being unbiased, mean ln P - s²/2: [p̂ e^{s²/2 - t s}, p̂ e^{s²/2 + t s}], t the
//!   Student-t quantile at Satterthwaite's degrees of freedom ν = 2v²/Var(v), Var(v)
//!   estimated by the sum of the squared contributions of the independent units to v
//!   (families or samples of each level, lineages). ν is small (median ≈ 9 at 6.4e-10)
//!   where few lineages carry the covariances.
//!
//! Measured with `cargo run --release --example rare_bench -- seeds 400` (pilot 500, final
//! run 1000 per level, four modes in 10 inputs, P = 1.3e-5 / 1.5e-7 / 6.4e-10): stated CoV
//! rms 0.39 / 0.54 / 0.79 against 0.385 / 0.51 / 0.73 observed, 95 % intervals covering
//! the exact value in 95.0 / 95.75 / 95.5 % of the runs; over 2000 seeds 0.38 / 0.53 /
//! 0.74 against 0.38 / 0.51 / 0.74, covering in 95.6 / 95.9 / 95.0 %. The mean of p̂² v is
//! 1.00 / 1.05 / 0.98 times the observed variance of P̂. Over 2000 seeds at default
//! options (`cargo run --release --example rare_bench -- models`), plane at beta 6 in 10
//! inputs (N = 2000), two lobes 4 - |u_0| in 4 inputs (N = 4000), chi-square sphere
//! Σu² >= 40 in 10 inputs (N = 4000) and two modes at beta 6/6 in 6 inputs (N = 2000):
//! intervals cover in 94.6, 94.3, 95.45 and 95.05 % of the runs, means within 1.3 standard
//! errors, stated CoV within 3 % of the observed spread. The no-pilot form on the same final runs
//! (the larger of Au & Beck's and the lineage CoV, a log-normal interval about p̂) states
//! rms 0.36 / 0.46 / 0.56, covering in 91 / 91 / 89 % (400 seeds). Tried and not kept: the same v with the normal
//! quantile (2000 seeds: coverage 93 / 93.5 / 91.6 %, 90 to 94 % in blocks of 400 seeds at
//! 6.4e-10); the final run as two independent runs of 500 per level (800 pairs), whose mean
//! has a CoV of 0.56 / 0.86 against 0.51 / 0.74 for one run of 1000 at 1.5e-7 / 6.4e-10 and
//! whose between-run CoV (rms 0.43 / 0.49) is far too small, P̂ being skewed; Lee &
//! Whiteley's (2018) estimator over level-0 ancestors (2000 seeds), whose mean of p̂² times
//! it is 0.73 to 0.83 of the variance (it assumes multinomial resampling of every sample).
//!
//! Determinism: level-0 batch b uses ChaCha8 stream (seed, subset, 0, b); chain c of
//! level j uses (seed, subset, j, c) (aCS also shuffles its adaptation groups on
//! stream (seed, subset, j, 2^40 - 1), a final run draws its seeds on (seed, subset, j,
//! 2^40 - 2)); the pilot uses the same streams of purpose `subset_pilot`; chains run in parallel (aCS: in parallel
//! within each adaptation group, groups in turn) and are concatenated in chain
//! order, so results are bit-identical for any rayon thread count.

use rand::RngExt;
use rand::rngs::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

use super::{
    CI_NOTE, EstimateStatus, LimitState, Method, RareError, RareEventResult, StreamPurpose,
    check_confidence, eval_margin, lognormal_ci, stream_rng, z_two_sided,
};

/// Markov-chain sampler that fills the conditional levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum McmcSampler {
    /// Au & Beck (2001) modified Metropolis: each component proposes u_k + s·z
    /// (s = `proposal_spread`), kept with probability min(1, φ(ξ)/φ(u_k)); the
    /// candidate is accepted if it stays in the current level.
    ModifiedMetropolis,
    /// Papaioannou et al. (2015) adaptive conditional sampling: candidate
    /// v_k = ρ u_k + σ z_k (σ = min(1, λ), ρ = √(1 - σ²), isotropic, so that the
    /// chains do not depend on the orientation of the axes), which leaves φ invariant; λ is adapted after every group of
    /// 10 % of the chains towards 44 % acceptance (λ₀ = 0.6, carried across levels).
    AdaptiveConditional,
}

/// Initial aCS scale λ (Papaioannou et al. 2015, Algorithm 5).
const ACS_LAMBDA0: f64 = 0.6;
/// aCS target acceptance rate.
const ACS_TARGET: f64 = 0.44;
/// Fraction of the chains per aCS adaptation group.
const ACS_GROUP_FRACTION: f64 = 0.1;

/// Options of [`subset_simulation`]; defaults in `SubsetOptions::default()`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SubsetOptions {
    /// Samples per level N. A run costs about N + (levels - 1)·(1 - p0)·N evaluations,
    /// levels ≈ log10(1/P) + 1 for p0 = 0.1. Default 2 000.
    pub samples_per_level: usize,
    /// Conditional probability of each intermediate level, in (0, 0.5]. Default 0.1.
    pub p0: f64,
    /// Markov-chain sampler of the conditional levels. Default `AdaptiveConditional`.
    pub sampler: McmcSampler,
    /// Standard deviation of the component-wise modified-Metropolis proposal, in
    /// standard-normal units (unused by `AdaptiveConditional`). Default 1.0.
    pub proposal_spread: f64,
    /// Maximum number of levels, level 0 included. Default 20 (P down to ~1e-20 at p0 = 0.1).
    pub max_levels: usize,
    /// Seed of all random streams. Default 0.
    pub seed: u64,
    /// Two-sided confidence level of the interval. Default 0.95.
    pub confidence: f64,
    /// Cap on model evaluations; a level that would pass it is not started and the
    /// status says so. Default 1 000 000.
    pub max_evaluations: u64,
    /// Level-0 samples per batch (one RNG stream each; fixed so results do not depend on
    /// the thread count). Default 1 000.
    pub batch_size: usize,
    /// Samples per level of the pilot run that fixes the thresholds (and the aCS scales) of
    /// an independent final run of `samples_per_level` per level, whose estimate is then
    /// free of the bias of thresholds chosen from its own samples. 0: one run with adaptive
    /// thresholds (Au & Beck's estimator, biased by O(1/N)). Default 500.
    pub pilot_samples_per_level: usize,
}

impl Default for SubsetOptions {
    fn default() -> Self {
        Self {
            samples_per_level: 2_000,
            p0: 0.1,
            sampler: McmcSampler::AdaptiveConditional,
            proposal_spread: 1.0,
            max_levels: 20,
            seed: 0,
            confidence: 0.95,
            max_evaluations: 1_000_000,
            batch_size: 1_000,
            pilot_samples_per_level: 500,
        }
    }
}

impl SubsetOptions {
    /// Checks every field is in its valid range.
    pub fn validate(&self) -> Result<(), RareError> {
        let bad = |name, value: f64, valid| Err(RareError::InvalidOption { name, value, valid });
        if !(self.p0 > 0.0 && self.p0 <= 0.5) {
            return bad("p0", self.p0, "a level probability in (0, 0.5], e.g. 0.1");
        }
        let nc = (self.p0 * self.samples_per_level as f64).floor();
        if self.samples_per_level < 2 || nc < 1.0 {
            return bad(
                "samples_per_level",
                self.samples_per_level as f64,
                "an integer with floor(p0 · samples_per_level) >= 1, e.g. 2000",
            );
        }
        if !(self.proposal_spread.is_finite() && self.proposal_spread > 0.0) {
            return bad(
                "proposal_spread",
                self.proposal_spread,
                "a finite spread > 0, e.g. 1.0",
            );
        }
        if self.max_levels == 0 {
            return bad("max_levels", 0.0, "an integer >= 1, e.g. 20");
        }
        if self.max_evaluations < self.samples_per_level as u64 {
            return bad(
                "max_evaluations",
                self.max_evaluations as f64,
                "at least samples_per_level (level 0 alone needs that many)",
            );
        }
        if self.batch_size == 0 {
            return bad("batch_size", 0.0, "an integer >= 1, e.g. 1000");
        }
        let np = self.pilot_samples_per_level;
        if np != 0 && (np < 2 || (self.p0 * np as f64).floor() < 1.0) {
            return bad(
                "pilot_samples_per_level",
                np as f64,
                "0 (no pilot: adaptive thresholds) or an integer with floor(p0 · pilot_samples_per_level) >= 1, e.g. 500",
            );
        }
        check_confidence(self.confidence)
    }
}

/// One level of a subset simulation (plain data).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SubsetLevel {
    /// Level number, 0 for the independent samples.
    pub index: usize,
    /// Threshold b_{j+1} on the margin that this level's samples were tested against
    /// (0 on the last level), in the model's units.
    pub threshold: f64,
    /// Fraction P_j of this level's samples with margin <= threshold.
    pub conditional_probability: f64,
    /// Au & Beck CoV δ_j of P_j; `None` when no sample was below the threshold.
    pub cov: Option<f64>,
    /// Chain-correlation factor γ_j (0 on level 0).
    pub gamma: f64,
    /// Fraction of Markov-chain moves accepted (`None` on level 0).
    pub acceptance_rate: Option<f64>,
    /// Proposal scale that generated this level: the modified-Metropolis spread, or the
    /// adaptive-conditional-sampling factor λ at the end of the level (`None` on level 0).
    pub proposal_scale: Option<f64>,
    /// Markov chains that generated this level (0 on level 0).
    pub chains: usize,
    /// Model evaluations spent generating this level.
    pub evaluations: u64,
}

/// Samples of one level or chain: flat coordinates (len · dim) and margins.
#[derive(Default)]
struct Samples {
    us: Vec<f64>,
    gs: Vec<f64>,
    evaluations: u64,
    accepted: u64,
    proposals: u64,
}

/// Modified Metropolis chain of `len` states (the seed first) conditional on g <= thr.
fn mma_chain<L: LimitState + ?Sized>(
    ls: &L,
    seed_u: &[f64],
    seed_g: f64,
    len: usize,
    thr: f64,
    spread: f64,
    rng: &mut ChaCha8Rng,
) -> Result<Samples, RareError> {
    let d = seed_u.len();
    let mut out = Samples {
        us: Vec::with_capacity(len * d),
        gs: Vec::with_capacity(len),
        ..Default::default()
    };
    let mut cur = seed_u.to_vec();
    let mut cur_g = seed_g;
    let mut cand = vec![0.0; d];
    out.us.extend_from_slice(&cur);
    out.gs.push(cur_g);
    for _ in 1..len {
        let mut moved = false;
        for k in 0..d {
            let z: f64 = rng.sample(StandardNormal);
            let xi = cur[k] + spread * z;
            // Component acceptance with ratio φ(ξ)/φ(u_k) (symmetric proposal).
            let ratio = (-0.5 * (xi * xi - cur[k] * cur[k])).exp();
            let r: f64 = rng.random();
            if r < ratio {
                cand[k] = xi;
                moved = true;
            } else {
                cand[k] = cur[k];
            }
        }
        out.proposals += 1;
        if moved {
            let g = eval_margin(ls, &cand)?;
            out.evaluations += 1;
            if g <= thr {
                cur.copy_from_slice(&cand);
                cur_g = g;
                out.accepted += 1;
            }
        }
        out.us.extend_from_slice(&cur);
        out.gs.push(cur_g);
    }
    Ok(out)
}

/// Concatenates chains in chain order (first error in chain order wins).
fn concat_chains(chains: Vec<Result<Samples, RareError>>) -> Result<Samples, RareError> {
    let mut next = Samples::default();
    for c in chains {
        let c = c?;
        next.us.extend_from_slice(&c.us);
        next.gs.extend_from_slice(&c.gs);
        next.evaluations += c.evaluations;
        next.accepted += c.accepted;
        next.proposals += c.proposals;
    }
    Ok(next)
}

/// Conditional-sampling chain of `len` states (the seed first) conditional on g <= thr,
/// with per-component correlation `rho` and spread `sigma` (σ² + ρ² = 1).
fn acs_chain<L: LimitState + ?Sized>(
    ls: &L,
    seed_u: &[f64],
    seed_g: f64,
    len: usize,
    thr: f64,
    (rho, sigma): (&[f64], &[f64]),
    rng: &mut ChaCha8Rng,
) -> Result<Samples, RareError> {
    let d = seed_u.len();
    let mut out = Samples {
        us: Vec::with_capacity(len * d),
        gs: Vec::with_capacity(len),
        ..Default::default()
    };
    let mut cur = seed_u.to_vec();
    let mut cur_g = seed_g;
    let mut cand = vec![0.0; d];
    out.us.extend_from_slice(&cur);
    out.gs.push(cur_g);
    for _ in 1..len {
        for k in 0..d {
            let z: f64 = rng.sample(StandardNormal);
            cand[k] = rho[k] * cur[k] + sigma[k] * z;
        }
        out.proposals += 1;
        let g = eval_margin(ls, &cand)?;
        out.evaluations += 1;
        if g <= thr {
            cur.copy_from_slice(&cand);
            cur_g = g;
            out.accepted += 1;
        }
        out.us.extend_from_slice(&cur);
        out.gs.push(cur_g);
    }
    Ok(out)
}

/// One aCS level: chains in groups (in a seeded random order), λ updated after each
/// group; chains are returned in chain order. `level_index` keys the RNG streams.
#[allow(clippy::too_many_arguments)]
fn acs_level<L: LimitState + ?Sized>(
    ls: &L,
    level: &Samples,
    seeds: &[usize],
    lengths: &[usize],
    thr: f64,
    (purpose, level_index, seed): (StreamPurpose, u64, u64),
    lambda: &mut f64,
    adapt: bool,
) -> Result<Samples, RareError> {
    let d = ls.dim();
    let ns = seeds.len();
    // Isotropic proposal (σ̂_k = 1): the per-component spread of the seeds that
    // Papaioannou et al. use is not invariant under rotation and, with failure modes
    // on opposite sides of an axis, is the distance between the modes, which makes the
    // chains resample that component from scratch and stick (measured: CoV 1.0 where 0.4
    // was reported, on two modes at beta 6 whose directions mix two axes).
    let sig_hat = vec![1.0; d];
    // Random group order (Fisher-Yates on its own stream, index 2^40 - 1 never used by a chain).
    let mut order: Vec<usize> = (0..ns).collect();
    let mut rng = stream_rng(seed, purpose, level_index, (1 << 40) - 1);
    for i in (1..ns).rev() {
        let j = rng.random_range(0..=i);
        order.swap(i, j);
    }
    let group = ((ACS_GROUP_FRACTION * ns as f64).floor() as usize).max(1);
    let mut slots: Vec<Option<Samples>> = (0..ns).map(|_| None).collect();
    for (gi, members) in order.chunks(group).enumerate() {
        let sigma: Vec<f64> = sig_hat.iter().map(|s| (*lambda * s).min(1.0)).collect();
        let rho: Vec<f64> = sigma.iter().map(|s| (1.0 - s * s).sqrt()).collect();
        let out: Vec<Result<Samples, RareError>> = members
            .par_iter()
            .map(|&c| {
                let mut rng = stream_rng(seed, purpose, level_index, c as u64);
                let i = seeds[c];
                let u0 = &level.us[i * d..(i + 1) * d];
                acs_chain(
                    ls,
                    u0,
                    level.gs[i],
                    lengths[c],
                    thr,
                    (&rho, &sigma),
                    &mut rng,
                )
            })
            .collect();
        let (mut acc, mut prop) = (0u64, 0u64);
        for (&c, r) in members.iter().zip(out) {
            let r = r?;
            acc += r.accepted;
            prop += r.proposals;
            slots[c] = Some(r);
        }
        if adapt && prop > 0 {
            let rate = acc as f64 / prop as f64;
            *lambda = (lambda.ln() + (rate - ACS_TARGET) / ((gi + 1) as f64).sqrt()).exp();
        }
    }
    // Every slot was filled: `order` is a permutation of 0..ns and each chunk fills its members.
    concat_chains(
        slots
            .into_iter()
            .map(|s| Ok(s.expect("every chain ran")))
            .collect(),
    )
}

/// `chains` chain seeds drawn from `survivors` (non-empty): every survivor `chains / h`
/// times (h survivors), `chains % h` distinct survivors, chosen uniformly, once more, then
/// shuffled, so each chain's seed is uniform over the survivors and every survivor is
/// expected to start `chains / h` (fractional) chains.
fn resample_seeds(survivors: &[usize], chains: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let h = survivors.len();
    let mut out = Vec::with_capacity(chains);
    for _ in 0..chains / h {
        out.extend_from_slice(survivors);
    }
    let mut pool = survivors.to_vec();
    for k in 0..chains % h {
        let m = rng.random_range(k..h);
        pool.swap(k, m);
        out.push(pool[k]);
    }
    for i in (1..out.len()).rev() {
        let j = rng.random_range(0..=i);
        out.swap(i, j);
    }
    out
}

/// γ over chain families: 1 + γ = N Var(P̂)/(P(1-P)), with Var(P̂) the between-family
/// variance of the indicator sums, families being the chains grown from seeds of the same
/// chain of the level before (`family[c]` of chain c), which are correlated through their
/// common parent. With one chain per family this is Au & Beck's γ. Also returns
/// Σ_f (h_f - l_f P)⁴ over the families (h_f hits in l_f samples), the spread of that
/// variance estimate.
fn family_gamma(ind: &[bool], lengths: &[usize], family: &[usize], p: f64) -> (f64, f64) {
    let n = ind.len() as f64;
    let r0 = p * (1.0 - p);
    if r0 <= 0.0 {
        return (0.0, 0.0);
    }
    let groups = family.iter().copied().max().map_or(0, |m| m + 1);
    let mut sums = vec![(0.0f64, 0.0f64); groups];
    let mut off = 0;
    for (c, &l) in lengths.iter().enumerate() {
        let hits = ind[off..off + l].iter().filter(|x| **x).count() as f64;
        let e = &mut sums[family[c]];
        e.0 += hits;
        e.1 += l as f64;
        off += l;
    }
    let used: Vec<&(f64, f64)> = sums.iter().filter(|e| e.1 > 0.0).collect();
    if used.len() < 2 {
        return (0.0, 0.0);
    }
    let ss: f64 = used.iter().map(|(h, l)| (h - l * p).powi(2)).sum();
    let s4: f64 = used.iter().map(|(h, l)| (h - l * p).powi(4)).sum();
    let var = ss / (n * n);
    ((var * n / r0 - 1.0).max(0.0), s4)
}

/// Interval of an unbiased estimate p taken log-normal about its mean, with v the
/// estimate of Var(p)/p², so that ln p has variance s² = -ln(1 - v) and mean ln P - s²/2:
/// [p e^{s²/2 - q s}, p e^{s²/2 + q s}] for the quantile q, the upper end clipped to 1.
fn unbiased_lognormal_ci(p: f64, v: f64, q: f64) -> (f64, f64) {
    let s2 = -(-v).ln_1p();
    let s = s2.sqrt();
    (
        (p * (0.5 * s2 - q * s).exp()).max(0.0),
        (p * (0.5 * s2 + q * s).exp()).min(1.0),
    )
}

/// Two-sided Student-t quantile at `nu` degrees of freedom (normal when nu is infinite).
fn t_two_sided(confidence: f64, nu: f64) -> f64 {
    match StudentsT::new(0.0, 1.0, nu) {
        Ok(t) if nu.is_finite() => t.inverse_cdf(0.5 + 0.5 * confidence),
        _ => z_two_sided(confidence),
    }
}

/// Note attached to a result with pilot thresholds about its interval.
const UNBIASED_CI_NOTE: &str = "confidence interval is log-normal about the mean (the estimate \
     is unbiased): ln(p) taken normal with variance s^2 = ln(1 + cov^2) and mean ln(P) - s^2/2, \
     i.e. [p exp(s^2/2 - t s), p exp(s^2/2 + t s)], t the Student-t quantile at the \
     Satterthwaite degrees of freedom of the variance estimate, upper end clipped to 1";

/// Runs subset simulation on `ls`.
///
/// Errors: invalid options, a zero-dimensional limit state, or a NaN margin.
pub fn subset_simulation<L: LimitState + ?Sized>(
    ls: &L,
    opts: &SubsetOptions,
) -> Result<RareEventResult, RareError> {
    subset_core(ls, opts).map(|(r, _)| r)
}

/// Subset simulation that also returns the last level's samples at or below its
/// threshold (the failing samples when it converged), most probable (smallest |u|)
/// first: the starts of a design-point search.
///
/// With a pilot (`pilot_samples_per_level > 0`): an adaptive run of the pilot's size on its
/// own streams fixes the thresholds and the proposal scales; the final run, on the
/// estimator's streams, tests its levels against those fixed thresholds. When the pilot does
/// not converge its partial result is returned.
pub(crate) fn subset_core<L: LimitState + ?Sized>(
    ls: &L,
    opts: &SubsetOptions,
) -> Result<(RareEventResult, Vec<Vec<f64>>), RareError> {
    opts.validate()?;
    if ls.dim() == 0 {
        return Err(RareError::ZeroDimension);
    }
    if opts.pilot_samples_per_level == 0 {
        return run_levels(ls, opts, StreamPurpose::Subset, &Plan::Adaptive)
            .map(|(r, tail, _)| (r, tail));
    }
    let pilot_opts = SubsetOptions {
        samples_per_level: opts.pilot_samples_per_level,
        ..opts.clone()
    };
    let (pilot, pilot_tail, plan) =
        run_levels(ls, &pilot_opts, StreamPurpose::SubsetPilot, &Plan::Adaptive)?;
    if pilot.status != EstimateStatus::Converged {
        let mut pilot = pilot;
        pilot.notes.push(format!(
            "the pilot run ({} per level) did not converge; its partial result is reported",
            opts.pilot_samples_per_level
        ));
        return Ok((pilot, pilot_tail));
    }
    let final_opts = SubsetOptions {
        max_evaluations: opts.max_evaluations.saturating_sub(pilot.evaluations),
        ..opts.clone()
    };
    if final_opts.max_evaluations < opts.samples_per_level as u64 {
        let mut pilot = pilot;
        pilot.status = EstimateStatus::BudgetExhausted;
        pilot.notes.push(format!(
            "the final run would pass max_evaluations = {} ({} used by the pilot); the pilot's \
             estimate (adaptive thresholds, {} per level) is reported",
            opts.max_evaluations, pilot.evaluations, opts.pilot_samples_per_level
        ));
        return Ok((pilot, pilot_tail));
    }
    let (mut r, tail, _) = run_levels(ls, &final_opts, StreamPurpose::Subset, &plan)?;
    r.evaluations += pilot.evaluations;
    r.notes.insert(
        0,
        format!(
            "thresholds fixed by an independent pilot run ({} per level, {} levels, {} evaluations, \
             estimate {:.4e}); the final run's estimate does not depend on its own quantiles",
            opts.pilot_samples_per_level,
            pilot.levels.len(),
            pilot.evaluations,
            pilot.probability
        ),
    );
    Ok((r, tail))
}

/// How a run chooses its thresholds.
enum Plan {
    /// Each threshold is the p0-quantile of the level's own margins; aCS adapts λ.
    Adaptive,
    /// Fixed thresholds (the last one 0) and, per level after the first, the aCS scale λ
    /// that generates it (kept constant within the level).
    Fixed {
        thresholds: Vec<f64>,
        lambdas: Vec<f64>,
    },
}

/// One run of subset simulation under `plan`, on the streams of `purpose`; also returns the
/// run's thresholds and scales as a fixed plan.
fn run_levels<L: LimitState + ?Sized>(
    ls: &L,
    opts: &SubsetOptions,
    purpose: StreamPurpose,
    plan: &Plan,
) -> Result<(RareEventResult, Vec<Vec<f64>>, Plan), RareError> {
    let d = ls.dim();
    let n = opts.samples_per_level;
    let nf = n as f64;
    let nc = (opts.p0 * nf).floor() as usize;

    // Level 0: independent samples in fixed batches.
    let n_batches = n.div_ceil(opts.batch_size);
    let parts: Vec<Result<Samples, RareError>> = (0..n_batches)
        .into_par_iter()
        .map(|b| {
            let count = opts.batch_size.min(n - b * opts.batch_size);
            let mut rng = stream_rng(opts.seed, purpose, 0, b as u64);
            let mut s = Samples {
                us: Vec::with_capacity(count * d),
                gs: Vec::with_capacity(count),
                ..Default::default()
            };
            for _ in 0..count {
                let start = s.us.len();
                for _ in 0..d {
                    s.us.push(rng.sample(StandardNormal));
                }
                s.gs.push(eval_margin(ls, &s.us[start..])?);
            }
            Ok(s)
        })
        .collect();
    let mut level = Samples::default();
    for p in parts {
        let p = p?;
        level.us.extend_from_slice(&p.us);
        level.gs.extend_from_slice(&p.gs);
    }
    level.evaluations = n as u64;

    let mut evaluations = n as u64;
    let mut chain_lengths: Vec<usize> = Vec::new();
    // Chain of the current level each sample belongs to (level 0: every sample its own),
    // and the family (parent chain) of each chain of the current level.
    let mut chain_of: Vec<usize> = (0..n).collect();
    let mut families: Vec<usize> = Vec::new();
    let mut lineage: Vec<usize> = (0..n).collect();
    let mut lineage_t: Vec<f64> = vec![0.0; n];
    // Per lineage, Σ_j of the squared level-j parts of T_g (the diagonal of T_g²).
    let mut lineage_d: Vec<f64> = vec![0.0; n];
    // Σ of the squared unit contributions of Σ_j δ_j² (families, or samples when binomial).
    let mut var_units = 0.0;
    let mut levels: Vec<SubsetLevel> = Vec::new();
    let mut p_prev = 1.0;
    let mut var_sum = 0.0;
    let mut notes = Vec::new();
    let mut lambda = ACS_LAMBDA0;
    let mut level_scale: Option<f64> = None;
    let (status, probability, cov, ci_low, ci_high) = loop {
        let j = levels.len();
        let (thr, final_level) = match plan {
            Plan::Adaptive => {
                let mut sorted = level.gs.clone();
                sorted.sort_by(f64::total_cmp);
                let (lo, hi) = (sorted[nc - 1], sorted[nc]);
                let mid = 0.5 * (lo + hi);
                let b = if mid.is_finite() { mid } else { lo };
                if b <= 0.0 { (0.0, true) } else { (b, false) }
            }
            Plan::Fixed { thresholds, .. } => (thresholds[j], j + 1 == thresholds.len()),
        };
        let ind: Vec<bool> = level.gs.iter().map(|g| *g <= thr).collect();
        let hits = ind.iter().filter(|x| **x).count();
        let pj = hits as f64 / nf;
        let (gamma, family_s4) = if j == 0 {
            (0.0, 0.0)
        } else {
            family_gamma(&ind, &chain_lengths, &families, pj)
        };
        let delta = (hits > 0).then(|| ((1.0 - pj) / (nf * pj) * (1.0 + gamma)).sqrt());
        if hits > 0 {
            let mut part = vec![0.0; n];
            for (i, &x) in ind.iter().enumerate() {
                let t = (f64::from(u8::from(x)) - pj) / (nf * pj);
                lineage_t[lineage[i]] += t;
                part[lineage[i]] += t;
            }
            for (d, x) in lineage_d.iter_mut().zip(&part) {
                *d += x * x;
            }
            // δ_j² is a sum of squares over units: over families, Σ_f (e_f/(N P_j))², or,
            // binomial, over the samples, Σ_i ((1[i] - P_j)/(N P_j))².
            let np = nf * pj;
            var_units += if gamma > 0.0 {
                family_s4 / np.powi(4)
            } else {
                (1.0 - pj) * ((1.0 - pj).powi(3) + pj.powi(3)) / np.powi(3)
            };
        }
        levels.push(SubsetLevel {
            index: j,
            threshold: thr,
            conditional_probability: pj,
            cov: delta,
            gamma,
            acceptance_rate: (j > 0).then(|| level.accepted as f64 / level.proposals.max(1) as f64),
            proposal_scale: level_scale,
            chains: chain_lengths.len(),
            evaluations: level.evaluations,
        });
        let fixed = matches!(plan, Plan::Fixed { .. });
        if final_level {
            let p = p_prev * pj;
            match delta {
                Some(dl) if !fixed => {
                    // Au & Beck's levels-uncorrelated CoV, or the lineage one when larger.
                    let by_level = (var_sum + dl * dl).sqrt();
                    let by_lineage = lineage_t.iter().map(|t| t * t).sum::<f64>().sqrt();
                    let cov = by_level.max(by_lineage);
                    let (lo, hi) = lognormal_ci(p, cov, opts.confidence);
                    notes.push(CI_NOTE.to_string());
                    notes.push(format!(
                        "CoV {cov:.4}: the larger of Au & Beck's (2001) with chain-correlation factors \
                         gamma_j over chain families, levels taken uncorrelated ({by_level:.4}), and the \
                         lineage CoV, levels correlated through common level-0 ancestors ({by_lineage:.4})"
                    ));
                    break (EstimateStatus::Converged, p, Some(cov), lo, hi);
                }
                Some(dl) => {
                    // Pilot thresholds: the estimate is unbiased. v estimates Var(ln p):
                    // Au & Beck's levels-uncorrelated sum plus the covariances of the
                    // levels through common level-0 ancestors, Σ_g (T_g² - Σ_j T_gj²).
                    let (cross, cross_sq) = lineage_t
                        .iter()
                        .zip(&lineage_d)
                        .map(|(t, d)| t * t - d)
                        .fold((0.0, 0.0), |(a, b), c| (a + c, b + c * c));
                    let by_level_sq = var_sum + dl * dl;
                    let v = by_level_sq + cross;
                    if !(v > 0.0 && v < 1.0) {
                        notes.push(format!(
                            "the estimated variance of the estimate, v p^2 with v = {v:.4} (Au & Beck's \
                             {by_level_sq:.4} plus the levels' covariances through common level-0 \
                             ancestors {cross:+.4}), is not in (0, p^2): no CoV, interval [0, 1]"
                        ));
                        break (EstimateStatus::Converged, p, None, 0.0, 1.0);
                    }
                    // E[p²] = Var + P²: p² v estimates the variance, p² (1 - v) estimates P².
                    let cov = (v / (1.0 - v)).sqrt();
                    // Satterthwaite: Var(v) ≈ Σ over the independent units of their squared
                    // contributions; v taken as a scaled chi-square with nu degrees of freedom.
                    let nu = 2.0 * v * v / (var_units + cross_sq);
                    let (lo, hi) = unbiased_lognormal_ci(p, v, t_two_sided(opts.confidence, nu));
                    notes.push(UNBIASED_CI_NOTE.to_string());
                    notes.push(format!(
                        "CoV {cov:.4} = sqrt(v / (1 - v)), relative to the mean of the unbiased \
                         estimator: p^2 v estimates its variance and p^2 (1 - v) the square of its \
                         mean; v = {v:.4} is Au & Beck's (2001) squared CoV with chain-correlation \
                         factors gamma_j over chain families, levels taken uncorrelated \
                         ({by_level_sq:.4}), plus the covariances of the levels through common \
                         level-0 ancestors ({cross:+.4}); {nu:.1} degrees of freedom"
                    ));
                    break (EstimateStatus::Converged, p, Some(cov), lo, hi);
                }
                // Adaptive: cannot happen (b <= 0 means at least nc >= 1 samples have
                // g <= b <= 0). Fixed: no sample of the last level failed.
                None => {
                    notes.push(format!(
                        "no sample of the last level (level {j}) failed: the estimate is 0; \
                         ci_high = {:.3e}, the probability of the level's event times 3/N",
                        p_prev * 3.0 / nf
                    ));
                    break (
                        EstimateStatus::NoFailureFound,
                        0.0,
                        None,
                        0.0,
                        p_prev * 3.0 / nf,
                    );
                }
            }
        }
        let stop = if fixed && hits == 0 {
            notes.push(format!(
                "level {j}: no sample has margin <= the pilot's threshold {thr}; the estimate is 0"
            ));
            Some(EstimateStatus::NoFailureFound)
        } else if !fixed && hits == n {
            notes.push(format!(
                "level {j}: every sample has margin <= {thr} (a plateau); the threshold cannot be lowered"
            ));
            Some(EstimateStatus::Stalled)
        } else if !fixed && j + 1 >= opts.max_levels {
            notes.push(format!(
                "{} levels used without reaching margin <= 0",
                opts.max_levels
            ));
            Some(EstimateStatus::MaxLevelsReached)
        } else if evaluations + (n - if fixed { nc } else { hits }) as u64 > opts.max_evaluations {
            notes.push(format!(
                "level {} would pass max_evaluations = {} ({} used)",
                j + 1,
                opts.max_evaluations,
                evaluations
            ));
            Some(EstimateStatus::BudgetExhausted)
        } else {
            None
        };
        if let Some(s) = stop {
            let nfail = level.gs.iter().filter(|g| **g <= 0.0).count();
            let p = p_prev * nfail as f64 / nf;
            notes.push(format!(
                "partial estimate: probability = (levels so far) x fraction already failing = {p:e}; \
                 ci_high = estimated probability of the last intermediate event (margin <= {thr}), \
                 which contains the failure event; no CoV"
            ));
            break (s, p, None, 0.0, p_prev * pj);
        }
        p_prev *= pj;
        if let Some(dl) = delta {
            var_sum += dl * dl;
        }

        // Next level. Adaptive: chains from every sample below the threshold, in sample
        // order, lengths N/hits. Fixed: floor(p0 N) chains of fixed lengths whose seeds are
        // drawn from the samples below the threshold, each equally likely to start any chain
        // (see `resample_seeds`), so that the level's expected hit fraction given the level
        // before is linear in that level's samples and the product of the levels unbiased.
        let survivors: Vec<usize> = (0..n).filter(|&i| ind[i]).collect();
        let (seeds, lengths) = if fixed {
            let mut rng = stream_rng(opts.seed, purpose, (j + 1) as u64, (1 << 40) - 2);
            let lengths: Vec<usize> = (0..nc).map(|c| n / nc + usize::from(c < n % nc)).collect();
            (resample_seeds(&survivors, nc, &mut rng), lengths)
        } else {
            let lengths: Vec<usize> = (0..hits)
                .map(|c| n / hits + usize::from(c < n % hits))
                .collect();
            (survivors, lengths)
        };
        let (next, scale) = match opts.sampler {
            McmcSampler::ModifiedMetropolis => {
                let chains: Vec<Result<Samples, RareError>> = seeds
                    .par_iter()
                    .zip(lengths.par_iter())
                    .enumerate()
                    .map(|(c, (&i, &len))| {
                        let mut rng = stream_rng(opts.seed, purpose, (j + 1) as u64, c as u64);
                        let u0 = &level.us[i * d..(i + 1) * d];
                        mma_chain(
                            ls,
                            u0,
                            level.gs[i],
                            len,
                            thr,
                            opts.proposal_spread,
                            &mut rng,
                        )
                    })
                    .collect();
                (concat_chains(chains)?, opts.proposal_spread)
            }
            McmcSampler::AdaptiveConditional => {
                if let Plan::Fixed { lambdas, .. } = plan {
                    lambda = lambdas[j + 1];
                }
                let next = acs_level(
                    ls,
                    &level,
                    &seeds,
                    &lengths,
                    thr,
                    (purpose, (j + 1) as u64, opts.seed),
                    &mut lambda,
                    !fixed,
                )?;
                (next, lambda)
            }
        };
        level_scale = Some(scale);
        evaluations += next.evaluations;
        level = next;
        families = seeds.iter().map(|&i| chain_of[i]).collect();
        lineage = seeds
            .iter()
            .zip(&lengths)
            .flat_map(|(&i, &l)| std::iter::repeat_n(lineage[i], l))
            .collect();
        chain_of = lengths
            .iter()
            .enumerate()
            .flat_map(|(c, &l)| std::iter::repeat_n(c, l))
            .collect();
        chain_lengths = lengths;
    };
    let last_thr = levels.last().map_or(0.0, |l| l.threshold);
    let mut tail: Vec<Vec<f64>> = level
        .gs
        .iter()
        .enumerate()
        .filter(|(_, g)| **g <= last_thr)
        .map(|(i, _)| level.us[i * d..(i + 1) * d].to_vec())
        .collect();
    let norm2 = |u: &[f64]| u.iter().map(|x| x * x).sum::<f64>();
    tail.sort_by(|a, b| norm2(a).total_cmp(&norm2(b)));
    // Chains repeat states; keep each distinct sample once.
    tail.dedup();
    let schedule = Plan::Fixed {
        thresholds: levels.iter().map(|l| l.threshold).collect(),
        lambdas: levels
            .iter()
            .map(|l| l.proposal_scale.unwrap_or(ACS_LAMBDA0))
            .collect(),
    };
    let result = RareEventResult {
        method: Method::SubsetSimulation,
        probability,
        cov,
        ci_low,
        ci_high,
        confidence: opts.confidence,
        evaluations,
        seed: opts.seed,
        status,
        levels,
        design_points: Vec::new(),
        mixture_weights: Vec::new(),
        cross_checks: Vec::new(),
        notes,
    };
    Ok((result, tail, schedule))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rare::{FnLimitState, normal_cdf};
    use statrs::distribution::{ChiSquared, ContinuousCDF};

    /// Linear margin beta - a·u, a = (1,...,1)/√d; exact p = Φ(-beta).
    fn plane(d: usize, beta: f64) -> FnLimitState<impl Fn(&[f64]) -> f64 + Sync> {
        let s = 1.0 / (d as f64).sqrt();
        FnLimitState::new(d, move |u: &[f64]| beta - s * u.iter().sum::<f64>())
    }

    #[test]
    fn gamma_of_frozen_chains() {
        // Chains that never move: every lag-k indicator equals lag 0, ρ(k) = 1 and
        // γ = 2 Σ_{k=1}^{Ns-1} (1 - k/Ns) = Ns - 1 (Au & Beck 2001, eq. 27 with ρ = 1).
        let lengths = vec![10; 20];
        let ind: Vec<bool> = (0..200).map(|i| (i / 10) % 2 == 0).collect();
        let own: Vec<usize> = (0..20).collect();
        assert!((family_gamma(&ind, &lengths, &own, 0.5).0 - 9.0).abs() < 1e-12);
        // Two identical frozen chains per family act as one chain of 20: γ = 19.
        let ind: Vec<bool> = (0..200).map(|i| (i / 20) % 2 == 0).collect();
        let pairs: Vec<usize> = (0..20).map(|c| c / 2).collect();
        assert!((family_gamma(&ind, &lengths, &pairs, 0.5).0 - 19.0).abs() < 1e-12);
        assert!((family_gamma(&ind, &lengths, &own, 0.5).0 - 9.0).abs() < 1e-12);
    }

    #[test]
    fn resampled_seeds_are_uniform_over_the_survivors() {
        // 7 survivors, 10 chains: each survivor starts 10/7 chains on average (once or
        // twice), so over 7000 draws every survivor starts 10 000/7 = 1428.6 chains
        // (binomial-like spread < 40) and every chain slot sees each survivor 1/7 of the time.
        let survivors: Vec<usize> = (0..7).map(|i| 3 * i + 1).collect();
        let mut per_survivor = [0usize; 7];
        let mut slot0 = [0usize; 7];
        for k in 0..1_000 {
            let mut rng = stream_rng(k, StreamPurpose::Subset, 1, (1 << 40) - 2);
            let s = resample_seeds(&survivors, 10, &mut rng);
            assert_eq!(s.len(), 10);
            for &i in &s {
                let pos = survivors.iter().position(|&x| x == i).unwrap();
                per_survivor[pos] += 1;
                let copies = s.iter().filter(|&&x| x == i).count();
                assert!(copies == 1 || copies == 2, "{copies} copies");
            }
            slot0[survivors.iter().position(|&x| x == s[0]).unwrap()] += 1;
        }
        for (c, s0) in per_survivor.iter().zip(slot0) {
            assert!(
                (*c as f64 - 10_000.0 / 7.0).abs() < 40.0,
                "{per_survivor:?}"
            );
            // Slot 0: binomial(1000, 1/7), sd 11.1.
            assert!((s0 as f64 - 1000.0 / 7.0).abs() < 45.0, "{slot0:?}");
        }
        // More survivors than chains: distinct seeds.
        let many: Vec<usize> = (0..50).collect();
        let mut rng = stream_rng(1, StreamPurpose::Subset, 1, (1 << 40) - 2);
        let mut s = resample_seeds(&many, 20, &mut rng);
        s.sort_unstable();
        s.dedup();
        assert_eq!(s.len(), 20);
    }

    #[test]
    fn pilot_thresholds_give_an_unbiased_mean_over_seeds() {
        // Plane at beta 4 in 4 inputs, Φ(-4) = 3.167e-5 (A&S 26.1), 200 per level (small, so
        // that an adaptive run's bias would show): over 300 seeds the mean is within 3
        // standard errors of the exact value.
        use rayon::prelude::*;
        let exact = normal_cdf(-4.0);
        let ls = plane(4, 4.0);
        let ps: Vec<f64> = (0..300u64)
            .into_par_iter()
            .map(|seed| {
                let r = subset_simulation(
                    &ls,
                    &SubsetOptions {
                        samples_per_level: 200,
                        pilot_samples_per_level: 200,
                        seed,
                        ..Default::default()
                    },
                )
                .unwrap();
                assert_eq!(r.status, EstimateStatus::Converged);
                r.probability
            })
            .collect();
        let m = ps.iter().sum::<f64>() / 300.0;
        let se = (ps.iter().map(|p| (p - m).powi(2)).sum::<f64>() / 299.0 / 300.0).sqrt();
        assert!(
            (m - exact).abs() < 3.0 * se,
            "mean {m} exact {exact} se {se}"
        );
    }

    #[test]
    fn plane_at_beta_4_75_under_1e5_evaluations() {
        // Exact: Φ(-4.75) = 1.0170832426e-6 (A&S table 26.1). N = 15 000 per level keeps the
        // worst case of 7 levels at 15 000 + 6·13 500 = 96 000 evaluations.
        let exact = normal_cdf(-4.75);
        let opts = SubsetOptions {
            samples_per_level: 15_000,
            max_evaluations: 100_000,
            seed: 2,
            ..Default::default()
        };
        let r = subset_simulation(&plane(6, 4.75), &opts).unwrap();
        assert_eq!(r.status, EstimateStatus::Converged);
        assert!(r.evaluations <= 100_000, "evaluations {}", r.evaluations);
        let cov = r.cov.unwrap();
        let rel = (r.probability / exact - 1.0).abs();
        assert!(
            rel < 3.0 * cov,
            "p {} exact {exact} rel {rel} cov {cov}",
            r.probability
        );
        assert!(cov < 0.15, "cov {cov}");
    }

    #[test]
    fn reported_cov_matches_spread_over_seeds() {
        // 30 runs at beta = 3.5 (Φ(-3.5) = 2.326e-4, A&S 26.1), for both samplers: the
        // empirical relative std of the estimates is within a factor 2 of the mean reported
        // CoV, and the mean is within 3 standard errors of the exact value.
        let ls = plane(6, 3.5);
        for sampler in [
            McmcSampler::AdaptiveConditional,
            McmcSampler::ModifiedMetropolis,
        ] {
            let mut ps = Vec::new();
            let mut covs = Vec::new();
            for seed in 0..30 {
                let opts = SubsetOptions {
                    samples_per_level: 1_000,
                    sampler,
                    seed,
                    ..Default::default()
                };
                let r = subset_simulation(&ls, &opts).unwrap();
                // Four or five levels (the pilot's thresholds decide): at most pilot
                // 500 + 4·450 and final run 1000 + 4·900.
                assert!(r.evaluations <= 6_900, "{} evaluations", r.evaluations);
                ps.push(r.probability);
                covs.push(r.cov.unwrap());
            }
            let mean = ps.iter().sum::<f64>() / 30.0;
            let sd = (ps.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / 29.0).sqrt();
            let emp = sd / mean;
            let rep = covs.iter().sum::<f64>() / 30.0;
            assert!(
                emp / rep < 2.0 && rep / emp < 2.0,
                "{sampler:?}: empirical {emp} reported {rep}"
            );
            assert!(
                (mean / normal_cdf(-3.5) - 1.0).abs() < 3.0 * emp / 30f64.sqrt(),
                "{sampler:?}: mean {mean}"
            );
        }
    }

    #[test]
    fn two_symmetric_regions_within_ci() {
        // margin = beta - |u0| in 4 dims: exact p = 2Φ(-beta) = 6.334e-5 for beta = 4.
        // 99 % interval: over seeds 0 to 1999 at N = 4000 the 95 % one held the exact value in
        // 94.3 % of the runs.
        let beta = 4.0;
        let exact = 2.0 * normal_cdf(-beta);
        let ls = FnLimitState::new(4, move |u: &[f64]| beta - u[0].abs());
        let r = subset_simulation(
            &ls,
            &SubsetOptions {
                samples_per_level: 4_000,
                seed: 9,
                confidence: 0.99,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(
            r.ci_low < exact && exact < r.ci_high,
            "p {} ci [{}, {}] exact {exact}",
            r.probability,
            r.ci_low,
            r.ci_high
        );
        // Finding only one lobe would give Φ(-beta) = exact/2, which the interval excludes.
        assert!(
            r.ci_low > 0.5 * exact,
            "ci_low {} exact/2 {}",
            r.ci_low,
            0.5 * exact
        );
    }

    #[test]
    fn chi_square_sphere_within_ci() {
        // margin = r² - Σu², d = 10, r² = 40: exact p = 1 - F_χ²₁₀(40) = 1.6944743930e-5
        // (closed form 1 - P(5, 20), mpmath 30 digits; cross-checked with statrs below).
        // 99 % interval: over seeds 0 to 1999 at N = 4000 the 95 % one held the exact value in
        // 95.5 % of the runs, the mean -0.3 % (0.8 standard errors) from it.
        let ls = FnLimitState::new(10, |u: &[f64]| 40.0 - u.iter().map(|x| x * x).sum::<f64>());
        let exact = ChiSquared::new(10.0).unwrap().sf(40.0);
        assert!((exact / 1.694_474_393_006_7e-5 - 1.0).abs() < 1e-8);
        let r = subset_simulation(
            &ls,
            &SubsetOptions {
                samples_per_level: 4_000,
                seed: 4,
                confidence: 0.99,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(r.status, EstimateStatus::Converged);
        assert!(
            r.ci_low < exact && exact < r.ci_high,
            "p {} ci [{}, {}] exact {exact}",
            r.probability,
            r.ci_low,
            r.ci_high
        );
        assert!((r.probability / exact - 1.0).abs() < 3.0 * r.cov.unwrap());
    }

    #[test]
    fn bit_identical_for_one_and_two_threads() {
        let ls = FnLimitState::new(4, |u: &[f64]| 3.5 - u[0].abs() + 0.1 * u[1] * u[2]);
        for sampler in [
            McmcSampler::AdaptiveConditional,
            McmcSampler::ModifiedMetropolis,
        ] {
            let opts = SubsetOptions {
                samples_per_level: 1_000,
                batch_size: 128,
                sampler,
                seed: 3,
                ..Default::default()
            };
            let run = |threads| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                pool.install(|| subset_simulation(&ls, &opts).unwrap())
            };
            let (a, b) = (run(1), run(2));
            assert!(a.probability > 0.0 && a.levels.len() >= 3);
            assert_eq!(a.probability.to_bits(), b.probability.to_bits());
            assert_eq!(
                serde_json::to_string(&a).unwrap(),
                serde_json::to_string(&b).unwrap()
            );
        }
    }

    #[test]
    fn max_levels_gives_partial_result_with_status() {
        // Φ(-6) ≈ 1e-9 needs ~10 levels; allow 3.
        let opts = SubsetOptions {
            samples_per_level: 500,
            max_levels: 3,
            ..Default::default()
        };
        let r = subset_simulation(&plane(3, 6.0), &opts).unwrap();
        assert_eq!(r.status, EstimateStatus::MaxLevelsReached);
        assert_eq!(r.levels.len(), 3);
        assert_eq!(r.cov, None);
        // Upper estimate ≈ p0³ = 1e-3 ≥ true 9.9e-10.
        assert!(r.ci_high > normal_cdf(-6.0) && r.ci_high < 0.01);
    }

    #[test]
    fn bad_options_are_rejected() {
        let ls = plane(2, 3.0);
        let e = subset_simulation(
            &ls,
            &SubsetOptions {
                p0: 0.7,
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(matches!(e, RareError::InvalidOption { name: "p0", .. }));
        let e = subset_simulation(
            &ls,
            &SubsetOptions {
                samples_per_level: 5,
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(matches!(
            e,
            RareError::InvalidOption {
                name: "samples_per_level",
                ..
            }
        ));
    }
}
