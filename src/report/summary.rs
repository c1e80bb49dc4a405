//! `summary.json` and `measures.csv` renderers.

use std::path::Path;

use crate::study::result::StudyResult;

/// The JSON files of a report folder that name the assembly file whose results they hold
/// (`source_file`, see [`json_of`]).
pub const SOURCE_RECORDS: [&str; 3] = ["summary.json", "trade.json", "allocation.json"];

/// `summary.json` of a study of the assembly file at `source` (its path from the report
/// folder): every figure of the study, then `source_file` ([`json_of`]).
pub fn render_json_of(r: &StudyResult, source: &Path) -> Vec<u8> {
    json_of(r, source)
}

/// A result of the assembly file at `source` (its path from the report folder) as pretty JSON:
/// every field of `value`, then `source_file`, that path, which tells the folder's results from
/// those of another file of the same `[assembly] name` ([`source_of`]).
pub fn json_of<T: serde::Serialize>(value: &T, source: &Path) -> Vec<u8> {
    #[derive(serde::Serialize)]
    struct OfFile<'a, T> {
        #[serde(flatten)]
        result: &'a T,
        source_file: String,
    }
    let of = OfFile {
        result: value,
        source_file: source.display().to_string(),
    };
    let mut s =
        serde_json::to_string_pretty(&of).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    s.push('\n');
    s.into_bytes()
}

/// The `source_file` of a result's JSON text ([`SOURCE_RECORDS`]): the path, from its folder,
/// of the assembly file whose results it holds (`None` for a text that names none).
pub fn source_of(summary_json: &[u8]) -> Option<String> {
    let v: serde_json::Value = serde_json::from_slice(summary_json).ok()?;
    v.get("source_file")?.as_str().map(str::to_string)
}

/// A CSV number: the shortest text that reads back to the same f64, in plain decimals between
/// 1e-4 and 1e15 and in exponent form outside (so no 90-digit decimals); zero (either sign) is 0.
pub fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 {
        "0".to_string()
    } else if !x.is_finite() || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn opt(v: Option<f64>, f: f64) -> String {
    v.map(|x| num(x * f)).unwrap_or_default()
}

/// `measures.csv`: one row per measure in its display unit (a real CSV: names with commas,
/// quotes or line breaks stay in their cell; a name that looks like a formula is neutralised).
pub fn render_measures_csv(r: &StudyResult) -> Vec<u8> {
    let mut w = super::csv::writer(Vec::new());
    let _ = w.write_record(
        "measure,unit,nominal,lsl,usl,mean,sigma,min,max,q00135,q50,q99865,cp,cpk,pp,ppk,cpk_q,ppm_observed,ppm_normal,worst_case_half,rss_sigma,top_contributor,top_share"
            .split(','),
    );
    for m in &r.measures {
        let c = &m.mc.capability;
        let f = m.unit_factor;
        let est = |e: &Option<crate::stats::Estimate>| {
            e.as_ref().map(|e| num(e.value)).unwrap_or_default()
        };
        let top = m.contributors.first();
        let row: [String; 23] = [
            super::csv::text(&m.name).into_owned(),
            super::csv::text(&m.unit).into_owned(),
            num(m.nominal * f),
            opt(m.lsl, f),
            opt(m.usl, f),
            num(c.mean * f),
            num(c.sigma_overall * f),
            num(c.min * f),
            num(c.max * f),
            num(c.q00135 * f),
            num(c.q50 * f),
            num(c.q99865 * f),
            est(&c.cp),
            est(&c.cpk),
            est(&c.pp),
            est(&c.ppk),
            c.cpk_q.map(num).unwrap_or_default(),
            c.ppm_total_observed
                .as_ref()
                .map(|e| num(e.value))
                .unwrap_or_default(),
            c.ppm_total_normal.map(num).unwrap_or_default(),
            num(m.worst_case_half * f),
            num(m.rss_sigma * f),
            top.map(|t| super::csv::text(&t.source).into_owned())
                .unwrap_or_default(),
            top.map(|t| num(t.variance_share)).unwrap_or_default(),
        ];
        let _ = w.write_record(&row);
    }
    super::csv::into_bytes(w)
}

/// The samples left out of some outputs' statistics, and why, in words: one line per group of
/// outputs with the same count, then the reason; empty when no sample is left out. The
/// terminal and report.html both show these lines.
pub fn left_out_lines(r: &StudyResult) -> Vec<String> {
    let Some(lo) = &r.left_out else {
        return Vec::new();
    };
    let mut lines = Vec::new();
    let mut groups: Vec<(u64, u64, Vec<&str>)> = Vec::new();
    for o in &lo.outputs {
        match groups.iter_mut().find(|g| g.0 == o.n && g.1 == o.left_out) {
            Some(g) => g.2.push(&o.name),
            None => groups.push((o.n, o.left_out, vec![&o.name])),
        }
    }
    for (n, left, names) in groups {
        let which = if names.len() > 4 {
            format!(
                "{} outputs ({}, ... {})",
                names.len(),
                names[..3].join(", "),
                names[names.len() - 1]
            )
        } else {
            names.join(", ")
        };
        lines.push(format!(
            "{left} of {} samples have no finite value of {which}: its statistics and \
             capability figures are computed on n = {n} samples",
            r.samples
        ));
    }
    let why = if lo.probe_unassembled == 0 {
        format!(
            "why: each of the run's first {} samples assembles; the samples left out have an \
             output that is not finite (e.g. no force solution)",
            lo.probe_samples
        )
    } else {
        let mut reasons: Vec<String> = lo
            .reasons
            .iter()
            .map(|(m, c)| format!("{m} ({c})"))
            .collect();
        if lo.other_reasons > 0 {
            reasons.push(format!("other reasons ({})", lo.other_reasons));
        }
        format!(
            "why: {} of the run's first {} samples cannot be assembled: {}",
            lo.probe_unassembled,
            lo.probe_samples,
            reasons.join("; ")
        )
    };
    lines.push(why);
    lines
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn csv_numbers_read_back_exactly_and_stay_short() {
        for x in [
            6.361204057050995e-92,
            0.011903757033956545,
            -0.00006590692502348771,
            30.2700,
            1.0e15,
            123456.789,
            -1.5e-300,
        ] {
            let s = num(x);
            assert_eq!(s.parse::<f64>().unwrap(), x, "{s}");
            assert!(s.len() <= 24, "{s}");
        }
        assert_eq!(num(0.0), "0");
        assert_eq!(num(-0.0), "0");
        assert_eq!(num(0.25), "0.25");
        assert_eq!(num(6.361204057050995e-92), "6.361204057050995e-92");
    }
}
