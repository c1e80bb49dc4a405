//! Actuator force limits: one per actuator. An actuator stalls when its force exceeds its own
//! limit, and the flap jams when any actuator stalls.
//!
//! With one limit for every actuator, the jam is the largest force over the actuators above
//! that limit (the paper's criterion). Actuators of different rating (an outboard actuator
//! smaller than the inboard one) each carry their own limit; the jam is then any actuator above
//! its own, and the continuous measure of it is the utilisation, the largest force-to-limit
//! ratio over the actuators and the stroke (above 1: jammed).

use super::dims::PerActuator;
use super::sample::SolveSummary;

/// The force limit of each actuator, N (positive, finite; validated with the mechanism).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorLimits(PerActuator);

impl ActuatorLimits {
    /// The same limit for each of `actuators` actuators.
    pub fn uniform(actuators: usize, limit_n: f64) -> ActuatorLimits {
        ActuatorLimits(PerActuator::filled(actuators, limit_n))
    }

    /// One limit per actuator, in actuator order.
    pub fn per_actuator(limits_n: &[f64]) -> ActuatorLimits {
        ActuatorLimits(PerActuator::from_slice(limits_n))
    }

    /// The limits, N, in actuator order.
    pub fn as_slice(&self) -> &[f64] {
        self.0.as_slice()
    }

    /// Number of actuators.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there are no actuators.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The largest limit, N (the only one when they are all equal).
    pub fn largest(&self) -> f64 {
        self.as_slice().iter().copied().fold(0.0, f64::max)
    }

    /// The common limit when every actuator has the same one.
    pub fn common(&self) -> Option<f64> {
        let s = self.as_slice();
        let first = *s.first()?;
        s.iter().all(|&l| l == first).then_some(first)
    }

    /// Whether each actuator has a limit of its own (not all equal).
    pub fn differ(&self) -> bool {
        !self.is_empty() && self.common().is_none()
    }

    /// Whether the sample jams: with one common limit, the largest |force| above it; otherwise
    /// any actuator's largest |force| above its own limit.
    #[inline]
    pub fn jams(&self, s: &SolveSummary) -> bool {
        match self.common() {
            Some(l) => s.jams(l),
            None => s
                .per_actuator_max_n
                .iter()
                .zip(self.as_slice())
                .any(|(f, l)| f > l),
        }
    }

    /// The largest force-to-limit ratio over the actuators (1 at the limit); NaN when a force is.
    #[inline]
    pub fn utilisation(&self, s: &SolveSummary) -> f64 {
        let mut u = f64::NEG_INFINITY;
        for (f, l) in s.per_actuator_max_n.iter().zip(self.as_slice()) {
            let r = f / l;
            if r.is_nan() {
                return f64::NAN;
            }
            u = u.max(r);
        }
        u
    }

    /// The limits scaled so that the largest is `largest_n`, their ratios kept (one common
    /// limit becomes `largest_n` exactly).
    pub fn scaled_to(&self, largest_n: f64) -> ActuatorLimits {
        match self.common() {
            Some(_) => ActuatorLimits::uniform(self.len(), largest_n),
            None => {
                let f = largest_n / self.largest();
                ActuatorLimits(self.0.map(|l| l * f))
            }
        }
    }

    /// The limits in words: "5.000 kN" for a common one, "4.000 / 5.000 kN (actuators 1 / 2)"
    /// otherwise.
    pub fn words(&self) -> String {
        match self.common() {
            Some(l) => format!("{:.3} kN", l / 1e3),
            None => format!(
                "{} kN (actuators {})",
                self.as_slice()
                    .iter()
                    .map(|l| format!("{:.3}", l / 1e3))
                    .collect::<Vec<_>>()
                    .join(" / "),
                (1..=self.len())
                    .map(|a| a.to_string())
                    .collect::<Vec<_>>()
                    .join(" / ")
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(forces: &[f64]) -> SolveSummary {
        let max = forces.iter().copied().fold(0.0, f64::max);
        SolveSummary {
            max_actuator_force_n: max,
            max_actuator: 0,
            max_step: 0,
            max_stroke_m: 0.0,
            per_actuator_max_n: PerActuator::from_slice(forces),
            per_roller_max_n: crate::mechanism::PerRoller::zeros(1),
            fallback_steps: 0,
            contact_iterations: 0,
        }
    }

    #[test]
    fn a_common_limit_judges_the_largest_force() {
        let l = ActuatorLimits::uniform(2, 5e3);
        assert_eq!(l.common(), Some(5e3));
        assert!(!l.differ());
        assert!(!l.jams(&summary(&[4e3, 5e3])));
        assert!(l.jams(&summary(&[4e3, 5.001e3])));
        assert_eq!(l.utilisation(&summary(&[4e3, 2.5e3])), 0.8);
        assert_eq!(l.scaled_to(3e3), ActuatorLimits::uniform(2, 3e3));
        assert_eq!(l.words(), "5.000 kN");
    }

    #[test]
    fn own_limits_judge_each_actuator_against_its_own() {
        // Actuator 2 is rated 4 kN: 4.5 kN on it jams although it is below actuator 1's 5 kN,
        // and 4.9 kN on actuator 1 does not.
        let l = ActuatorLimits::per_actuator(&[5e3, 4e3]);
        assert!(l.differ());
        assert_eq!(l.largest(), 5e3);
        assert!(l.jams(&summary(&[1e3, 4.5e3])));
        assert!(!l.jams(&summary(&[4.9e3, 3.9e3])));
        // Utilisation: max(4.9/5, 3.9/4) = 0.98 (above 1 exactly when it jams).
        assert!((l.utilisation(&summary(&[4.9e3, 3.9e3])) - 0.98).abs() < 1e-15);
        assert!(l.utilisation(&summary(&[1e3, 4.5e3])) > 1.0);
        let s = l.scaled_to(2.5e3);
        assert_eq!(s.as_slice(), &[2.5e3, 2e3]);
        assert_eq!(l.words(), "5.000 / 4.000 kN (actuators 1 / 2)");
    }
}
