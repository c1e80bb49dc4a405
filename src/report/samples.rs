//! The header of the per-sample CSV (`run --samples-out`): `sample`, then every study output
//! as `name [SI unit]`, in output order (the rows are written as the study streams them).

use crate::study::run::Study;
use crate::units::{Dim, unit_factor};

/// The header record: `sample`, then each output's name with its SI unit, CSV-neutralised.
pub fn samples_header(study: &Study) -> Vec<String> {
    let mut head = vec!["sample".to_string()];
    head.extend(
        study
            .outputs()
            .iter()
            .zip(output_si_units(study))
            .map(|(o, u)| super::csv::text(&format!("{} [{u}]", o.name)).into_owned()),
    );
    head
}

/// The SI unit of every study output, in output order: each measure's from its display unit,
/// then the coupled mechanism's outputs.
fn output_si_units(study: &Study) -> Vec<String> {
    let mut v: Vec<String> = study
        .assembly
        .measures
        .iter()
        .map(|m| {
            [Dim::LENGTH, Dim::ANGLE, Dim::ANGLE_PER_LENGTH, Dim::FORCE]
                .into_iter()
                .find(|d| unit_factor(&m.unit, *d).is_ok())
                .map(|d| d.si_unit())
                .unwrap_or_else(|| "1".to_string())
        })
        .collect();
    if let Some(c) = study.coupling {
        v.extend(c.output_names().into_iter().map(|(_, u)| u.to_string()));
    }
    v
}
