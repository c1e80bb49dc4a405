//! The terminal summary of a study: the verdict first, then the capability table, the
//! pretension, the mechanism and a rare-event estimate, each with its abbreviations defined.
//! A pure renderer: the text is returned, the command line prints it.

use crate::stats::Estimate;
use crate::study::rare::RareEvent;
use crate::study::result::{MechanismResult, StudyResult};

/// A fixed-point number without a negative zero (`-0.0000` prints as `0.0000`).
fn fixed(x: f64, prec: usize) -> String {
    let s = format!("{x:.prec$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// A probability in three significant digits (`3.85e-4`), `0` for zero.
fn prob(p: f64) -> String {
    if p == 0.0 {
        "0".to_string()
    } else {
        format!("{p:.2e}")
    }
}

/// The verdict lines: the study's verdict, each part in its words (those of the report and
/// summary.json).
fn verdict(out: &mut String, r: &StudyResult) {
    let v = &r.verdict;
    outln!(out, "\nverdict:");
    if let Some(j) = &v.jam {
        outln!(out, "  jam probability   {}", j.words);
    }
    if let Some(f) = &v.force {
        outln!(out, "  actuator force    {}", f.words);
    }
    outln!(out, "  worst capability  {}", v.capability.words);
    for l in super::summary::left_out_lines(r) {
        outln!(out, "  left out          {l}");
    }
    if let Some(p) = &v.pretension {
        outln!(out, "  pretension        {}", p.words);
    }
}

/// The terminal summary: the verdict first, then the capability table, pretension, the
/// mechanism and a rare-event estimate, each with its abbreviations defined.
pub fn render(r: &StudyResult) -> String {
    let mut out = String::new();
    let rss = r
        .timing
        .peak_rss_bytes
        .map(|b| format!(", peak RSS {:.1} MiB", b as f64 / 1_048_576.0))
        .unwrap_or_default();
    outln!(
        out,
        "{}: {} samples, seed {} ({:.2} s, {:.3e} samples/s on {} threads{rss})",
        r.assembly,
        r.samples,
        r.seed,
        r.timing.elapsed_s,
        r.timing.samples_per_s,
        r.timing.threads
    );
    if r.tolerance_scale != 1.0 {
        outln!(
            out,
            "tolerance scale {}: every tolerance spread x {0}; systematic values unchanged \
             (nominals, mean shifts, variation nominals, mating floats)",
            r.tolerance_scale
        );
    }
    verdict(&mut out, r);
    outln!(
        out,
        "\n{:<28} {:>6} {:>10} {:>10} {:>10} {:>13} {:>7} {:>7} {:>9} {:>9} {:>10} {:>10}",
        "measure",
        "unit",
        "nominal",
        "mean",
        "sigma",
        "LSL/USL",
        "Cp",
        "Cpk",
        "PPM obs",
        "PPM norm",
        "WC half",
        "RSS sigma"
    );
    for (i, m) in r.measures.iter().enumerate() {
        let c = &m.mc.capability;
        let f = m.unit_factor;
        // A roller's interference is rated one-sided against 0, as the study counts it.
        let interference = r.pretension.iter().any(|p| p.interference_measure == i);
        let lim = match (m.lsl, m.usl) {
            (None, None) if interference => format!("-/{}", fixed(0.0, 3)),
            (Some(l), Some(u)) => format!("{}/{}", fixed(l * f, 3), fixed(u * f, 3)),
            (Some(l), None) => format!("{}/-", fixed(l * f, 3)),
            (None, Some(u)) => format!("-/{}", fixed(u * f, 3)),
            _ => "-".to_string(),
        };
        let e = |x: &Option<Estimate>| {
            x.as_ref()
                .map(|e| format!("{:.2}", e.value))
                .unwrap_or_else(|| "-".into())
        };
        let ppm = |x: Option<f64>| {
            x.map(|v| {
                if v > 0.0 && v < 1.0 {
                    "<1".to_string()
                } else {
                    format!("{v:.0}")
                }
            })
            .unwrap_or_else(|| "-".into())
        };
        outln!(
            out,
            "{:<28} {:>6} {:>10} {:>10} {:>10} {:>13} {:>7} {:>7} {:>9} {:>9} {:>10} {:>10}",
            m.name,
            m.unit,
            fixed(m.nominal * f, 4),
            fixed(c.mean * f, 4),
            fixed(c.sigma_overall * f, 4),
            lim,
            e(&c.cp),
            e(&c.cpk),
            ppm(c.ppm_total_observed.as_ref().map(|e| e.value)),
            ppm(c.ppm_total_normal),
            fixed(m.worst_case_half * f, 4),
            fixed(m.rss_sigma * f, 4)
        );
    }
    if !r.measures.is_empty() {
        outln!(
            out,
            "  LSL/USL: lower/upper specification limit. Cp = (USL - LSL) / 6 sigma, Cpk = distance from the mean\n  \
             to the nearer limit / 3 sigma. PPM: parts per million outside the limits, obs counted, norm from a\n  \
             normal fit. WC half: worst-case half-width, RSS sigma: root-sum-square stack, both linearised from\n  \
             the high-low-median (HLM) runs of each source."
        );
        if !r.pretension.is_empty() {
            outln!(
                out,
                "  A roller's interference is rated one-sided against USL 0 (above it the roller is larger than\n  \
                 its gap)."
            );
        }
    }
    if !r.pretension.is_empty() {
        outln!(
            out,
            "\npretension (paper section 4: roller minimum diameter - diameter that always assembles; < 0 is a clearance):"
        );
        for p in &r.pretension {
            let (pi, lo, hi) = p.interference_probability;
            outln!(
                out,
                "  {:<10} min diameter {} mm, always assembles {} mm -> pretension {} mm (systematic {} mm); P(interference) {} [{}, {}]{}",
                p.name,
                fixed(p.roller_min_diameter_m * 1e3, 4),
                fixed(p.always_assembling_diameter_m * 1e3, 4),
                fixed(p.pretension_m * 1e3, 4),
                fixed(p.systematic_m * 1e3, 4),
                prob(pi),
                prob(lo),
                prob(hi),
                match p.solver_roller {
                    Some(k) => format!("; the force solver's fit of roller {k}"),
                    None => String::new(),
                }
            );
        }
        outln!(
            out,
            "  systematic: the interference with every input at its mean, what the pretension tends to as every spread goes to zero."
        );
    }
    if let Some(mech) = &r.mechanism {
        let c = &mech.max_force.capability;
        outln!(
            out,
            "\nmax actuator force over the stroke: mean {:.3} kN, sigma {:.3} kN, 99.865 % {:.3} kN, max {:.3} kN; limit {}",
            c.mean / 1e3,
            c.sigma_overall / 1e3,
            c.q99865 / 1e3,
            c.max / 1e3,
            mech.limits_words()
        );
        if let Some(u) = &mech.utilisation {
            let c = &u.capability;
            outln!(
                out,
                "actuator utilisation (largest force over its own limit): mean {:.4}, sigma {:.4}, 99.865 % {:.4}, max {:.4}; jammed above 1",
                c.mean,
                c.sigma_overall,
                c.q99865,
                c.max
            );
        }
        let j = &mech.jam;
        match &j.probability {
            Some(p) => outln!(
                out,
                "jam probability: {} ({} of {} samples), {} % interval [{}, {}]",
                prob(p.value),
                j.events,
                j.trials,
                fixed(r.confidence * 100.0, 0),
                prob(p.lower),
                prob(p.upper)
            ),
            None => outln!(out, "jam probability: not available ({} samples)", j.trials),
        }
        force_drivers(&mut out, mech);
        if let Some([a, b]) = j.bounds_with_unknown {
            outln!(
                out,
                "warning: {} samples have no force solution (a sampled stiffness scale at or \
                 below zero, or non-finite solver inputs) and are left out of the jam \
                 probability; counted as not jamming and as jamming they give [{}, {}]",
                j.unknown,
                prob(a),
                prob(b)
            );
        }
    }
    if let Some(ev) = &r.rare_event {
        rare_terminal(&mut out, r, ev);
    }
    out
}

/// Sources shown on the terminal's line of what drives the max actuator force.
const FORCE_DRIVERS_SHOWN: usize = 3;

/// The line of what drives the max actuator force (and so the jam): the largest variance
/// shares of its HLM stack through the solver, and the linearised stacks.
fn force_drivers(out: &mut String, mech: &MechanismResult) {
    let f = &mech.force_contributions;
    if f.contributors.is_empty() {
        return;
    }
    let share = |v: f64| {
        if v >= 0.01 {
            format!("{:.1} %", v * 100.0)
        } else if v >= 1e-4 {
            format!("{:.2} %", v * 100.0)
        } else {
            "< 0.01 %".to_string()
        }
    };
    let top: Vec<String> = f
        .contributors
        .iter()
        .take(FORCE_DRIVERS_SHOWN)
        .map(|c| format!("{} {}", c.source, share(c.variance_share)))
        .collect();
    let more = f.contributors.len().saturating_sub(FORCE_DRIVERS_SHOWN);
    outln!(
        out,
        "what drives the max actuator force (share of its HLM variance): {}{}; WC half {:.3} kN, RSS sigma {:.3} kN",
        top.join(", "),
        if more > 0 {
            format!(" and {more} more")
        } else {
            String::new()
        },
        f.worst_case_half_n / 1e3,
        f.rss_sigma_n / 1e3
    );
}

/// The rare-event lines of the terminal summary: the estimate, its design points and checks,
/// the event's limits in the units of the rest of the output.
fn rare_terminal(out: &mut String, r: &StudyResult, ev: &RareEvent) {
    let x = &ev.result;
    let (unit, factor) = if ev.output == "max_actuator_force" {
        ("kN".to_string(), 1e-3)
    } else {
        r.measures
            .iter()
            .find(|m| m.name == ev.output)
            .map(|m| (m.unit.clone(), m.unit_factor))
            .unwrap_or_else(|| (String::new(), 1.0))
    };
    let q = |v: f64| {
        format!("{} {unit}", fixed(v * factor, 4))
            .trim_end()
            .to_string()
    };
    let event = match (ev.lower, ev.upper) {
        (Some(l), Some(u)) => format!("{} outside [{}, {}]", ev.output, q(l), q(u)),
        (None, Some(u)) => format!("{} > {}", ev.output, q(u)),
        (Some(l), None) => format!("{} < {}", ev.output, q(l)),
        (None, None) => ev.output.clone(),
    };
    let method = ev.method.label();
    outln!(
        out,
        "\nrare event {event}, by {method}: P = {}, CoV {}, {} % interval [{}, {}], {} model evaluations, status {}",
        prob(x.probability),
        x.cov
            .map(|c| format!("{} %", fixed(c * 100.0, 1)))
            .unwrap_or_else(|| "n/a".into()),
        fixed(x.confidence * 100.0, 0),
        prob(x.ci_low),
        prob(x.ci_high),
        x.evaluations,
        serde_json::to_value(x.status)
            .ok()
            .and_then(|v| v.as_str().map(|s| s.replace('_', " ")))
            .unwrap_or_default()
    );
    for (i, p) in ev.design_points.iter().enumerate() {
        let dir: Vec<String> = p
            .direction
            .iter()
            .take(4)
            .map(|d| format!("{} {:+.3}", d.input, d.alpha))
            .collect();
        outln!(
            out,
            "  design point {}: beta {:.3}, FORM P {}, share {}; direction {}",
            i + 1,
            p.beta,
            prob(p.form_probability),
            p.probability_share
                .map(|s| format!("{:.1} %", 100.0 * s))
                .unwrap_or_else(|| "n/a".into()),
            dir.join(", ")
        );
    }
    if let Some(n) = ev.tail_note() {
        outln!(out, "  note: {n}");
    }
    for c in &x.cross_checks {
        outln!(
            out,
            "  cross-check {}: {} [{}, {}] {}",
            c.method.replace('_', " "),
            prob(c.probability),
            prob(c.ci_low),
            prob(c.ci_high),
            if c.agrees { "agrees" } else { "DISAGREES" }
        );
    }
    outln!(
        out,
        "  CoV: coefficient of variation (standard error / estimate). beta: reliability index, the distance of a\n  \
         design point (the most likely failing input) from the origin in standard normal space; FORM P = Phi(-beta),\n  \
         the first-order reliability estimate; direction: the unit vector's largest components per input."
    );
    if x.cross_checks.iter().any(|c| !c.agrees) {
        outln!(
            out,
            "  WARNING: the estimates disagree beyond their intervals; the probability is not to be trusted (status not converged)"
        );
    }
}
