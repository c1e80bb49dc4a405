//! Section 8 of the report, the design procedure: the sweep of the paper's Fig. 6 with the
//! allowable misalignment per stiffness scale.

use super::*;

/// Section 8.
#[derive(Serialize)]
pub(super) struct DesignView {
    pub(super) intro: String,
    pub(super) svg: String,
    pub(super) caption: String,
    pub(super) scale: String,
    pub(super) allowable: Vec<AllowRow>,
    pub(super) study: Vec<QuantileRow>,
    pub(super) overlay_note: String,
}

/// Allowable misalignment for one limit.
#[derive(Serialize)]
pub(super) struct AllowRow {
    pub(super) limit: String,
    pub(super) value: String,
}

/// Quantiles of one measure.
#[derive(Serialize)]
pub(super) struct QuantileRow {
    pub(super) name: String,
    pub(super) unit: String,
    pub(super) q00135: String,
    pub(super) q50: String,
    pub(super) q99865: String,
}

/// The allowable misalignment of a boundary at stiffness scale `k`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Allowable {
    /// Solved, rad (linear between the neighbouring solved points).
    Rad(f64),
    /// Even aligned tracks exceed the limit.
    JamsAligned,
    /// The limit is not reached in the swept range (rad: the range end).
    Beyond(f64),
    /// `k` is outside the swept stiffness range.
    OutOfRange,
}

/// Reads boundary `b` at stiffness scale `k`.
pub(super) fn allowable_at(b: &Boundary, k: f64) -> Allowable {
    let mut pts: Vec<_> = b
        .solved
        .iter()
        .filter(|p| p.stiffness_scale.is_finite())
        .collect();
    pts.sort_by(|a, b| a.stiffness_scale.total_cmp(&b.stiffness_scale));
    let of = |p: &crate::mechanism::sweep::BoundaryPoint| match p.status {
        BoundaryStatus::Solved => Allowable::Rad(p.max_misalign_rad),
        BoundaryStatus::JamsWhenAligned => Allowable::JamsAligned,
        BoundaryStatus::BeyondRange => Allowable::Beyond(p.max_misalign_rad),
    };
    for w in pts.windows(2) {
        let (a, z) = (w[0], w[1]);
        if k < a.stiffness_scale || k > z.stiffness_scale {
            continue;
        }
        let t = if z.stiffness_scale > a.stiffness_scale {
            (k - a.stiffness_scale) / (z.stiffness_scale - a.stiffness_scale)
        } else {
            0.0
        };
        return match (of(a), of(z)) {
            (Allowable::Rad(x), Allowable::Rad(y)) => Allowable::Rad(x + (y - x) * t),
            (near, far) => {
                if t <= 0.5 {
                    near
                } else {
                    far
                }
            }
        };
    }
    match pts.as_slice() {
        [only] if only.stiffness_scale == k => of(only),
        _ => Allowable::OutOfRange,
    }
}

pub(super) fn design(r: &StudyResult, s: &SweepResult, name: &str) -> DesignView {
    // The study's own samples on the chart: (stiffness scale, misalignment of the swept track),
    // when the sweep misaligns roller 1 as the coupled study's load case does.
    let overlay: Option<Vec<(f64, f64)>> = r.mechanism.as_ref().and_then(|m| {
        (s.settings.roller == 0 && !m.envelope.misalignment_samples.is_empty())
            .then(|| m.envelope.misalignment_samples.clone())
    });
    let limit = r.mechanism.as_ref().map(|m| m.actuator_limit_n);
    let bytes = crate::report::sweep::render_svg_with(s, name, limit, overlay.as_deref());
    let svg = String::from_utf8(bytes)
        .unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned());
    let scale = 1.0;
    let mut bounds: Vec<&Boundary> = s.boundaries.iter().collect();
    bounds.sort_by(|a, b| a.limit_n.total_cmp(&b.limit_n));
    let allowable = bounds
        .iter()
        .map(|b| AllowRow {
            limit: format!("{} kN", fmt::sig(b.limit_n / 1e3, 4)),
            value: match allowable_at(b, scale) {
                Allowable::Rad(t) => fmt::fixed(t.to_degrees(), 3),
                Allowable::JamsAligned => "0: jams even when aligned".to_string(),
                Allowable::Beyond(t) => format!("above {}", fmt::sig(t.to_degrees(), 3)),
                Allowable::OutOfRange => "n/a: outside the swept stiffness range".to_string(),
            },
        })
        .collect();
    let drivers: Vec<&str> = r
        .mechanism
        .as_ref()
        .map(|m| m.drivers.iter().map(|d| d.0.as_str()).collect())
        .unwrap_or_default();
    let study = r
        .measures
        .iter()
        .enumerate()
        .filter(|&(i, _)| !is_interference(r, i))
        .map(|(_, m)| m)
        .filter(|m| {
            m.unit == "deg"
                || ((m.unit.is_empty() || m.unit == "1") && drivers.contains(&m.name.as_str()))
        })
        .map(|m| {
            let d = Disp::of(m);
            let c = &m.mc.capability;
            QuantileRow {
                name: m.name.clone(),
                unit: d.unit_text(),
                q00135: d.v(c.q00135),
                q50: d.v(c.q50),
                q99865: d.v(c.q99865),
            }
        })
        .collect();
    DesignView {
        intro: format!(
            "The paper's design procedure (section 5, Fig. 6): the max actuator force over the \
             stroke on a grid of track misalignment at roller {} and panel stiffness scale, \
             and the exact boundary at each actuator limit (below it the flap operates, above \
             it it jams). The allowable misalignment is the specification limit the tolerance \
             study has to meet.",
            s.settings.roller + 1
        ),
        svg,
        caption: "Heatmap: max actuator force of the grid; lines: the boundaries solved by \
                  bisection, one per actuator limit, each named at its right end; markers on \
                  them: what interpolating the grid would give; hatched: above the boundary of \
                  the limit the study uses, where the flap jams."
            .to_string(),
        scale: fmt::sig(scale, 3),
        allowable,
        study,
        overlay_note: match &overlay {
            Some(v) => format!(
                "The dots are the first {} samples of the study: panel stiffness scale against the \
                 misalignment of track 1 (assembly tolerances plus the in-flight load case), the \
                 solver's own inputs. Compare with the allowable misalignment above.",
                v.len()
            ),
            None => "The study's samples are not drawn: the sweep misaligns another roller than the \
                     study's load case, or the study has no coupled mechanism. Compare the allowable \
                     misalignment with the quantiles of the study's angles above."
                .to_string(),
        },
    }
}
