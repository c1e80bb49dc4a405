//! `flapstack solve`: one deterministic force solve with its history.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, anyhow};
use clap::Args;
use serde_json::json;

use super::args;

#[derive(Debug, Args)]
pub(crate) struct SolveArgs {
    /// Assembly file with a [mechanism] section.
    file: PathBuf,
    /// Track misalignment at a roller, e.g. `1=45deg` or `101:3=0.5deg` (repeatable; a roller
    /// number in the order of `roller_normal`, or one of the roller's DOF names).
    #[arg(long, value_parser = args::roller_angle, allow_hyphen_values = true)]
    misalign: Vec<(String, f64)>,
    /// Track normal offset at a roller, e.g. `4=0.5mm` (repeatable).
    #[arg(long, value_parser = args::roller_length, allow_hyphen_values = true)]
    offset: Vec<(String, f64)>,
    /// Roller/track clearance for all rollers, e.g. `0.27mm` (negative: interference).
    #[arg(long, value_parser = args::length, allow_hyphen_values = true)]
    clearance: Option<f64>,
    /// Full actuator stroke, e.g. `0.4m` (default: the file's).
    #[arg(long, value_parser = args::length)]
    stroke: Option<f64>,
    /// Panel stiffness scale factor (default: the file's).
    #[arg(long)]
    stiffness_scale: Option<f64>,
    /// Print one JSON object on stdout instead of tables.
    #[arg(long)]
    json: bool,
}

pub(crate) fn run(a: SolveArgs) -> Result<ExitCode> {
    let file = super::common::load(&a.file)?;
    let mech = file.mechanism.as_ref().ok_or_else(|| {
        anyhow!(
            "{}: the file has no [mechanism] section to solve",
            a.file.display()
        )
    })?;
    let mech = match a.stroke {
        Some(s) => mech.with_stroke(s).map_err(|e| anyhow!("--stroke: {e}"))?,
        None => mech.clone(),
    };
    let mut x = mech.nominal();
    // A track is the unit of the track inputs: the roller named turns (or moves) its track.
    for (r, v) in &a.misalign {
        let i = args::resolve_roller(&mech, r).map_err(|e| anyhow!("--misalign {r}: {e}"))?;
        for j in mech.track_rollers(i) {
            x.misalign_rad[j] = *v;
        }
    }
    for (r, v) in &a.offset {
        let i = args::resolve_roller(&mech, r).map_err(|e| anyhow!("--offset {r}: {e}"))?;
        for j in mech.track_rollers(i) {
            x.offset_m[j] = *v;
        }
    }
    if let Some(c) = a.clearance {
        x.clearance_m = flapstack::mechanism::PerRoller::filled(mech.rollers(), c);
    }
    if let Some(k) = a.stiffness_scale {
        if !(k > 0.0 && k.is_finite()) {
            return Err(anyhow!(
                "--stiffness-scale must be a positive number, got {k}"
            ));
        }
        x.stiffness_scale = k;
    }
    // Re-validate the overridden state through the same checks as the file.
    let mut spec = mech.spec().clone();
    spec.nominal = x;
    let mech =
        flapstack::mechanism::Mechanism::new(spec).map_err(|e| anyhow!("{}: {e}", e.field))?;
    let solver = mech.solver();
    let (hist, sum) = solver.history(&x);
    let limit = mech.actuator_limit_n();
    let names = mech.spec().stiffness.names().to_vec();
    let (n, m) = (mech.rollers(), mech.actuators());
    let last = hist.last().ok_or_else(|| anyhow!("no stroke steps"))?;
    let prescribed: Vec<(String, f64, f64)> = (0..n)
        .map(|i| {
            (
                names[n + i].clone(),
                last.roller_position_m[i],
                last.roller_normal_n[i],
            )
        })
        .chain((0..m).map(|k| (names[2 * n + k].clone(), last.stroke_m, last.actuator_n[k])))
        .collect();
    let limits = *mech.actuator_limits();
    let jam = limits.jams(&sum);
    if a.json {
        let forces: serde_json::Map<String, serde_json::Value> = prescribed
            .iter()
            .map(|(n, _, f)| (n.clone(), json!(f)))
            .collect();
        let disp: serde_json::Map<String, serde_json::Value> = prescribed
            .iter()
            .map(|(n, d, _)| (n.clone(), json!(d)))
            .collect();
        let out = json!({
            "assembly": file.name,
            "tool_version": env!("CARGO_PKG_VERSION"),
            "inputs": {
                "misalign_rad": x.misalign_rad,
                "offset_m": x.offset_m,
                "clearance_m": x.clearance_m,
                "stiffness_scale": x.stiffness_scale,
                "actuator_offset_m": x.actuator_offset_m,
                "tracks": mech.track_of().iter().map(|t| t + 1).collect::<Vec<_>>(),
                "stroke_m": mech.spec().stroke_m,
                "contact": mech.spec().contact,
                "aero_load_N": mech.spec().aero_load_n,
            },
            "forces_N": forces,
            "displacements_m": disp,
            "max_actuator_force_N": sum.max_actuator_force_n,
            "max_actuator": names[2 * n + sum.max_actuator],
            "rollers": names[n..2 * n],
            "actuators": names[2 * n..2 * n + m],
            "max_at_stroke_m": sum.max_stroke_m,
            "actuator_limit_N": limit,
            "actuator_limits_N": limits.as_slice(),
            "jam": jam,
            "history": hist,
            "warnings": &file.warnings,
        });
        super::common::emit(&(serde_json::to_string_pretty(&out)? + "\n"))?;
        return Ok(ExitCode::SUCCESS);
    }
    let s = mech.spec();
    let mut out = String::new();
    outln!(out, "{} ({})", file.name, file.description);
    outln!(
        out,
        "contact {}, aero load {:.3} kN at {:.1} deg, friction {}, stiffness scale {}",
        s.contact.name(),
        s.aero_load_n / 1e3,
        s.deflection_full_rad.to_degrees(),
        s.friction,
        x.stiffness_scale
    );
    outln!(
        out,
        "loads act on the panel: the aerodynamic load is its share at each roller, along the \
         panel (opposing deployment) and normal to it, resolved into each turned track's frame \
         (F' = T^t F, as the stiffness); its part along a turned track reaches the actuators"
    );
    if x.rigged() {
        let offsets: Vec<String> = x
            .actuator_offset_m
            .iter()
            .enumerate()
            .map(|(k, d)| format!("{} {:+.4} mm", names[2 * n + k], d * 1e3))
            .collect();
        outln!(
            out,
            "actuators rigged apart (stroke + offset): {}",
            offsets.join(", ")
        );
    }
    outln!(
        out,
        "track  roller DOF   misalign [deg]   offset [mm]   clearance [mm]"
    );
    let track_of = mech.track_of();
    for i in 0..n {
        outln!(
            out,
            "  {:<4} {:<10} {:>14.4}   {:>11.4}   {:>14.4}",
            track_of[i] + 1,
            names[n + i],
            x.misalign_rad[i].to_degrees(),
            x.offset_m[i] * 1e3,
            x.clearance_m[i] * 1e3
        );
    }
    outln!(
        out,
        "\ncondensed forces at full stroke {:.4} m:",
        last.stroke_m
    );
    outln!(out, "  DOF   displacement [m]   force [kN]");
    for (n, d, f) in &prescribed {
        outln!(out, "  {n:<5} {d:>16.6}   {:>10.3}", f / 1e3);
    }
    outln!(out, "\nforce history along the stroke:");
    let mut header = "  step  stroke [mm]  defl [deg]".to_string();
    for name in names[2 * n..2 * n + m].iter().chain(&names[n..2 * n]) {
        header.push_str(&format!("  {name:>9}"));
    }
    outln!(out, "{header}   (kN)");
    for h in &hist {
        let mut row = format!(
            "  {:>4}  {:>11.1}  {:>10.2}",
            h.step,
            h.stroke_m * 1e3,
            h.deflection_rad.to_degrees()
        );
        for f in h.actuator_n.iter().chain(h.roller_normal_n.iter()) {
            row.push_str(&format!("  {:>9.4}", f / 1e3));
        }
        outln!(out, "{row}");
    }
    if limits.differ() {
        let each: Vec<String> = (0..m)
            .map(|a| {
                format!(
                    "{} {:.4} of {:.3} kN",
                    names[2 * n + a],
                    sum.per_actuator_max_n[a] / 1e3,
                    limits.as_slice()[a] / 1e3
                )
            })
            .collect();
        outln!(
            out,
            "\nmax |actuator force| against each actuator's own limit: {}; utilisation {:.4}: {}",
            each.join(", "),
            limits.utilisation(&sum),
            if jam { "JAMS" } else { "operates" }
        );
    } else {
        outln!(
            out,
            "\nmax |actuator force| {:.4} kN on {} at {:.1} mm; limit {:.3} kN per actuator: {}",
            sum.max_actuator_force_n / 1e3,
            names[2 * n + sum.max_actuator],
            sum.max_stroke_m * 1e3,
            limit / 1e3,
            if jam { "JAMS" } else { "operates" }
        );
    }
    outln!(
        out,
        "  DOF: degree of freedom of the panel stiffness matrix, named as in the file (rollers' \
         normal DOFs, then the actuators'); defl: the flap deflection at the step, which the \
         aerodynamic load is proportional to."
    );
    super::common::emit(&out)?;
    Ok(ExitCode::SUCCESS)
}
