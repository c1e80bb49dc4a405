//! Sampling distributions of tolerances and variation sources: validated parameter objects.
//!
//! A tolerance of half-width `h` (e.g. `+/-0.1 mm`, or a position zone of diameter `2h`) is
//! sampled as one of: normal with `h` = `sigma_level` standard deviations (default 3); uniform
//! on `[-h, h]`; symmetric triangular on `[-h, h]`; normal truncated at `+/-h`; each shifted by
//! an optional mean shift. Skewed shapes map a zone by their first two moments: lognormal and
//! Weibull have the normal's mean and standard deviation `h / sigma_level` and the skew of
//! their `shape` parameter; beta fills the zone `[-h, h]` with shape parameters `alpha`, `beta`;
//! Rayleigh is the radial deviation of a position tolerance, each axis normal with the sigma
//! that puts the same fraction outside the circular zone as the normal puts outside `+/-h`.
//! A distribution may also come from measured data: the data resampled (empirical) or a
//! family fitted to it; its zone stays the drawing's, for worst case and limits. Every
//! distribution can also be driven by a standard normal variate `u` through its inverse CDF
//! (`from_standard_normal`), which is how the rare-event estimators and the Gaussian copula of
//! correlated inputs see the model.

use std::sync::Arc;

use rand::Rng;

use super::lanerng::{LANES, LaneRng};
use rand_distr::{Distribution as _, StandardNormal};
use statrs::distribution::{ContinuousCDF, Normal};

crate::choices::choices! {
    /// The shape of a distribution (`dist` in a file; [`Shape::Empirical`], last, is measured
    /// data's and is not written as a `dist`).
    #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum Shape {
        /// Normal, half-width = `sigma_level` sigmas.
        Normal = "normal",
        /// Uniform on [-h, h].
        Uniform = "uniform",
        /// Symmetric triangular on [-h, h].
        Triangular = "triangular",
        /// Normal with sigma = h / sigma_level, truncated to [-h, h].
        TruncatedNormal = "truncated_normal",
        /// `loc + scale exp(s z)`, z standard normal (s = `shape`, the sigma of the log).
        Lognormal = "lognormal",
        /// `loc + lambda (-ln(1 - U))^(1/k)`, U uniform (k = `shape`).
        Weibull = "weibull",
        /// One axis of a position deviation whose radius is Rayleigh: normal per axis.
        Rayleigh = "rayleigh",
        /// Beta(alpha, beta) stretched over the zone.
        Beta = "beta",
        /// Measured values resampled with equal weights.
        Empirical = "empirical",
    }
}

impl Shape {
    /// Parse a file spelling, listing the valid ones on failure.
    pub fn parse(s: &str) -> Result<Shape, String> {
        Shape::from_name(s)
            .filter(|shape| *shape != Shape::Empirical)
            .ok_or_else(|| {
                format!(
                    "unknown distribution `{s}`; valid: {}",
                    Shape::FILE_NAMES.join(", ")
                )
            })
    }

    /// The spellings a file may give as `dist`: every shape but [`Shape::Empirical`], which
    /// comes from measured `data`.
    pub const FILE_NAMES: &'static [&'static str] = match Shape::NAMES.split_last() {
        Some((_, file)) => file,
        None => &[],
    };
}

/// Default `shape` of a lognormal in a zone (sigma of the log).
pub const LOGNORMAL_SHAPE: f64 = 0.5;
/// Default `shape` k of a Weibull in a zone.
pub const WEIBULL_SHAPE: f64 = 2.0;
/// Default `alpha` and `beta` of a beta in a zone.
pub const BETA_SHAPE: (f64, f64) = (2.0, 2.0);

/// A validated distribution: a shape, a half-width, a sigma level and a mean shift (the zone
/// is `mean_shift +/- half_width`), with the parameters of the skewed and measured shapes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Dist {
    shape: Shape,
    half_width: f64,
    sigma_level: f64,
    mean_shift: f64,
    /// Precomputed Phi(-level) for the truncated normal.
    trunc_lo: f64,
    /// Standard deviation of a normal draw (`half_width / sigma_level` in a zone; one
    /// multiplication per normal draw instead of a division), and of a Rayleigh's axis.
    normal_scale: f64,
    /// What a normal draw adds (the mean shift in a zone, the fitted mean of measured data);
    /// the location of a lognormal or Weibull.
    loc: f64,
    /// The distribution's mean, SI.
    mean: f64,
    /// The distribution's standard deviation, SI.
    sigma: f64,
    /// The shape's parameters as given (lognormal: sigma of the log; Weibull: k; beta: alpha,
    /// beta).
    args: [f64; 2],
    /// The scale derived from them (lognormal: exp(mu); Weibull: lambda).
    scale: f64,
    /// Measured data: the sorted values (empirical) or the sample a fit came from.
    #[serde(skip)]
    data: Option<Arc<[f64]>>,
    /// From measured data (resampled or fitted): its spread is the data's.
    measured: bool,
    /// Resampled with the input before it, whole rows of one measured part: `data` is this
    /// input's values in the order of that input's sorted values, drawn with its uniform.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    joint: bool,
    /// What the measured data was and how it is used, for the reports.
    #[serde(skip)]
    report: Option<Arc<Measured>>,
}

/// Measured data behind a distribution, as the reports state it (values in `unit`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Measured {
    /// Where the values come from (file and column or characteristic, or the SPC summary).
    pub origin: String,
    /// Unit of every value here.
    pub unit: String,
    /// The SI value of one `unit`.
    pub unit_si: f64,
    /// Number of measured values (the SPC summary's sample size).
    pub n: usize,
    /// Sample mean.
    pub mean: f64,
    /// Sample standard deviation (n - 1).
    pub sigma: f64,
    /// 95 % interval of the process mean (Student t).
    pub mean_interval: [f64; 2],
    /// 95 % interval of the process sigma (chi-square).
    pub sigma_interval: [f64; 2],
    /// How the values are drawn: empirical (resampled) or the fitted family.
    pub model: String,
    /// The fitted family's parameters (lengths in `unit`, shapes dimensionless).
    pub params: Vec<(String, f64)>,
    /// Anderson-Darling A^2 of the fit.
    pub anderson_darling: Option<f64>,
    /// p-value of the Anderson-Darling normality test of the values.
    pub normality_p: Option<f64>,
    /// With `fit = "best"`: each family tried with its A^2, best first.
    pub candidates: Vec<(String, f64)>,
}

impl Measured {
    /// A report of `n` values of mean `mean` and sigma `sigma` (SI; `f` SI to `unit`).
    #[allow(clippy::too_many_arguments)]
    pub fn summary(
        origin: String,
        unit: &str,
        f: f64,
        n: usize,
        mean: f64,
        sigma: f64,
        model: &str,
        params: Vec<(String, f64)>,
    ) -> Measured {
        use statrs::distribution::{ChiSquared, StudentsT};
        let dof = (n.max(2) - 1) as f64;
        let t = StudentsT::new(0.0, 1.0, dof)
            .map(|t| t.inverse_cdf(0.975))
            .unwrap_or(f64::NAN);
        let chi = ChiSquared::new(dof).ok();
        let (lo, hi) = chi
            .map(|c| (c.inverse_cdf(0.025), c.inverse_cdf(0.975)))
            .unwrap_or((f64::NAN, f64::NAN));
        let half = t * sigma / (n as f64).sqrt();
        Measured {
            origin,
            unit: unit.to_string(),
            unit_si: f,
            n,
            mean: mean / f,
            sigma: sigma / f,
            mean_interval: [(mean - half) / f, (mean + half) / f],
            sigma_interval: [sigma * (dof / hi).sqrt() / f, sigma * (dof / lo).sqrt() / f],
            model: model.to_string(),
            params,
            anderson_darling: None,
            normality_p: None,
            candidates: Vec::new(),
        }
    }
}

/// The sigma levels a tolerance may give: a truncated normal draws by rejection, at most
/// 1 / (2 Phi(0.5) - 1) = 2.6 normal variates per value on average at the lower end, and the
/// spread `half_width / sigma_level` stays a fair fraction of the zone at the upper.
pub const SIGMA_LEVEL_RANGE: std::ops::RangeInclusive<f64> = 0.5..=10.0;

/// Why distribution parameters are invalid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DistError {
    /// Negative or non-finite half-width.
    #[error("tolerance must be a finite value >= 0, got {0}")]
    BadHalfWidth(f64),
    /// Sigma level outside [`SIGMA_LEVEL_RANGE`].
    #[error(
        "sigma_level must be from 0.5 to 10 (3 means the tolerance is +/-3 sigma; a zone of \
         +/-0.5 sigma already holds only 38 % of the parts, one of +/-10 sigma a spread of a \
         tenth of it), got {0}"
    )]
    BadSigmaLevel(f64),
    /// Non-finite mean shift.
    #[error("mean_shift must be finite, got {0}")]
    BadShift(f64),
    /// A shape parameter out of range.
    #[error("{0}")]
    BadShape(String),
    /// A distribution of measured data cannot take another half-width.
    #[error(
        "a distribution from measured data has the data's spread: it cannot be scaled or given \
         another half-width"
    )]
    Measured,
}

impl Dist {
    /// A distribution of half-width `h >= 0` (SI units of the quantity); a skewed shape takes
    /// its default parameters ([`LOGNORMAL_SHAPE`], [`WEIBULL_SHAPE`], [`BETA_SHAPE`]).
    pub fn new(
        shape: Shape,
        half_width: f64,
        sigma_level: f64,
        mean_shift: f64,
    ) -> Result<Dist, DistError> {
        let args = match shape {
            Shape::Lognormal => [LOGNORMAL_SHAPE, 0.0],
            Shape::Weibull => [WEIBULL_SHAPE, 0.0],
            Shape::Beta => [BETA_SHAPE.0, BETA_SHAPE.1],
            _ => [0.0, 0.0],
        };
        Dist::with_args(shape, half_width, sigma_level, mean_shift, args)
    }

    /// A distribution in a zone with the shape's parameters `args` (lognormal: [sigma of the
    /// log, -], Weibull: [k, -], beta: [alpha, beta]; ignored by the other shapes).
    pub fn with_args(
        shape: Shape,
        half_width: f64,
        sigma_level: f64,
        mean_shift: f64,
        args: [f64; 2],
    ) -> Result<Dist, DistError> {
        if !(half_width >= 0.0 && half_width.is_finite()) {
            return Err(DistError::BadHalfWidth(half_width));
        }
        if !SIGMA_LEVEL_RANGE.contains(&sigma_level) {
            return Err(DistError::BadSigmaLevel(sigma_level));
        }
        if !mean_shift.is_finite() {
            return Err(DistError::BadShift(mean_shift));
        }
        let n = Normal::standard();
        let mut d = Dist {
            shape,
            half_width,
            sigma_level,
            mean_shift,
            trunc_lo: n.cdf(-sigma_level),
            normal_scale: half_width / sigma_level,
            loc: mean_shift,
            mean: mean_shift,
            sigma: 0.0,
            args,
            scale: 0.0,
            data: None,
            measured: false,
            joint: false,
            report: None,
        };
        let target = half_width / sigma_level;
        match shape {
            Shape::Normal | Shape::Uniform | Shape::Triangular | Shape::TruncatedNormal => {}
            Shape::Lognormal => {
                let s = positive(args[0], "the lognormal `shape` (sigma of the log)")?;
                let (m1, sd1) = lognormal_moments(s, 1.0);
                d.scale = target / sd1;
                d.loc = mean_shift - d.scale * m1;
            }
            Shape::Weibull => {
                let k = positive(args[0], "the Weibull `shape` k")?;
                let (m1, sd1) = weibull_moments(k, 1.0);
                d.scale = target / sd1;
                d.loc = mean_shift - d.scale * m1;
            }
            Shape::Beta => {
                let a = positive(args[0], "the beta `alpha`")?;
                let b = positive(args[1], "the beta `beta`")?;
                d.mean = mean_shift + half_width * (2.0 * a / (a + b) - 1.0);
            }
            Shape::Rayleigh => {
                // P(r > h) = exp(-h^2 / (2 s^2)) set to the normal's 2 Phi(-level) outside +/-h.
                let out = 2.0 * d.trunc_lo;
                d.normal_scale = half_width / (-2.0 * out.ln()).sqrt();
            }
            Shape::Empirical => {
                return Err(DistError::BadShape(
                    "an empirical distribution needs measured data".into(),
                ));
            }
        }
        d.sigma = d.zone_sigma();
        Ok(d)
    }

    /// Measured data resampled with equal weights (values SI, at least two, finite), in the
    /// zone `mean_shift +/- half_width` of the drawing.
    pub fn empirical(half_width: f64, mean_shift: f64, values: &[f64]) -> Result<Dist, DistError> {
        let mut d = Dist::new(Shape::Normal, half_width, 3.0, mean_shift)?;
        if values.len() < 2 || values.iter().any(|v| !v.is_finite()) {
            return Err(DistError::BadShape(
                "empirical data needs at least two finite values".into(),
            ));
        }
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len() as f64;
        let mean = sorted.iter().sum::<f64>() / n;
        let var = sorted.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
        d.shape = Shape::Empirical;
        d.mean = mean;
        d.sigma = var.sqrt();
        d.data = Some(sorted.into());
        d.measured = true;
        Ok(d)
    }

    /// Measured data resampled by rows with the values `lead` of the input before it (the
    /// same parts, row by row): this input's `values` (SI, finite, as many as `lead`) ordered
    /// as `lead` sorts (stably, as [`Dist::empirical`] sorts it), so the index that input's
    /// uniform picks is the same row here. The marginal is the values' own, as resampled alone.
    pub fn empirical_rows(
        half_width: f64,
        mean_shift: f64,
        lead: &[f64],
        values: &[f64],
    ) -> Result<Dist, DistError> {
        if lead.len() != values.len() {
            return Err(DistError::BadShape(format!(
                "rows resampled together need as many values: {} and {}",
                lead.len(),
                values.len()
            )));
        }
        let mut d = Dist::empirical(half_width, mean_shift, values)?;
        let mut rows: Vec<usize> = (0..lead.len()).collect();
        rows.sort_by(|&a, &b| lead[a].total_cmp(&lead[b]));
        d.data = Some(rows.iter().map(|&r| values[r]).collect());
        d.joint = true;
        Ok(d)
    }

    /// Whether the input is resampled by rows with the input before it (see
    /// [`Dist::empirical_rows`]): drawn with that input's uniform, never on its own.
    pub fn joint(&self) -> bool {
        self.joint
    }

    /// A family fitted to measured data, in the zone `mean_shift +/- half_width` of the
    /// drawing: normal `params = [mean, sigma, -]`, lognormal `[sigma of the log, exp(mu),
    /// threshold]`, Weibull `[k, lambda, threshold]` (SI).
    pub fn fitted(
        shape: Shape,
        half_width: f64,
        mean_shift: f64,
        params: [f64; 3],
    ) -> Result<Dist, DistError> {
        let mut d = Dist::new(Shape::Normal, half_width, 3.0, mean_shift)?;
        if params.iter().any(|p| !p.is_finite()) {
            return Err(DistError::BadShape(format!(
                "fitted parameters must be finite, got {params:?}"
            )));
        }
        d.shape = shape;
        d.measured = true;
        match shape {
            Shape::Normal => {
                d.normal_scale = positive(params[1], "a fitted normal's sigma")?;
                d.loc = params[0];
                d.mean = params[0];
                d.sigma = params[1];
            }
            Shape::Lognormal | Shape::Weibull => {
                d.args = [positive(params[0], "a fitted shape")?, 0.0];
                d.scale = positive(params[1], "a fitted scale")?;
                d.loc = params[2];
                let (m, s) = if shape == Shape::Lognormal {
                    lognormal_moments(d.args[0], d.scale)
                } else {
                    weibull_moments(d.args[0], d.scale)
                };
                d.mean = d.loc + m;
                d.sigma = s;
            }
            _ => {
                return Err(DistError::BadShape(format!(
                    "no fit of the {} family",
                    shape.name()
                )));
            }
        }
        Ok(d)
    }

    /// The same distribution with the report of the measured data behind it.
    pub fn with_report(mut self, report: Measured) -> Dist {
        self.report = Some(Arc::new(report));
        self
    }

    /// The measured data behind the distribution, as the reports state it.
    pub fn report(&self) -> Option<&Measured> {
        self.report.as_deref()
    }

    /// Whether the distribution comes from measured data (resampled or fitted).
    pub fn is_measured(&self) -> bool {
        self.measured
    }

    /// The measured values of an empirical distribution, sorted (SI).
    pub fn data(&self) -> Option<&[f64]> {
        self.data.as_deref()
    }

    /// The shape's parameters as given: lognormal [sigma of the log, -], Weibull [k, -], beta
    /// [alpha, beta].
    pub fn args(&self) -> [f64; 2] {
        self.args
    }

    /// The scale of a lognormal (exp(mu)) or Weibull (lambda), and the location of either (SI).
    pub fn scale_loc(&self) -> (f64, f64) {
        (self.scale, self.loc)
    }

    /// The standard deviation from the shape and its parameters.
    fn zone_sigma(&self) -> f64 {
        let h = self.half_width;
        match self.shape {
            Shape::Normal | Shape::Rayleigh => self.normal_scale,
            Shape::Uniform => h / 3f64.sqrt(),
            Shape::Triangular => h / 6f64.sqrt(),
            Shape::TruncatedNormal => {
                // Variance of a standard normal truncated to [-a, a]: 1 - 2 a phi(a) / (2 Phi(a) - 1).
                let a = self.sigma_level;
                let phi = (-0.5 * a * a).exp() / (2.0 * std::f64::consts::PI).sqrt();
                let z = 1.0 - 2.0 * self.trunc_lo;
                (h / a) * (1.0 - 2.0 * a * phi / z).sqrt()
            }
            Shape::Lognormal => lognormal_moments(self.args[0], self.scale).1,
            Shape::Weibull => weibull_moments(self.args[0], self.scale).1,
            Shape::Beta => {
                let (a, b) = (self.args[0], self.args[1]);
                2.0 * h * (a * b / ((a + b) * (a + b) * (a + b + 1.0))).sqrt()
            }
            Shape::Empirical => self.sigma,
        }
    }

    /// A normal distribution with standard deviation `sigma` and mean `mean`.
    pub fn normal_sigma(mean: f64, sigma: f64) -> Result<Dist, DistError> {
        Dist::new(Shape::Normal, 3.0 * sigma, 3.0, mean)
    }

    /// The shape.
    pub fn shape(&self) -> Shape {
        self.shape
    }

    /// Half-width h (the tolerance), SI.
    pub fn half_width(&self) -> f64 {
        self.half_width
    }

    /// The same distribution (shape, sigma level, mean shift) with another half-width, m (or
    /// the tolerance's unit): what a trade study varies. Errors as [`Dist::new`].
    pub fn with_half_width(&self, half_width: f64) -> Result<Dist, DistError> {
        if self.measured {
            return Err(DistError::Measured);
        }
        Dist::with_args(
            self.shape,
            half_width,
            self.sigma_level,
            self.mean_shift,
            self.args,
        )
    }

    /// Standard deviation of the untruncated normal, `half_width / sigma_level`, SI: what a
    /// normal draw multiplies its standard variate by.
    pub(crate) fn normal_scale(&self) -> f64 {
        self.normal_scale
    }

    /// Mean shift (the zone's centre), SI.
    pub fn mean_shift(&self) -> f64 {
        self.mean_shift
    }

    /// What a normal draw adds to its scaled variate: the mean shift in a zone, the fitted
    /// mean of measured data, SI.
    pub(crate) fn loc(&self) -> f64 {
        self.loc
    }

    /// The sigma level the half zone is given at.
    pub fn sigma_level(&self) -> f64 {
        self.sigma_level
    }

    /// Standard deviation, SI.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// Mean, SI.
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Worst-case bounds (mean shift included): the normal's is `+/- h`, as the drawing says.
    pub fn worst_case(&self) -> (f64, f64) {
        (
            self.mean_shift - self.half_width,
            self.mean_shift + self.half_width,
        )
    }

    /// Draw one value.
    #[inline]
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        let h = self.half_width;
        let v = match self.shape {
            Shape::Normal | Shape::Rayleigh => {
                let z: f64 = StandardNormal.sample(rng);
                return z * self.normal_scale + self.loc;
            }
            Shape::Uniform => h * (2.0 * unit(rng) - 1.0),
            Shape::Triangular => h * (unit(rng) - unit(rng)),
            Shape::TruncatedNormal => loop {
                let z: f64 = StandardNormal.sample(rng);
                if z.abs() <= self.sigma_level {
                    break z * self.normal_scale;
                }
            },
            Shape::Lognormal => {
                let z: f64 = StandardNormal.sample(rng);
                return self.lognormal_at(z);
            }
            Shape::Weibull | Shape::Beta | Shape::Empirical => {
                return self.at_unit(unit(rng));
            }
        };
        v + self.mean_shift
    }

    /// Draw one value as [`Dist::sample`] does, and carry the row of a resampled draw: an
    /// empirical input leaves its uniform in `row`; a joint one ([`Dist::joint`]) draws nothing
    /// and takes the value of `row`'s row.
    #[inline]
    pub(crate) fn sample_row<R: Rng + ?Sized>(&self, rng: &mut R, row: &mut f64) -> f64 {
        if self.joint {
            self.at_unit(*row)
        } else if self.shape == Shape::Empirical {
            let u = unit(rng);
            *row = u;
            self.at_unit(u)
        } else {
            self.sample(rng)
        }
    }

    /// `loc + scale exp(s z)`.
    #[inline]
    fn lognormal_at(&self, z: f64) -> f64 {
        self.loc + self.scale * (self.args[0] * z).exp()
    }

    /// The inverse CDF at `p` of the shapes drawn from one uniform (Weibull, beta, empirical),
    /// with `q = 1 - p` given separately for the Weibull's upper tail.
    #[inline]
    fn quantile(&self, p: f64, q: f64) -> f64 {
        match self.shape {
            Shape::Weibull => self.loc + self.scale * (-q.ln()).powf(1.0 / self.args[0]),
            Shape::Beta => {
                let b = statrs::function::beta::inv_beta_reg(
                    self.args[0],
                    self.args[1],
                    p.clamp(0.0, 1.0),
                );
                self.mean_shift + self.half_width * (2.0 * b - 1.0)
            }
            Shape::Empirical => {
                let data = self.data.as_deref().unwrap_or(&[0.0]);
                let n = data.len();
                data[((p * n as f64) as usize).min(n - 1)]
            }
            _ => unreachable!("quantile of a shape not drawn from one uniform"),
        }
    }

    /// A draw of the shapes drawn from one uniform `u` in [0, 1).
    #[inline]
    fn at_unit(&self, u: f64) -> f64 {
        self.quantile(u, 1.0 - u)
    }

    /// The value whose CDF equals Phi(u): drives the distribution by a standard normal variate.
    pub fn from_standard_normal(&self, u: f64) -> f64 {
        let h = self.half_width;
        let n = Normal::standard();
        let v = match self.shape {
            Shape::Normal if !self.measured => u * h / self.sigma_level,
            Shape::Normal | Shape::Rayleigh => return u * self.normal_scale + self.loc,
            Shape::Lognormal => return self.lognormal_at(u),
            Shape::Weibull | Shape::Beta | Shape::Empirical => {
                return self.quantile(n.cdf(u), n.cdf(-u));
            }
            Shape::Uniform => h * (2.0 * n.cdf(u) - 1.0),
            Shape::Triangular => {
                let p = n.cdf(u);
                if p < 0.5 {
                    h * ((2.0 * p).sqrt() - 1.0)
                } else {
                    h * (1.0 - (2.0 * (1.0 - p)).sqrt())
                }
            }
            Shape::TruncatedNormal => {
                let lo = self.trunc_lo;
                let p = lo + (1.0 - 2.0 * lo) * n.cdf(u);
                (n.inverse_cdf(p) * h / self.sigma_level).clamp(-h, h)
            }
        };
        v + self.mean_shift
    }
}

impl Dist {
    /// Draw one value per lane of the four-sample pass, each lane from its own stream.
    #[inline(always)]
    pub(crate) fn sample4(&self, rng: &mut LaneRng) -> [f64; LANES] {
        let h = self.half_width;
        let v = match self.shape {
            Shape::Normal | Shape::Rayleigh => {
                return rng.normal4().map(|z| z * self.normal_scale + self.loc);
            }
            Shape::Lognormal => return rng.normal4().map(|z| self.lognormal_at(z)),
            Shape::Weibull | Shape::Beta | Shape::Empirical => {
                return rng.unit4().map(|u| self.at_unit(u));
            }
            Shape::Uniform => rng.unit4().map(|u| h * (2.0 * u - 1.0)),
            Shape::Triangular => {
                let (a, b) = (rng.unit4(), rng.unit4());
                std::array::from_fn(|l| h * (a[l] - b[l]))
            }
            Shape::TruncatedNormal => {
                let mut z = rng.normal4();
                for (l, z) in z.iter_mut().enumerate() {
                    while z.abs() > self.sigma_level {
                        *z = rng.normal_lane(l);
                    }
                }
                z.map(|z| z * self.normal_scale)
            }
        };
        v.map(|x| x + self.mean_shift)
    }
}

impl Dist {
    /// [`Dist::sample4`] carrying the rows of resampled draws, as [`Dist::sample_row`].
    #[inline(always)]
    pub(crate) fn sample4_row(&self, rng: &mut LaneRng, row: &mut [f64; LANES]) -> [f64; LANES] {
        if self.joint {
            row.map(|u| self.at_unit(u))
        } else if self.shape == Shape::Empirical {
            *row = rng.unit4();
            row.map(|u| self.at_unit(u))
        } else {
            self.sample4(rng)
        }
    }
}

/// A finite positive parameter, or the error naming it.
fn positive(x: f64, what: &str) -> Result<f64, DistError> {
    if x > 0.0 && x.is_finite() {
        Ok(x)
    } else {
        Err(DistError::BadShape(format!("{what} must be > 0, got {x}")))
    }
}

/// (mean, standard deviation) of `scale exp(s Z)`: scale e^(s^2/2), scale e^(s^2/2)
/// sqrt(e^(s^2) - 1).
pub(crate) fn lognormal_moments(s: f64, scale: f64) -> (f64, f64) {
    let m = scale * (0.5 * s * s).exp();
    (m, m * (s * s).exp_m1().sqrt())
}

/// (mean, standard deviation) of a Weibull of shape k and scale lambda: lambda G(1 + 1/k),
/// lambda sqrt(G(1 + 2/k) - G(1 + 1/k)^2).
pub(crate) fn weibull_moments(k: f64, lambda: f64) -> (f64, f64) {
    use statrs::function::gamma::gamma;
    let g1 = gamma(1.0 + 1.0 / k);
    let g2 = gamma(1.0 + 2.0 / k);
    (lambda * g1, lambda * (g2 - g1 * g1).max(0.0).sqrt())
}

/// A uniform number in [0, 1) from 53 random bits.
#[inline]
fn unit<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;

    fn moments(d: &Dist, n: usize) -> (f64, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let xs: Vec<f64> = (0..n).map(|_| d.sample(&mut rng)).collect();
        let m = xs.iter().sum::<f64>() / n as f64;
        let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
        (m, v.sqrt())
    }

    /// Half-width of the closed-form cases, m.
    const H: f64 = 0.3e-3;

    /// (shape, sigma level, known sigma) for a half-width `H`: normal h/3, uniform h/sqrt(3),
    /// triangular h/sqrt(6), truncated normal at 2 sigma:
    /// sigma * sqrt(1 - 2*2*phi(2)/(2 Phi(2)-1)) = 0.87962 sigma.
    fn closed_form_cases() -> [(Shape, f64, f64); 4] {
        [
            (Shape::Normal, 3.0, H / 3.0),
            (Shape::Uniform, 3.0, H / 3f64.sqrt()),
            (Shape::Triangular, 3.0, H / 6f64.sqrt()),
            (Shape::TruncatedNormal, 2.0, H / 2.0 * 0.879_626),
        ]
    }

    #[test]
    fn sigmas_match_closed_forms_and_samples() {
        let n = 200_000;
        let h = H;
        for (shape, level, sigma) in closed_form_cases() {
            let d = Dist::new(shape, h, level, 0.01e-3).unwrap();
            assert!(
                (d.sigma() - sigma).abs() < 1e-6 * sigma,
                "{shape:?}: {} vs {sigma}",
                d.sigma()
            );
            let (m, s) = moments(&d, n);
            // MC error of the mean sigma/sqrt(n) = 0.0022 sigma; of sigma about 0.0016 sigma.
            assert!(
                (m - 0.01e-3).abs() < 5.0 * sigma / (n as f64).sqrt(),
                "{shape:?} mean {m}"
            );
            assert!(
                (s - sigma).abs() < 0.01 * sigma,
                "{shape:?} sigma {s} vs {sigma}"
            );
        }
    }

    #[test]
    fn four_lane_draws_match_the_closed_form_sigmas() {
        // The four-lane sampler of the Monte Carlo against the same closed forms: mean shift,
        // sigma, and the support [-h, h] of the bounded shapes; 4 x 65536 draws per shape.
        let mut rng = LaneRng::from_rng(&mut ChaCha8Rng::seed_from_u64(8));
        for (shape, level, sigma) in closed_form_cases() {
            let d = Dist::new(shape, H, level, 0.01e-3).unwrap();
            let xs: Vec<f64> = (0..65536).flat_map(|_| d.sample4(&mut rng)).collect();
            let n = xs.len() as f64;
            let m = xs.iter().sum::<f64>() / n;
            let s = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            assert!(
                (m - 0.01e-3).abs() < 5.0 * sigma / n.sqrt(),
                "{shape:?} mean {m}"
            );
            // The sigma's MC error is below 0.0014 sigma for these shapes (n = 262144).
            assert!(
                (s - sigma).abs() < 0.01 * sigma,
                "{shape:?} sigma {s} vs {sigma}"
            );
            if shape != Shape::Normal {
                let (lo, hi) = d.worst_case();
                assert!(
                    xs.iter().all(|x| (lo..=hi).contains(x)),
                    "{shape:?} support"
                );
            }
        }
    }

    #[test]
    fn inverse_cdf_maps_quantiles() {
        let h = 1.0;
        // u = 0 is the median of every symmetric shape.
        for shape in [
            Shape::Normal,
            Shape::Uniform,
            Shape::Triangular,
            Shape::TruncatedNormal,
        ] {
            let d = Dist::new(shape, h, 3.0, 0.0).unwrap();
            assert!(d.from_standard_normal(0.0).abs() < 1e-12, "{shape:?}");
        }
        // Uniform: Phi(1) = 0.841345 -> 2*0.841345-1 = 0.682689.
        let d = Dist::new(Shape::Uniform, h, 3.0, 0.0).unwrap();
        assert!((d.from_standard_normal(1.0) - 0.682_689_5).abs() < 1e-6);
        // Triangular CDF at x = 0.5 is 1 - (1-0.5)^2/2 = 0.875: u = Phi^-1(0.875) = 1.150349.
        let d = Dist::new(Shape::Triangular, h, 3.0, 0.0).unwrap();
        assert!((d.from_standard_normal(1.150_349_4) - 0.5).abs() < 1e-6);
        // Truncated normal stays inside the zone for any u.
        let d = Dist::new(Shape::TruncatedNormal, h, 2.0, 0.0).unwrap();
        assert!(d.from_standard_normal(8.0) <= h && d.from_standard_normal(-8.0) >= -h);
    }

    #[test]
    fn skewed_shapes_keep_the_zone_moments_and_have_their_skew() {
        // Lognormal and Weibull in a zone: mean = mean shift, sigma = h / level; skewness
        // (e^(s^2) + 2) sqrt(e^(s^2) - 1) for the lognormal (s = 0.4: 1.3219) and, for the
        // Weibull of k = 1.5, (G3 - 3 G1 G2 + 2 G1^3) / (G2 - G1^2)^1.5 = 1.0720.
        let n = 400_000;
        let shift = 0.01e-3;
        for (shape, arg, skew) in [
            (Shape::Lognormal, 0.4, 1.3219),
            (Shape::Weibull, 1.5, 1.0720),
        ] {
            let d = Dist::with_args(shape, H, 3.0, shift, [arg, 0.0]).unwrap();
            assert!((d.sigma() - H / 3.0).abs() < 1e-12 * H, "{shape:?}");
            assert!((d.mean() - shift).abs() < 1e-15, "{shape:?}");
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let xs: Vec<f64> = (0..n).map(|_| d.sample(&mut rng)).collect();
            let m = xs.iter().sum::<f64>() / n as f64;
            let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64;
            let g = xs.iter().map(|x| (x - m).powi(3)).sum::<f64>() / n as f64 / v.powf(1.5);
            assert!(
                (m - shift).abs() < 5.0 * H / 3.0 / (n as f64).sqrt(),
                "{shape:?} {m}"
            );
            assert!((v.sqrt() / (H / 3.0) - 1.0).abs() < 0.01, "{shape:?}");
            assert!((g - skew).abs() < 0.05, "{shape:?} skew {g}");
            // The inverse CDF at u = 0 is the median: lognormal loc + scale; Weibull
            // loc + lambda ln(2)^(1/k).
            let (scale, loc) = d.scale_loc();
            let median = if shape == Shape::Lognormal {
                loc + scale
            } else {
                loc + scale * 2f64.ln().powf(1.0 / arg)
            };
            assert!((d.from_standard_normal(0.0) - median).abs() < 1e-12 * H);
        }
        // Beta(2, 5) over [-h, h]: mean -h + 2h (2/7), sigma 2h sqrt(10 / (49 * 8)).
        let d = Dist::with_args(Shape::Beta, H, 3.0, 0.0, [2.0, 5.0]).unwrap();
        assert!((d.mean() - (-H + 2.0 * H * 2.0 / 7.0)).abs() < 1e-15);
        assert!((d.sigma() - 2.0 * H * (10.0f64 / 392.0).sqrt()).abs() < 1e-15);
        let mut rng = LaneRng::from_rng(&mut ChaCha8Rng::seed_from_u64(10));
        let xs: Vec<f64> = (0..50_000).flat_map(|_| d.sample4(&mut rng)).collect();
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        assert!((m - d.mean()).abs() < 5.0 * d.sigma() / (xs.len() as f64).sqrt());
        assert!(xs.iter().all(|x| x.abs() <= H));
        // Beta(1, 1) is the uniform.
        let b = Dist::with_args(Shape::Beta, H, 3.0, 0.0, [1.0, 1.0]).unwrap();
        let u = Dist::new(Shape::Uniform, H, 3.0, 0.0).unwrap();
        assert!((b.sigma() - u.sigma()).abs() < 1e-15);
        assert!((b.from_standard_normal(0.7) - u.from_standard_normal(0.7)).abs() < 1e-12 * H);
    }

    #[test]
    fn rayleigh_puts_the_normals_fraction_outside_the_circular_zone() {
        // Each axis normal with sigma s: the radius is Rayleigh, P(r > h) = exp(-h^2 / 2 s^2),
        // set to 2 Phi(-3) = 0.0026998: s = h / 3.4393.
        let d = Dist::new(Shape::Rayleigh, H, 3.0, 0.0).unwrap();
        assert!((d.sigma() - H / 3.439_3).abs() < 1e-4 * d.sigma());
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let n = 400_000;
        let out = (0..n)
            .filter(|_| d.sample(&mut rng).hypot(d.sample(&mut rng)) > H)
            .count() as f64
            / n as f64;
        // Binomial error sqrt(0.0027 / 400000) = 0.00008.
        assert!((out - 0.0027).abs() < 0.0004, "{out}");
    }

    #[test]
    fn empirical_draws_resample_the_data() {
        let data = [0.3, -0.1, 0.2, 0.0, 0.1];
        let d = Dist::empirical(1.0, 0.0, &data).unwrap();
        assert!((d.mean() - 0.1).abs() < 1e-15);
        // Population variance: (0.04 + 0.04 + 0.01 + 0.01 + 0) / 5 = 0.02.
        assert!((d.sigma() - 0.02f64.sqrt()).abs() < 1e-15);
        let mut rng = LaneRng::from_rng(&mut ChaCha8Rng::seed_from_u64(13));
        let xs: Vec<f64> = (0..10_000).flat_map(|_| d.sample4(&mut rng)).collect();
        assert!(xs.iter().all(|x| data.contains(x)));
        assert_eq!(d.worst_case(), (-1.0, 1.0));
        // The inverse CDF: the median of the sorted data at u = 0.
        assert_eq!(d.from_standard_normal(0.0), 0.1);
        assert!(d.with_half_width(2.0).is_err());
    }

    #[test]
    fn bad_parameters_are_rejected() {
        assert!(Dist::new(Shape::Normal, -1.0, 3.0, 0.0).is_err());
        assert!(Dist::new(Shape::Normal, 1.0, 0.0, 0.0).is_err());
        // The sigma level's range, both ends included, and the tiny and huge levels beyond it
        // (a truncated normal at 1e-300 sigma would reject without end).
        for bad in [1e-300, 0.49, 10.01, 1e300, f64::NAN, f64::INFINITY] {
            for shape in [Shape::Normal, Shape::TruncatedNormal] {
                assert!(matches!(
                    Dist::new(shape, 1.0, bad, 0.0),
                    Err(DistError::BadSigmaLevel(_))
                ));
            }
        }
        assert!(Dist::new(Shape::TruncatedNormal, 1.0, 0.5, 0.0).is_ok());
        assert!(Dist::new(Shape::Normal, 1.0, 10.0, 0.0).is_ok());
        assert!(Dist::new(Shape::Normal, f64::NAN, 3.0, 0.0).is_err());
        assert!(
            Shape::parse("gaussian")
                .unwrap_err()
                .contains("valid: normal")
        );
    }
}
