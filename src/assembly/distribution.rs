//! Sampling distributions of tolerances and variation sources: validated parameter objects.
//!
//! A tolerance of half-width `h` (e.g. `+/-0.1 mm`, or a position zone of diameter `2h`) is
//! sampled as one of: normal with `h` = `sigma_level` standard deviations (default 3); uniform
//! on `[-h, h]`; symmetric triangular on `[-h, h]`; normal truncated at `+/-h`; each shifted by
//! an optional mean shift. Every distribution can also be driven by a standard normal variate
//! `u` through its inverse CDF (`from_standard_normal`), which is how the rare-event estimators
//! see the model.

use rand::Rng;

use super::lanerng::{LANES, LaneRng};
use rand_distr::{Distribution as _, StandardNormal};
use statrs::distribution::{ContinuousCDF, Normal};

crate::choices::choices! {
    /// The shape of a distribution (`dist` in a file).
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
    }
}

impl Shape {
    /// Parse a file spelling, listing the valid ones on failure.
    pub fn parse(s: &str) -> Result<Shape, String> {
        Shape::from_name(s).ok_or_else(|| {
            format!(
                "unknown distribution `{s}`; valid: {}",
                Shape::NAMES.join(", ")
            )
        })
    }
}

/// A validated distribution: a shape, a half-width, a sigma level and a mean shift.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Dist {
    shape: Shape,
    half_width: f64,
    sigma_level: f64,
    mean_shift: f64,
    /// Precomputed Phi(-level) for the truncated normal.
    trunc_lo: f64,
    /// Standard deviation of the untruncated normal, `half_width / sigma_level` (one
    /// multiplication per normal draw instead of a division).
    normal_scale: f64,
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
}

impl Dist {
    /// A distribution of half-width `h >= 0` (SI units of the quantity).
    pub fn new(
        shape: Shape,
        half_width: f64,
        sigma_level: f64,
        mean_shift: f64,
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
        Ok(Dist {
            shape,
            half_width,
            sigma_level,
            mean_shift,
            trunc_lo: n.cdf(-sigma_level),
            normal_scale: half_width / sigma_level,
        })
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
        Dist::new(self.shape, half_width, self.sigma_level, self.mean_shift)
    }

    /// Standard deviation of the untruncated normal, `half_width / sigma_level`, SI: what a
    /// normal draw multiplies its standard variate by.
    pub(crate) fn normal_scale(&self) -> f64 {
        self.normal_scale
    }

    /// Mean shift, SI.
    pub fn mean_shift(&self) -> f64 {
        self.mean_shift
    }

    /// Standard deviation, SI.
    pub fn sigma(&self) -> f64 {
        let h = self.half_width;
        match self.shape {
            Shape::Normal => h / self.sigma_level,
            Shape::Uniform => h / 3f64.sqrt(),
            Shape::Triangular => h / 6f64.sqrt(),
            Shape::TruncatedNormal => {
                // Variance of a standard normal truncated to [-a, a]: 1 - 2 a phi(a) / (2 Phi(a) - 1).
                let a = self.sigma_level;
                let phi = (-0.5 * a * a).exp() / (2.0 * std::f64::consts::PI).sqrt();
                let z = 1.0 - 2.0 * self.trunc_lo;
                (h / a) * (1.0 - 2.0 * a * phi / z).sqrt()
            }
        }
    }

    /// Mean, SI.
    pub fn mean(&self) -> f64 {
        self.mean_shift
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
            Shape::Normal => {
                let z: f64 = StandardNormal.sample(rng);
                z * self.normal_scale
            }
            Shape::Uniform => h * (2.0 * unit(rng) - 1.0),
            Shape::Triangular => h * (unit(rng) - unit(rng)),
            Shape::TruncatedNormal => loop {
                let z: f64 = StandardNormal.sample(rng);
                if z.abs() <= self.sigma_level {
                    break z * self.normal_scale;
                }
            },
        };
        v + self.mean_shift
    }

    /// The value whose CDF equals Phi(u): drives the distribution by a standard normal variate.
    pub fn from_standard_normal(&self, u: f64) -> f64 {
        let h = self.half_width;
        let n = Normal::standard();
        let v = match self.shape {
            Shape::Normal => u * h / self.sigma_level,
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
            Shape::Normal => rng.normal4().map(|z| z * self.normal_scale),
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
