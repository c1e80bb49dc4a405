//! The terminal summary and the report of one run say the same: the interference Cpk the
//! terminal's capability table shows is in the report's capability table, and what drives
//! the max actuator force stands beside the jam verdict, in summary.json too.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The text runs of `html` between its tags, trimmed (entities left as they are).
fn cells(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut in_tag = false;
    for ch in html.chars() {
        match ch {
            '<' => {
                in_tag = true;
                if !cur.trim().is_empty() {
                    out.push(cur.trim().to_string());
                }
                cur.clear();
            }
            '>' => in_tag = false,
            c if !in_tag => cur.push(c),
            _ => {}
        }
    }
    out
}

#[test]
fn terminal_and_report_show_the_same_interference_cpk_and_force_drivers() {
    let tmp = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_flapstack"))
        .current_dir(root())
        .args([
            "run",
            "assemblies/fowler_flap.toml",
            "--samples",
            "20000",
            "--out",
            tmp.path().to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let dir = tmp.path().join("fowler_flap");
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();

    // The capability table of the report, as cells.
    let cap = &html[html.find("<table class=\"cap wide\">").unwrap()..];
    let cap = &cap[..cap.find("</table>").unwrap()];
    let mut seen = 0;
    // Table rows start with the measure's name (the verdict line names one too).
    for line in text.lines().filter(|l| {
        l.split_whitespace()
            .next()
            .is_some_and(|w| w.ends_with(".interference"))
    }) {
        // measure, unit, nominal, mean, sigma, LSL/USL, Cp, Cpk, ...
        let cols: Vec<&str> = line.split_whitespace().collect();
        let (name, limits, cpk) = (cols[0], cols[5], cols[7]);
        assert_eq!(limits, "-/0.000", "{line}");
        // Every roller of the shipped flap carries the jack twist's pretension: a negative Cpk.
        assert!(cpk.parse::<f64>().unwrap() < 0.0, "{line}");
        // The row of the same measure in the report: its Cpk cell carries the same figure.
        let row_at = cap.find(&format!("<td class=\"name\">{name} ")).unwrap();
        let row = &cap[row_at..cap[row_at..].find("</tr>").unwrap() + row_at];
        let c = cells(row);
        // name, [unit], nominal, LSL, USL, mean, sigma (MC), sigma (RSS), WC, Cp, Cpk, [CI], ...
        assert_eq!(c[4], "0.0000", "USL 0 of {name}: {c:?}");
        assert_eq!(c[9], "–", "no Cp one-sided: {c:?}");
        assert_eq!(c[10], cpk, "{name}: terminal {cpk}, report {c:?}");
        // And the figure is summary.json's.
        let m = summary["measures"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["name"] == name)
            .unwrap();
        let v = m["mc"]["capability"]["cpk"]["value"].as_f64().unwrap();
        assert_eq!(format!("{v:.2}"), cpk);
        seen += 1;
    }
    assert_eq!(seen, 4, "{text}");

    // Every abbreviation of the terminal's table is defined in its footer.
    for def in [
        "LSL/USL: lower/upper specification limit",
        "Cp = (USL - LSL) / 6 sigma",
        "Cpk = distance from the mean",
        "PPM: parts per million",
        "WC half: worst-case half-width",
        "RSS sigma: root-sum-square stack",
        "high-low-median (HLM) runs",
    ] {
        assert!(text.contains(def), "{def} missing: {text}");
    }

    // What drives the force: summary.json, the terminal's verdict and the report's verdict
    // section (before section 2, so on the report's first screen).
    let fc = &summary["mechanism"]["force_contributions"];
    let top = fc["contributors"][0]["source"].as_str().unwrap();
    assert_eq!(top, "variation flight_torsion");
    let share = fc["contributors"][0]["variance_share"].as_f64().unwrap();
    assert!(share > 0.99, "{share}");
    assert!(
        text.contains(&format!(
            "  force driven by   {top} ({:.1} % of the max actuator force's HLM variance)",
            share * 100.0
        )),
        "{text}"
    );
    let verdict = &html[html.find("<section id=\"verdict\">").unwrap()
        ..html.find("<section id=\"study\">").unwrap()];
    assert!(verdict.contains("What drives the actuator force"));
    assert!(verdict.contains(&format!("<td class=\"name\">{top}</td>")));
}
