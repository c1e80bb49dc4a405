//! `flapstack check`: validate an assembly file and print what it contains.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Args;
use flapstack::assembly::model::Step;

#[derive(Debug, Args)]
pub(crate) struct CheckArgs {
    /// Assembly file.
    file: PathBuf,
}

/// Samples of the trial study `check` runs, so that it refuses whatever `run` would.
const TRIAL_SAMPLES: u64 = 1024;

/// Runs the study on a few samples, as `run` would: what `run` refuses while sampling or
/// summarizing, `check` refuses too.
fn trial(
    file: &flapstack::input::AssemblyFile,
) -> Result<Option<flapstack::study::result::StudyResult>> {
    let Some(asm) = &file.assembly else {
        return Ok(None);
    };
    let study = super::common::study_of(file)?;
    let n = asm.study.samples.min(TRIAL_SAMPLES);
    let partial = study.run(
        n,
        asm.study.seed,
        None,
        None,
        &flapstack::montecarlo::NoObserver,
    )?;
    let timing = flapstack::study::result::Timing {
        elapsed_s: 0.0,
        samples_per_s: 0.0,
        threads: 1,
        date: String::new(),
        peak_rss_bytes: None,
    };
    Ok(Some(flapstack::study::run::finish(
        &study,
        &partial,
        asm.study.confidence,
        super::common::provenance(file),
        timing,
    )?))
}

pub(crate) fn run(a: CheckArgs) -> Result<ExitCode> {
    let file = super::common::load_quiet(&a.file)?;
    if file.assembly.is_none() && file.mechanism.is_none() {
        return Err(anyhow::anyhow!(
            "{}: the file reads, but there is nothing to run: it has no measures for `run` \
             (add [[measure]] with its [[part]] and [[move]] sections, or [[variation]] and \
             [[stack]]) and no [mechanism] for `solve` and `sweep`",
            a.file.display()
        ));
    }
    for w in file.warnings_to_act_on() {
        eprintln!("warning: {w}");
    }
    let tried = trial(&file).map_err(|e| {
        e.context(format!(
            "{}: the file reads, but its study fails on a trial of {TRIAL_SAMPLES} samples",
            a.file.display()
        ))
    })?;
    // Samples the trial could not use (most often geometry that cannot be assembled): what
    // `run` would leave out of its figures.
    if let Some(r) = &tried {
        for l in flapstack::report::summary::left_out_lines(r) {
            eprintln!(
                "warning: {}: trial of {} samples: {l}",
                a.file.display(),
                r.samples
            );
        }
    }
    let mut out = String::new();
    outln!(out, "{}: valid ({})", file.name, file.description);
    if let Some(asm) = &file.assembly {
        let tools = asm.parts.iter().filter(|p| p.tool).count();
        outln!(
            out,
            "parts: {} ({} tools), features: {}, random inputs: {}, variation sources: {}",
            asm.parts.len() - tools,
            tools,
            asm.features.len(),
            asm.inputs.len(),
            asm.variations.len()
        );
        outln!(out, "\nassembly sequence ({} steps):", asm.steps.len());
        for (i, s) in asm.steps.iter().enumerate() {
            let text = match s {
                Step::Fixed { part } => format!("fix {}", asm.parts[*part].name),
                Step::Locate { part, targets, .. } => format!(
                    "locate {} onto {}",
                    asm.parts[*part].name,
                    targets
                        .iter()
                        .flatten()
                        .map(|t| asm.features[*t].name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
                Step::BestFit { part, pairs, line } => format!(
                    "best-fit {} on {} point pairs{}",
                    asm.parts[*part].name,
                    pairs.len(),
                    if *line {
                        " on one line (rotation about it at nominal)"
                    } else {
                        ""
                    }
                ),
                Step::Drill {
                    feature, through, ..
                } => format!(
                    "pass {} from {}",
                    asm.features[*feature].name, asm.features[*through].name
                ),
                Step::Release { variation, replay } => {
                    let v = &asm.variations[*variation];
                    let part = match v {
                        flapstack::assembly::model::Variation::Twist { part, .. } => {
                            asm.parts[*part].name.as_str()
                        }
                        _ => "",
                    };
                    let follow: Vec<String> =
                        replay.iter().map(|&j| format!("{}", j + 1)).collect();
                    format!(
                        "release {} from {part} (assembly state -> service state){}",
                        v.name(),
                        if follow.is_empty() {
                            String::new()
                        } else {
                            format!(
                                "; steps {} run again on the released part",
                                follow.join(", ")
                            )
                        }
                    )
                }
            };
            outln!(out, "  {:>3}. {text}", i + 1);
        }
        outln!(out, "\nmeasures:");
        outln!(
            out,
            "  {:<32} {:>14} {:>12} {:>12}",
            "name",
            "nominal",
            "LSL",
            "USL"
        );
        for m in &asm.measures {
            let f = |v: Option<f64>| {
                v.map(|x| format!("{:.5}", x * m.unit_factor))
                    .unwrap_or_else(|| "-".into())
            };
            outln!(
                out,
                "  {:<32} {:>10.5} {:<3} {:>12} {:>12}",
                m.name,
                m.nominal * m.unit_factor,
                m.unit,
                f(m.lsl),
                f(m.usl)
            );
        }
        outln!(
            out,
            "\nstudy: {} samples, seed {}, confidence {}",
            asm.study.samples,
            asm.study.seed,
            asm.study.confidence
        );
    }
    let notes: Vec<_> = file.notes().collect();
    if !notes.is_empty() {
        outln!(
            out,
            "\nnotes ({}: facts about the input, nothing to act on):",
            notes.len()
        );
        for n in notes {
            outln!(out, "  note: {n}");
        }
    }
    if let Some(m) = &file.mechanism {
        let s = m.spec();
        outln!(
            out,
            "mechanism: stroke {:.1} mm in {} steps, deflection {:.1} deg, aero load {:.2} kN, contact {}, actuator limit {}",
            s.stroke_m * 1e3,
            s.steps,
            s.deflection_full_rad.to_degrees(),
            s.aero_load_n / 1e3,
            s.contact.name(),
            match s.actuator_limits.common() {
                Some(l) => format!("{:.2} kN", l / 1e3),
                None => s.actuator_limits.words(),
            }
        );
    }
    super::common::emit(&out)?;
    Ok(ExitCode::SUCCESS)
}
