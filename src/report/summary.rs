//! `summary.json` and `measures.csv` renderers.

use crate::study::result::StudyResult;

/// `summary.json`: every figure of the study.
pub fn render_json(r: &StudyResult) -> Vec<u8> {
    let mut s =
        serde_json::to_string_pretty(r).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    s.push('\n');
    s.into_bytes()
}

fn opt(v: Option<f64>, f: f64) -> String {
    v.map(|x| format!("{}", x * f)).unwrap_or_default()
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
            e.as_ref()
                .map(|e| format!("{}", e.value))
                .unwrap_or_default()
        };
        let top = m.contributors.first();
        let row: [String; 23] = [
            super::csv::text(&m.name).into_owned(),
            super::csv::text(&m.unit).into_owned(),
            (m.nominal * f).to_string(),
            opt(m.lsl, f),
            opt(m.usl, f),
            (c.mean * f).to_string(),
            (c.sigma_overall * f).to_string(),
            (c.min * f).to_string(),
            (c.max * f).to_string(),
            (c.q00135 * f).to_string(),
            (c.q50 * f).to_string(),
            (c.q99865 * f).to_string(),
            est(&c.cp),
            est(&c.cpk),
            est(&c.pp),
            est(&c.ppk),
            c.cpk_q.map(|v| v.to_string()).unwrap_or_default(),
            c.ppm_total_observed
                .as_ref()
                .map(|e| e.value.to_string())
                .unwrap_or_default(),
            c.ppm_total_normal
                .map(|v| v.to_string())
                .unwrap_or_default(),
            (m.worst_case_half * f).to_string(),
            (m.rss_sigma * f).to_string(),
            top.map(|t| super::csv::text(&t.source).into_owned())
                .unwrap_or_default(),
            top.map(|t| t.variance_share.to_string())
                .unwrap_or_default(),
        ];
        let _ = w.write_record(&row);
    }
    super::csv::into_bytes(w)
}
