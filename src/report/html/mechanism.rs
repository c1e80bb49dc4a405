//! Section 7 of the report, the mechanism: the force outputs, what drives the jam, the
//! actuator limits, and the sentences built from the actuator and roller names and counts.

use super::*;

/// Section 7.
#[derive(Serialize)]
pub(super) struct MechanismView {
    pub(super) summary: String,
    pub(super) envelope: String,
    pub(super) envelope_caption: String,
    pub(super) distribution: String,
    pub(super) distribution_caption: String,
    pub(super) exceedance: String,
    pub(super) exceedance_caption: String,
    pub(super) outputs: Vec<OutputRow>,
    pub(super) drivers: Vec<DriverRow>,
    pub(super) drivers_note: String,
}

/// One solver output.
#[derive(Serialize)]
pub(super) struct OutputRow {
    pub(super) name: String,
    pub(super) unit: String,
    pub(super) mean: String,
    pub(super) sigma: String,
    pub(super) q00135: String,
    pub(super) q50: String,
    pub(super) q99865: String,
    pub(super) max: String,
}

/// One jam driver.
#[derive(Serialize)]
pub(super) struct DriverRow {
    pub(super) name: String,
    pub(super) unit: String,
    pub(super) mean_all: String,
    pub(super) mean_jam: String,
    pub(super) shift: String,
    pub(super) correlation: String,
}

pub(super) fn mechanism(r: &StudyResult, m: &MechanismResult) -> MechanismView {
    let limit_kn = m.actuator_limit_n / 1e3;
    let c = &m.max_force.capability;
    let jam = &m.jam;
    let conf = fmt::percent(r.confidence);
    let limit_text = if m.own_limits() {
        format!(
            "Each actuator has its own limit ({}), and an actuator above its own limit jams the \
             flap",
            (0..m.actuator_limits_n.len())
                .map(|a| format!("actuator {} {} kN", a + 1, fmt::sig(m.limit_of(a) / 1e3, 4)))
                .collect::<Vec<_>>()
                .join(", ")
        )
    } else {
        format!("Actuator limit {} kN per actuator", fmt::sig(limit_kn, 4))
    };
    let summary = format!(
        "Every sample's track angles, roller offsets and clearances and panel stiffness scale \
         go through the force solver over {} stroke steps. {limit_text}; \
         max actuator force over the stroke: mean {} kN, 99.865 % quantile {} kN, largest {} kN.",
        m.stroke_steps,
        fmt::sig(c.mean / 1e3, 4),
        fmt::sig(c.q99865 / 1e3, 4),
        fmt::sig(c.max / 1e3, 4)
    );
    let pts = quantile_points(c);
    let jam_text = match &jam.probability {
        Some(p) => format!(
            "P(jam) = {} ({} interval {})",
            fmt::probability(p.value),
            conf,
            fmt::interval(p.lower, p.upper, fmt::probability)
        ),
        None => "P(jam) n/a".to_string(),
    };
    let kn_disp = Disp::new("kN", 1e-3, c.sigma_overall, c.mean);
    let mut outputs = vec![output_row(
        &format!("max actuator force ({})", every_actuator(m)),
        &m.max_force,
        &kn_disp,
    )];
    for (i, o) in m.actuator_max.iter().enumerate() {
        let d = Disp::new("kN", 1e-3, o.capability.sigma_overall, o.capability.mean);
        let dof = m
            .actuator_dofs
            .get(i)
            .map(|n| format!(" ({n})"))
            .unwrap_or_default();
        outputs.push(output_row(
            &format!("actuator {}{dof} max force", i + 1),
            o,
            &d,
        ));
    }
    if let Some(u) = &m.utilisation {
        outputs.push(output_row(
            "utilisation: largest force over its own limit (jammed above 1)",
            u,
            &Disp::new("", 1.0, u.capability.sigma_overall, u.capability.mean),
        ));
    }
    outputs.push(output_row(
        "stroke at the peak force",
        &m.peak_stroke,
        &Disp::new(
            "mm",
            1e3,
            m.peak_stroke.capability.sigma_overall,
            m.peak_stroke.capability.mean,
        ),
    ));
    for (i, o) in m.roller_max.iter().enumerate() {
        let d = Disp::new("kN", 1e-3, o.capability.sigma_overall, o.capability.mean);
        outputs.push(output_row(
            &format!(
                "roller {}{} max normal reaction",
                i + 1,
                m.roller_dofs
                    .get(i)
                    .map(|n| format!(" ({n})"))
                    .unwrap_or_default()
            ),
            o,
            &d,
        ));
    }
    let mut drivers: Vec<(&Driver, DriverRow)> =
        m.drivers.iter().map(|dr| (dr, driver_row(r, dr))).collect();
    drivers.sort_by(|a, b| {
        let key = |c: Option<f64>| c.filter(|v| v.is_finite()).map_or(-1.0, f64::abs);
        key(b.0.3).total_cmp(&key(a.0.3))
    });
    let mut drivers_note = format!(
        "Means over all {} solved samples and over the {} jammed ones; shift = (mean jammed − \
         mean all) / σ of the input; correlation: point-biserial correlation of the input \
         with the jam indicator. Sorted by the size of the correlation.",
        fmt::count(jam.trials),
        fmt::count(jam.events)
    );
    if jam.events == 0 {
        drivers_note.push_str(
            " No sample jammed in this run, so the jammed means and the correlations are n/a; \
             the rare-event estimator (or more samples) is needed to see what drives jamming.",
        );
    }
    MechanismView {
        summary,
        envelope: chart_or_note(envelope_chart(m)),
        envelope_caption: format!(
            "Largest |force| of {} at each stroke step over the first {} \
             samples of the run: median, 5-95 % band and largest value; the dash-dot line is \
             the actuator limit.",
            the_actuators(m),
            fmt::count(m.envelope.samples as u64)
        ),
        distribution: chart_or_note(distribution_chart(m, &pts)),
        distribution_caption: format!(
            "Bars of variable width between the quantiles the run keeps (min, 0.1 %, 0.135 %, \
             1 %, 5 %, 25 %, 50 %, 75 %, 95 %, 99 %, 99.865 %, 99.9 %, max); each bar's area \
             is the probability between its quantiles. Mean {} kN, σ {} kN.",
            kn_disp.v(c.mean),
            kn_disp.v(c.sigma_overall)
        ),
        exceedance: chart_or_note(exceedance_chart(m, &pts, r.confidence)),
        exceedance_caption: format!(
            "Probability that the max actuator force exceeds a value, read from the same \
             quantiles; at the limit, the jam probability with its interval: {jam_text}."
        ),
        outputs,
        drivers: drivers.into_iter().map(|d| d.1).collect(),
        drivers_note,
    }
}

pub(super) fn output_row(name: &str, o: &OutputSummary, d: &Disp) -> OutputRow {
    let c = &o.capability;
    OutputRow {
        name: name.to_string(),
        unit: d.unit_text(),
        mean: d.v(c.mean),
        sigma: d.v(c.sigma_overall),
        q00135: d.v(c.q00135),
        q50: d.v(c.q50),
        q99865: d.v(c.q99865),
        max: d.v(c.max),
    }
}

pub(super) fn driver_row(r: &StudyResult, dr: &Driver) -> DriverRow {
    let (name, mean_all, mean_jam, corr) = dr;
    let meas = r.measures.iter().find(|m| &m.name == name);
    let d = meas.map_or_else(|| Disp::new("", 1.0, f64::NAN, f64::NAN), Disp::of);
    let sigma = meas.map_or(f64::NAN, |m| m.mc.capability.sigma_overall);
    let shift = match mean_jam {
        Some(j) if sigma > 0.0 && sigma.is_finite() => fmt::signed((j - mean_all) / sigma, 2),
        _ => fmt::NA.to_string(),
    };
    DriverRow {
        name: name.clone(),
        unit: d.unit_text(),
        mean_all: d.v(*mean_all),
        mean_jam: mean_jam.map_or_else(|| fmt::NA.to_string(), |v| d.v(v)),
        shift,
        correlation: corr.map_or_else(|| fmt::NA.to_string(), |v| fmt::signed(v, 3)),
    }
}

/// The HLM stack of the max actuator force: which sources drive it (and so the jam), in kN.
pub(super) fn force_drivers(m: &MechanismResult) -> ContribBlock {
    let f = &m.force_contributions;
    let d = Disp::new("kN", 1e-3, f.rss_sigma_n, f.nominal_n);
    let (svg, rows, shown, all, rest) =
        share_chart("Max actuator force: share of variance", &f.contributors, &d);
    let mut note = if all == 0 {
        "No source moves the max actuator force at nominal.".to_string()
    } else {
        sources_shown(all, shown, rest)
    };
    note.push_str(&format!(
        " Each source at its low end, median and high end, every other input at nominal, \
         through the assembly and the force solver (force at nominal {} kN; limit {}); \
         linearised stacks: worst case ±{} kN, RSS σ {} kN; Monte Carlo σ {} kN. The jam is \
         the force above the limit, so these sources drive it; the correlations in section 7 \
         and a rare-event estimate's design points (--method is) name the inputs of the jammed \
         samples themselves.",
        d.v(f.nominal_n),
        if m.own_limits() {
            format!(
                "each actuator its own, largest {} kN",
                fmt::sig(m.actuator_limit_n / 1e3, 4)
            )
        } else {
            format!("{} kN", fmt::sig(m.actuator_limit_n / 1e3, 4))
        },
        d.v(f.worst_case_half_n),
        d.v(f.rss_sigma_n),
        d.v(m.max_force.capability.sigma_overall),
    ));
    ContribBlock {
        measure: "max actuator force".to_string(),
        unit: d.unit_text(),
        svg,
        rows,
        note,
    }
}

/// Every actuator of the mechanism, in words: `one actuator`, `both actuators`, `all 3
/// actuators`.
pub(super) fn every_actuator(m: &MechanismResult) -> String {
    match m.actuator_dofs.len() {
        1 => "one actuator".to_string(),
        2 => "both actuators".to_string(),
        n => format!("all {n} actuators"),
    }
}

/// The mechanism's actuators as a noun phrase: `the actuator`, `the two actuators`, `the 3
/// actuators`.
pub(super) fn the_actuators(m: &MechanismResult) -> String {
    match m.actuator_dofs.len() {
        1 => "the actuator".to_string(),
        2 => "the two actuators".to_string(),
        n => format!("the {n} actuators"),
    }
}
