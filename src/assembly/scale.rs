//! Tightening or widening every tolerance at once: [`Assembly::scale_spreads`] multiplies each
//! random input's spread by a factor about its mean, so a study can show what part of a result
//! no tolerance can remove (the systematic part: nominals, mean shifts, a variation's nominal),
//! and [`Assembly::sync_tolerance_limits`] re-derives the values the loader computed from
//! tolerance limits after any edit of the inputs' distributions.

use super::distribution::DistError;
use super::model::{Assembly, Effect, MeasureKind};

/// Why the spreads cannot be scaled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScaleError {
    /// A factor that is not a finite number above zero.
    #[error(
        "the tolerance scale must be a finite number > 0 (1 keeps the file's tolerances, 0.5 halves every spread), got {0}"
    )]
    Factor(f64),
    /// A scaled spread the distribution refuses (e.g. it overflows).
    #[error("`{source_name}` scaled by {factor}: {error}")]
    Dist {
        /// The input's tolerance or variation source.
        source_name: String,
        /// The factor.
        factor: f64,
        /// What the distribution refused.
        error: DistError,
    },
}

impl Assembly {
    /// Multiply every random tolerance and variation spread by `k` about its mean: each
    /// input's half-width becomes `k` times the file's, with the same shape, sigma level and
    /// mean (so the same draws map to `mean + k (value - mean)`). Systematic values stay: the
    /// nominals, the mean shifts of asymmetric tolerances, each variation's nominal, the
    /// specification limits. Mating floats (the uniform drives of hole/pin and slot/pin
    /// clearance, [`Effect::Float`]) are geometry, not tolerances, and are not scaled. The
    /// values derived from tolerance limits follow ([`Assembly::sync_tolerance_limits`]): a
    /// position zone with a material-condition bonus is scaled with its size tolerance, so its
    /// whole deviation scales by `k`, and each pretension's roller minimum diameter moves to
    /// the scaled lower size limit. `k = 1` leaves the assembly untouched (the same bits).
    pub fn scale_spreads(&mut self, k: f64) -> Result<(), ScaleError> {
        if !(k > 0.0 && k.is_finite()) {
            return Err(ScaleError::Factor(k));
        }
        if k == 1.0 {
            return Ok(());
        }
        for input in &mut self.inputs {
            if matches!(input.effect, Effect::Float { .. }) {
                continue;
            }
            input.dist = input
                .dist
                .with_half_width(input.dist.half_width() * k)
                .map_err(|error| ScaleError::Dist {
                    source_name: input.source.clone(),
                    factor: k,
                    error,
                })?;
        }
        self.sync_tolerance_limits();
        Ok(())
    }

    /// Re-derive, from the inputs' distributions, every value the loader computed from a
    /// tolerance's limits: a position zone with a material-condition bonus (its zone diameter,
    /// twice its inputs' half-width, and its MMC/LMC size, a limit of the feature's size
    /// tolerance) and each pretension's roller minimum diameter (the roller's lower size
    /// limit). Call it after editing [`Assembly::inputs`]' distributions (a trade study's
    /// tolerance value, [`Assembly::scale_spreads`]); on an unedited assembly it reproduces the
    /// loader's values bit for bit.
    pub fn sync_tolerance_limits(&mut self) {
        // The limits (low, high) of a feature's size tolerance about its nominal size, from its
        // first size input as the loader takes them; none: the size is exact.
        let size_limits = |inputs: &[super::model::Input], feature: usize| {
            inputs
                .iter()
                .find(|i| i.effect == Effect::Size { feature })
                .map(|i| i.dist.worst_case())
                .unwrap_or((0.0, 0.0))
        };
        let bonus: Vec<(usize, f64, f64)> = self
            .inputs
            .iter()
            .enumerate()
            .filter_map(|(k, input)| match input.effect {
                Effect::PositionBonus { feature, sign, .. } => {
                    let (lo, hi) = size_limits(&self.inputs, feature);
                    // MMC of a hole and LMC of a pin are the low size limit (the bonus grows
                    // with the size, sign +1); the others the high one.
                    let limit = if sign > 0.0 { lo } else { hi };
                    Some((
                        k,
                        2.0 * input.dist.half_width(),
                        self.features[feature].size + limit,
                    ))
                }
                _ => None,
            })
            .collect();
        for (k, z, cond) in bonus {
            if let Effect::PositionBonus {
                zone,
                condition_size,
                ..
            } = &mut self.inputs[k].effect
            {
                *zone = z;
                *condition_size = cond;
            }
        }
        for (k, effect) in &mut self.derived.bonus {
            *effect = self.inputs[*k].effect;
        }
        for p in &mut self.pretension {
            if let MeasureKind::AssemblingDiameter { roller, .. } =
                self.measures[p.assembling_measure].kind
            {
                let (lo, _) = size_limits(&self.inputs, roller);
                p.roller_min_diameter = self.features[roller].size + lo;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn load(name: &str) -> Assembly {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("assemblies")
            .join(name);
        crate::input::load(&p)
            .expect("a shipped file")
            .assembly
            .expect("a tolerance model")
    }

    /// A plate on a base, located on its face and hole; the hole is 10 +0.1/-0 mm with a
    /// 0.2 mm position at MMC, measured along x from the base pin.
    const BONUS: &str = r#"
[assembly]
name = "bonus"

[[part]]
name = "base"
feature = [
  { name = "face", kind = "plane", origin = "0, 0, 0 mm", normal = [0, 0, 1] },
  { name = "pin", kind = "pin", origin = "0, 0, 0 mm", axis = [0, 0, 1], diameter = "8 mm" },
  { name = "pin2", kind = "pin", origin = "100, 0, 0 mm", axis = [0, 0, 1], diameter = "8 mm" },
]

[[part]]
name = "plate"
datums = ["face", "hole", "slot"]
feature = [
  { name = "face", kind = "plane", origin = "0, 0, 0 mm", normal = [0, 0, -1] },
  { name = "hole", kind = "hole", origin = "0, 0, 0 mm", axis = [0, 0, 1], diameter = "8 mm" },
  { name = "slot", kind = "slot", origin = "100, 0, 0 mm", axis = [0, 0, 1], direction = [1, 0, 0], width = "8 mm" },
  { name = "bore", kind = "hole", origin = "50, 0, 0 mm", axis = [0, 0, 1], diameter = "10 mm" },
]
tolerance = [
  { feature = "bore", kind = "size", plus = "0.1 mm", minus = "0 mm" },
  { feature = "bore", kind = "position", value = "0.2 mm", modifier = "mmc", datums = "A|B|C" },
]

[[move]]
kind = "fixed"
part = "base"

[[move]]
kind = "locate"
part = "plate"
onto = ["base.face", "base.pin", "base.pin2"]

[[measure]]
name = "bore_x"
kind = "distance"
from = "base.pin"
to = "plate.bore"
direction = [1, 0, 0]
"#;

    #[test]
    fn factor_one_and_bad_factors() {
        let a = load("fowler_flap.toml");
        let mut b = a.clone();
        b.scale_spreads(1.0).unwrap();
        for (x, y) in a.inputs.iter().zip(&b.inputs) {
            assert_eq!(x.dist, y.dist);
        }
        for k in [0.0, -0.5, f64::NAN, f64::INFINITY] {
            let e = b.clone().scale_spreads(k).unwrap_err().to_string();
            assert!(e.contains("finite number > 0"), "{k}: {e}");
        }
    }

    #[test]
    fn spreads_scale_about_the_mean_and_floats_stay() {
        let a = load("fowler_flap.toml");
        let mut b = a.clone();
        b.scale_spreads(0.25).unwrap();
        let mut floats = 0;
        for (x, y) in a.inputs.iter().zip(&b.inputs) {
            if matches!(x.effect, Effect::Float { .. }) {
                assert_eq!(x.dist, y.dist, "{}: a float is geometry", x.name);
                floats += 1;
                continue;
            }
            assert_eq!(y.dist.mean(), x.dist.mean(), "{}", x.name);
            assert_eq!(
                y.dist.half_width(),
                0.25 * x.dist.half_width(),
                "{}",
                x.name
            );
            assert!((y.dist.sigma() - 0.25 * x.dist.sigma()).abs() <= 1e-15 * x.dist.sigma());
        }
        assert!(floats > 0, "the flap locates on pins with clearance");
        // The roller fits' minimum diameter: 30 +0/-0.02 mm (mean 29.99 mm) -> 29.99 - 0.0025.
        for (p, q) in a.pretension.iter().zip(&b.pretension) {
            assert!((p.roller_min_diameter - 29.98e-3).abs() < 1e-15);
            assert!((q.roller_min_diameter - 29.9875e-3).abs() < 1e-15);
        }
        // The measures' nominals (every input at its mean) do not move.
        let mut sa = a.scratch();
        let mut sb = b.scratch();
        a.set_nominal(&mut sa);
        b.set_nominal(&mut sb);
        let (mut oa, mut ob) = (vec![0.0; a.measures.len()], vec![0.0; b.measures.len()]);
        a.evaluate(&mut sa, &mut oa).unwrap();
        b.evaluate(&mut sb, &mut ob).unwrap();
        assert_eq!(oa, ob);
    }

    #[test]
    fn an_mmc_position_scales_with_its_size_tolerance() {
        let a = crate::input::parse(Path::new("bonus.toml"), BONUS.to_string())
            .expect("valid")
            .assembly
            .unwrap();
        let k = 0.4;
        let mut b = a.clone();
        b.scale_spreads(k).unwrap();
        let bonus = |asm: &Assembly| {
            asm.inputs
                .iter()
                .find_map(|i| match i.effect {
                    Effect::PositionBonus {
                        zone,
                        condition_size,
                        ..
                    } => Some((zone, condition_size)),
                    _ => None,
                })
                .expect("an MMC input")
        };
        // The file: zone 0.2 mm, MMC size 10.0 mm (the hole's low limit). Scaled by 0.4 about
        // the mean size 10.05 mm: zone 0.08 mm, MMC 10.05 - 0.4 x 0.05 = 10.03 mm.
        let (z, c) = bonus(&a);
        assert!(
            (z - 0.2e-3).abs() < 1e-18 && (c - 10.0e-3).abs() < 1e-15,
            "{z} {c}"
        );
        let (z, c) = bonus(&b);
        assert!(
            (z - 0.08e-3).abs() < 1e-18 && (c - 10.03e-3).abs() < 1e-15,
            "{z} {c}"
        );
        // The same deviations drawn and mapped through k about their means move the bore by k
        // times as much, bonus included: the kernel reads the scaled zone and MMC size.
        let mut sa = a.scratch();
        let mut sb = b.scratch();
        a.set_nominal(&mut sa);
        b.set_nominal(&mut sb);
        let mut nominal = [0.0];
        a.evaluate(&mut sa, &mut nominal).unwrap();
        for (size_dev, pos_dev) in [(0.09e-3, 0.1e-3), (0.01e-3, -0.07e-3), (0.05e-3, 0.02e-3)] {
            for (i, input) in a.inputs.iter().enumerate() {
                let v = match input.effect {
                    Effect::Size { .. } => size_dev,
                    Effect::PositionBonus { axis: 0, .. } => pos_dev,
                    _ => input.dist.mean(),
                };
                let m = input.dist.mean();
                sa.values[i] = v;
                sb.values[i] = m + k * (v - m);
            }
            let (mut xa, mut xb) = ([0.0], [0.0]);
            a.evaluate(&mut sa, &mut xa).unwrap();
            b.evaluate(&mut sb, &mut xb).unwrap();
            // Independent value: size 10 + size_dev, bonus = size_dev above MMC, so the bore
            // moves by pos_dev (0.2 + size_dev) / 0.2.
            let want = pos_dev * (0.2e-3 + size_dev) / 0.2e-3;
            assert!(
                (xa[0] - nominal[0] - want).abs() < 1e-15,
                "{} {want}",
                xa[0]
            );
            assert!(
                (xb[0] - nominal[0] - k * want).abs() < 1e-15,
                "{} {}",
                xb[0] - nominal[0],
                k * want
            );
        }
    }

    #[test]
    fn syncing_an_unedited_assembly_changes_nothing() {
        let a = crate::input::parse(Path::new("bonus.toml"), BONUS.to_string())
            .expect("valid")
            .assembly
            .unwrap();
        let mut b = a.clone();
        b.sync_tolerance_limits();
        for (x, y) in a.inputs.iter().zip(&b.inputs) {
            assert_eq!(x.effect, y.effect);
        }
        let f = load("fowler_flap.toml");
        let mut g = f.clone();
        g.sync_tolerance_limits();
        for (p, q) in f.pretension.iter().zip(&g.pretension) {
            assert_eq!(
                p.roller_min_diameter.to_bits(),
                q.roller_min_diameter.to_bits()
            );
        }
    }
}
