//! The design procedure of the paper's section 5 (Fig. 6): maximum actuator force over a grid of
//! track misalignment and panel stiffness scale, and the exact feasibility boundary at each
//! actuator force limit.
//!
//! The paper interpolates iso-force curves between 121 FE runs. The solver here is cheap, so the
//! boundary (largest allowable misalignment at a stiffness, smallest allowable stiffness at a
//! misalignment) is solved by bracketed bisection on the full model to 1e-12 rad, and the
//! grid-interpolated curve is kept beside it to show what interpolation would have given.

use super::model::Mechanism;
use super::solver::{PanelSolver, SampleInputs};

/// Settings of a sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepSettings {
    /// Roller whose track is misaligned (0-based; paper: roller 1, index 0): the track turns
    /// every roller that runs in it.
    pub roller: usize,
    /// Largest misalignment of the grid, rad.
    pub misalign_max_rad: f64,
    /// Stiffness scale range (low, high) of the grid.
    pub stiffness_range: (f64, f64),
    /// Grid points per axis (paper: 11 x 11 = 121 runs per curve).
    pub grid: usize,
    /// Actuator force limits to draw boundaries for, N.
    pub limits_n: Vec<f64>,
}

impl SweepSettings {
    /// Defaults: roller 1, 0..6 deg, stiffness 0.25..2, 11 x 11, the mechanism's actuator limits.
    pub fn defaults(mech: &Mechanism) -> SweepSettings {
        SweepSettings {
            roller: 0,
            misalign_max_rad: 6f64.to_radians(),
            stiffness_range: (0.25, 2.0),
            grid: 11,
            limits_n: {
                // One boundary per distinct actuator limit (the largest actuator force against
                // each).
                let mut l = mech.actuator_limits().as_slice().to_vec();
                l.sort_by(f64::total_cmp);
                l.dedup();
                l
            },
        }
    }

    /// Check the settings for a panel of `rollers` rollers; the message says what is valid.
    pub fn validate(&self, rollers: usize) -> Result<(), String> {
        if self.roller >= rollers {
            return Err(format!(
                "roller must be 1..{rollers} (the panel has {rollers} rollers), got {}",
                self.roller + 1
            ));
        }
        if !(self.misalign_max_rad > 0.0 && self.misalign_max_rad < std::f64::consts::FRAC_PI_2) {
            return Err(format!(
                "misalign_max must be above 0 and below 90 deg, got {:.4} deg",
                self.misalign_max_rad.to_degrees()
            ));
        }
        let (lo, hi) = self.stiffness_range;
        if !(lo > 0.0 && hi > lo && hi.is_finite()) {
            return Err(format!(
                "stiffness_range must be LOW..HIGH with 0 < LOW < HIGH, got {lo}..{hi}"
            ));
        }
        if !(2..=1001).contains(&self.grid) {
            return Err(format!(
                "grid must be 2..1001 points per axis, got {}",
                self.grid
            ));
        }
        if self.limits_n.is_empty() || self.limits_n.iter().any(|l| !(*l > 0.0 && l.is_finite())) {
            return Err("limits must be one or more positive forces".into());
        }
        Ok(())
    }
}

/// How the boundary looks at one stiffness scale.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundaryStatus {
    /// The allowable misalignment was solved for.
    Solved,
    /// Even aligned tracks exceed the limit (e.g. the aerodynamic load alone).
    JamsWhenAligned,
    /// The limit is not reached within the swept misalignment range.
    BeyondRange,
}

/// One point of a feasibility boundary.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BoundaryPoint {
    /// Panel stiffness scale.
    pub stiffness_scale: f64,
    /// Largest misalignment that keeps the max actuator force at or below the limit, rad
    /// (0 when jamming aligned, the range end when beyond range).
    pub max_misalign_rad: f64,
    /// Which case applies.
    pub status: BoundaryStatus,
}

/// The boundary for one actuator limit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Boundary {
    /// Actuator force limit, N.
    pub limit_n: f64,
    /// Solved boundary on a fine stiffness list.
    pub solved: Vec<BoundaryPoint>,
    /// What linear interpolation of the grid gives, per grid stiffness row (None: no crossing).
    pub interpolated_rad: Vec<Option<f64>>,
}

/// The result of a sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SweepResult {
    /// The settings used.
    pub settings: SweepSettings,
    /// Misalignment grid values, rad.
    pub misalign_rad: Vec<f64>,
    /// Stiffness scale grid values.
    pub stiffness_scale: Vec<f64>,
    /// Max actuator force over the stroke, N, indexed [stiffness][misalignment].
    pub max_force_n: Vec<Vec<f64>>,
    /// One boundary per limit.
    pub boundaries: Vec<Boundary>,
}

/// Max actuator force over the stroke at a misalignment of one track (the rollers that run in
/// it) and a stiffness scale.
pub fn max_force(
    solver: &PanelSolver,
    base: &SampleInputs,
    track: &[usize],
    theta: f64,
    scale: f64,
) -> f64 {
    let mut x = *base;
    for &r in track {
        x.misalign_rad[r] = theta;
    }
    x.stiffness_scale = scale;
    solver.solve(&x).max_actuator_force_n
}

/// Bisection for f(t) = target on [a, b] with f(a) <= target < f(b); 1e-12 relative in t.
fn bisect(mut a: f64, mut b: f64, target: f64, f: impl Fn(f64) -> f64) -> f64 {
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if f(m) <= target {
            a = m;
        } else {
            b = m;
        }
        if (b - a) <= 1e-12 * b.abs().max(1e-300) {
            break;
        }
    }
    a
}

/// Largest misalignment (0..max) keeping the max force at or below `limit` at `scale`.
pub fn allowable_misalignment(
    solver: &PanelSolver,
    base: &SampleInputs,
    track: &[usize],
    scale: f64,
    max_rad: f64,
    limit_n: f64,
) -> BoundaryPoint {
    let f = |t: f64| max_force(solver, base, track, t, scale);
    let status;
    let value;
    if f(0.0) > limit_n {
        status = BoundaryStatus::JamsWhenAligned;
        value = 0.0;
    } else if f(max_rad) <= limit_n {
        status = BoundaryStatus::BeyondRange;
        value = max_rad;
    } else {
        status = BoundaryStatus::Solved;
        value = bisect(0.0, max_rad, limit_n, f);
    }
    BoundaryPoint {
        stiffness_scale: scale,
        max_misalign_rad: value,
        status,
    }
}

/// Smallest stiffness scale in [lo, hi] at which a misalignment jams, i.e. the stiffness at
/// which the max force reaches `limit`; None if it never does in the range, `Some(lo)` if it
/// already jams at `lo`.
pub fn jamming_stiffness(
    solver: &PanelSolver,
    base: &SampleInputs,
    track: &[usize],
    theta: f64,
    (lo, hi): (f64, f64),
    limit_n: f64,
) -> Option<f64> {
    let f = |k: f64| max_force(solver, base, track, theta, k);
    if f(lo) > limit_n {
        return Some(lo);
    }
    if f(hi) <= limit_n {
        return None;
    }
    Some(bisect(lo, hi, limit_n, f))
}

/// Run the sweep of the paper's Fig. 6 for a mechanism.
pub fn run(mech: &Mechanism, settings: &SweepSettings) -> SweepResult {
    let solver = mech.solver();
    let base = mech.nominal();
    let track = mech.track_rollers(settings.roller);
    let n = settings.grid;
    let (klo, khi) = settings.stiffness_range;
    let lin = |a: f64, b: f64, n: usize| -> Vec<f64> {
        (0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect()
    };
    let mis = lin(0.0, settings.misalign_max_rad, n);
    let ks = lin(klo, khi, n);
    let grid: Vec<Vec<f64>> = ks
        .iter()
        .map(|&k| {
            mis.iter()
                .map(|&t| max_force(&solver, &base, &track, t, k))
                .collect()
        })
        .collect();
    let fine = lin(klo, khi, 4 * (n - 1) + 1);
    let boundaries = settings
        .limits_n
        .iter()
        .map(|&limit| {
            let solved = fine
                .iter()
                .map(|&k| {
                    allowable_misalignment(
                        &solver,
                        &base,
                        &track,
                        k,
                        settings.misalign_max_rad,
                        limit,
                    )
                })
                .collect();
            let interpolated_rad = grid
                .iter()
                .map(|row| {
                    (1..row.len()).find_map(|j| {
                        let (a, b) = (row[j - 1], row[j]);
                        (a <= limit && b > limit)
                            .then(|| mis[j - 1] + (mis[j] - mis[j - 1]) * (limit - a) / (b - a))
                    })
                })
                .collect();
            Boundary {
                limit_n: limit,
                solved,
                interpolated_rad,
            }
        })
        .collect();
    SweepResult {
        settings: settings.clone(),
        misalign_rad: mis,
        stiffness_scale: ks,
        max_force_n: grid,
        boundaries,
    }
}
