//! Random draws for the four-sample pass: four independent streams side by side, and the
//! standard normal by the ziggurat method, four lanes at a time.
//!
//! Why: drawing the ~100 inputs of a sample one by one through ChaCha8 and rand_distr's
//! ziggurat cost ~60 instructions per value, as much as the whole four-lane geometry. Here each
//! lane is a xoshiro256++ stream (Blackman and Vigna 2021: 256-bit state, passes BigCrush and
//! PractRand; the four states are filled from the batch's ChaCha8 stream, so they are as
//! independent as 1024 ChaCha8 output bits); the four generators step together in vector
//! registers, and a ziggurat draw of all four lanes is a few vector instructions when no lane is
//! rejected (about 95 % of the time; a rejected lane continues on its own stream).
//!
//! The ziggurat is Marsaglia and Tsang's (2000, J. Stat. Softw. 5(8)) with 256 layers and
//! Doornik's (2005) symmetric variant: one 64-bit draw gives the layer (low 8 bits) and a
//! uniform in [-1, 1) (top 52 bits); x = u X[i] is accepted when |x| < X[i+1] (the rectangle
//! under the curve), otherwise by comparing a uniform height with the density in the wedge, or,
//! in the base layer, drawn from the tail beyond R by Marsaglia's exponential method. Tables are
//! computed from R and V (the common area of the layers) by the usual recurrence.

use std::sync::OnceLock;

use rand::Rng;

/// Lanes per pass.
pub const LANES: usize = 4;

/// Four xoshiro256++ generators, state word-major (`s[word][lane]`).
#[derive(Debug, Clone)]
pub struct LaneRng {
    s: [[u64; LANES]; 4],
}

impl LaneRng {
    /// Four streams seeded from `rng` (16 draws). A lane whose state came out all zero (the one
    /// state xoshiro cannot leave; probability 2^-256) gets a fixed non-zero word.
    pub fn from_rng<R: Rng + ?Sized>(rng: &mut R) -> Self {
        let mut s = [[0u64; LANES]; 4];
        for lane in 0..LANES {
            for w in &mut s {
                w[lane] = rng.next_u64();
            }
            if s.iter().all(|w| w[lane] == 0) {
                s[0][lane] = 0x9e37_79b9_7f4a_7c15;
            }
        }
        Self { s }
    }

    /// The next output of every lane.
    #[inline(always)]
    pub fn next4(&mut self) -> [u64; LANES] {
        let [s0, s1, s2, s3] = &mut self.s;
        let mut out = [0u64; LANES];
        for l in 0..LANES {
            out[l] = s0[l]
                .wrapping_add(s3[l])
                .rotate_left(23)
                .wrapping_add(s0[l]);
            let t = s1[l] << 17;
            s2[l] ^= s0[l];
            s3[l] ^= s1[l];
            s1[l] ^= s2[l];
            s0[l] ^= s3[l];
            s2[l] ^= t;
            s3[l] = s3[l].rotate_left(45);
        }
        out
    }

    /// The next output of lane `l` alone.
    #[inline]
    pub fn next_lane(&mut self, l: usize) -> u64 {
        let s = &mut self.s;
        let out = s[0][l]
            .wrapping_add(s[3][l])
            .rotate_left(23)
            .wrapping_add(s[0][l]);
        let t = s[1][l] << 17;
        s[2][l] ^= s[0][l];
        s[3][l] ^= s[1][l];
        s[1][l] ^= s[2][l];
        s[0][l] ^= s[3][l];
        s[2][l] ^= t;
        s[3][l] = s[3][l].rotate_left(45);
        out
    }

    /// A uniform in [0, 1) per lane (53 bits).
    #[inline(always)]
    pub fn unit4(&mut self) -> [f64; LANES] {
        self.next4().map(unit)
    }

    /// A standard normal per lane.
    #[inline(always)]
    pub fn normal4(&mut self) -> [f64; LANES] {
        let z = ziggurat();
        let bits = self.next4();
        let mut x = [0.0; LANES];
        let mut rejected = false;
        for l in 0..LANES {
            let (i, u) = layer(bits[l]);
            x[l] = u * z.x[i];
            rejected |= x[l].abs() >= z.x[i + 1];
        }
        if rejected {
            for l in 0..LANES {
                let (i, u) = layer(bits[l]);
                if x[l].abs() >= z.x[i + 1] {
                    x[l] = self.normal_slow(l, i, u, z);
                }
            }
        }
        x
    }

    /// A standard normal for lane `l` alone.
    pub fn normal_lane(&mut self, l: usize) -> f64 {
        let z = ziggurat();
        let (i, u) = layer(self.next_lane(l));
        let x = u * z.x[i];
        if x.abs() < z.x[i + 1] {
            x
        } else {
            self.normal_slow(l, i, u, z)
        }
    }

    /// Finishes a draw of lane `l` whose rectangle test failed at layer `i` with uniform `u`.
    #[cold]
    fn normal_slow(&mut self, l: usize, mut i: usize, mut u: f64, z: &Ziggurat) -> f64 {
        loop {
            let x = u * z.x[i];
            if x.abs() < z.x[i + 1] {
                return x;
            }
            if i == 0 {
                // The tail beyond R (Marsaglia 1964): x = -ln(U1) / R until -2 ln(U2) >= x^2.
                loop {
                    let a = -open_unit(self.next_lane(l)).ln() / ZIG_R;
                    let b = -open_unit(self.next_lane(l)).ln();
                    if 2.0 * b >= a * a {
                        return if u < 0.0 { -(ZIG_R + a) } else { ZIG_R + a };
                    }
                }
            }
            let h = unit(self.next_lane(l));
            if z.f[i + 1] + (z.f[i] - z.f[i + 1]) * h < (-0.5 * x * x).exp() {
                return x;
            }
            (i, u) = layer(self.next_lane(l));
        }
    }
}

/// Layer index (low 8 bits) and uniform in [-1, 1) (top 52 bits) of one draw.
#[inline(always)]
fn layer(bits: u64) -> (usize, f64) {
    let i = (bits & 0xff) as usize;
    let u = 2.0 * f64::from_bits((bits >> 12) | 0x3ff0_0000_0000_0000) - 3.0;
    (i, u)
}

/// A uniform in [0, 1) from the top 53 bits.
#[inline(always)]
fn unit(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A uniform in (0, 1] (for logarithms).
#[inline(always)]
fn open_unit(bits: u64) -> f64 {
    ((bits >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Start of the tail of the 256-layer normal ziggurat (Marsaglia and Tsang 2000), as published.
#[allow(clippy::excessive_precision)]
const ZIG_R: f64 = 3.654_152_885_361_008_8;
/// Area of each layer (and of the base strip with its tail), same source.
const ZIG_V: f64 = 0.004_928_673_233_99;

/// Layer edges `x[0..=256]` (x[0] = V / f(R) is the base strip's pseudo-width, x[1] = R,
/// x[256] = 0) and the density at them, `f[i] = exp(-x[i]^2 / 2)`.
#[derive(Debug)]
struct Ziggurat {
    x: [f64; 257],
    f: [f64; 257],
}

fn ziggurat() -> &'static Ziggurat {
    static TABLES: OnceLock<Ziggurat> = OnceLock::new();
    TABLES.get_or_init(|| {
        let pdf = |x: f64| (-0.5 * x * x).exp();
        let mut x = [0.0; 257];
        x[0] = ZIG_V / pdf(ZIG_R);
        x[1] = ZIG_R;
        for i in 1..256 {
            // Layer i spans [x[i+1], x[i]] in x and [f(x[i]), f(x[i+1])] in height, area V.
            let h = ZIG_V / x[i] + pdf(x[i]);
            x[i + 1] = if i == 255 || h >= 1.0 {
                0.0
            } else {
                (-2.0 * h.ln()).sqrt()
            };
        }
        let f = x.map(pdf);
        Ziggurat { x, f }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;
    use statrs::distribution::{ContinuousCDF, Normal};

    #[test]
    fn xoshiro_matches_the_reference_sequence() {
        // Reference: xoshiro256plusplus.c (Blackman and Vigna), state {1, 2, 3, 4}; the first
        // outputs are 41943041, 58720359, 3588806011781223, 3591011842654386.
        let mut g = LaneRng {
            s: [[1; LANES], [2; LANES], [3; LANES], [4; LANES]],
        };
        let want = [41943041u64, 58720359, 3588806011781223, 3591011842654386];
        for w in want {
            assert_eq!(g.next4(), [w; LANES]);
        }
        let mut h = LaneRng {
            s: [[1; LANES], [2; LANES], [3; LANES], [4; LANES]],
        };
        for w in want {
            assert_eq!(h.next_lane(2), w);
        }
    }

    #[test]
    fn tables_close_the_ziggurat() {
        let z = ziggurat();
        // Every layer has area V: x[i] (f[i+1] - f[i]) = V for the layers above the base.
        for i in 1..255 {
            let area = z.x[i] * (z.f[i + 1] - z.f[i]);
            assert!((area - ZIG_V).abs() < 1e-12, "layer {i}: area {area}");
        }
        // The top layer ends at the mode (the recurrence lands within rounding of 0).
        let top = ZIG_V / z.x[255] + z.f[255];
        assert!((top - 1.0).abs() < 1e-9, "top {top}");
        // Base strip plus tail: R f(R) + integral_R^inf f = V (Phi(-R) sqrt(2 pi) for the tail).
        let n = Normal::standard();
        let base = ZIG_R * z.f[1] + n.cdf(-ZIG_R) * (2.0 * std::f64::consts::PI).sqrt();
        assert!((base - ZIG_V).abs() < 1e-12, "base {base}");
    }

    #[test]
    fn normal_draws_follow_the_standard_normal() {
        let mut g = LaneRng::from_rng(&mut ChaCha8Rng::seed_from_u64(4));
        let n = 1 << 20;
        let mut v = Vec::with_capacity(n * LANES);
        for k in 0..n {
            if k % 7 == 0 {
                // The one-lane path draws from the same distribution.
                for l in 0..LANES {
                    v.push(g.normal_lane(l));
                }
            } else {
                v.extend(g.normal4());
            }
        }
        let m = v.len() as f64;
        let mean = v.iter().sum::<f64>() / m;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / m;
        let kurt = v.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / m / (var * var);
        // Standard errors: 1/sqrt(m) for the mean, sqrt(2/m) for the variance, sqrt(24/m) for
        // the kurtosis; 5 of them.
        assert!(mean.abs() < 5.0 / m.sqrt(), "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * (2.0 / m).sqrt(), "variance {var}");
        assert!(
            (kurt - 3.0).abs() < 5.0 * (24.0 / m).sqrt(),
            "kurtosis {kurt}"
        );
        // Kolmogorov-Smirnov against Phi: the 0.1 % critical value is 1.95 / sqrt(m).
        v.sort_by(f64::total_cmp);
        let phi = Normal::standard();
        let d = v
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let c = phi.cdf(x);
                (c - k as f64 / m).abs().max(((k + 1) as f64 / m - c).abs())
            })
            .fold(0.0, f64::max);
        assert!(d < 1.95 / m.sqrt(), "KS distance {d}");
        // Tails (the wedge and tail code paths): P(|z| > 3) and P(|z| > R) within 5 binomial
        // standard errors.
        for t in [3.0, ZIG_R] {
            let p = 2.0 * phi.cdf(-t);
            let count = v.iter().filter(|x| x.abs() > t).count() as f64;
            let se = (m * p * (1.0 - p)).sqrt();
            assert!(
                (count - m * p).abs() < 5.0 * se,
                "beyond {t}: {count} vs {}",
                m * p
            );
        }
    }

    #[test]
    fn lanes_are_uncorrelated_and_uniforms_are_uniform() {
        let mut g = LaneRng::from_rng(&mut ChaCha8Rng::seed_from_u64(5));
        let n = 1 << 18;
        let (mut s, mut s2, mut c01, mut c23) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..n {
            let u = g.unit4();
            assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
            s += u[0];
            s2 += u[0] * u[0];
            let z = g.normal4();
            c01 += z[0] * z[1];
            c23 += z[2] * z[3];
        }
        let m = n as f64;
        // Uniform: mean 1/2 (se sqrt(1/12 m)), second moment 1/3; lane products: mean 0, se 1/sqrt(m).
        assert!((s / m - 0.5).abs() < 5.0 * (1.0 / (12.0 * m)).sqrt());
        assert!((s2 / m - 1.0 / 3.0).abs() < 5.0 * (4.0 / (45.0 * m)).sqrt());
        assert!(
            (c01 / m).abs() < 5.0 / m.sqrt(),
            "lanes 0, 1 correlate: {}",
            c01 / m
        );
        assert!(
            (c23 / m).abs() < 5.0 / m.sqrt(),
            "lanes 2, 3 correlate: {}",
            c23 / m
        );
    }
}
