//! The terminal summary and the report of one run say the same: the interference Cpk the
//! terminal's capability table shows is in the report's capability table, and what drives
//! the max actuator force stands beside the jam verdict, in summary.json too.

mod cli_common;
use cli_common::{json, ok, root};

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
    let text = ok(&[
        "run",
        "assemblies/fowler_flap.toml",
        "--samples",
        "20000",
        "--out",
        tmp.path().to_str().unwrap(),
    ]);
    let dir = tmp.path().join("fowler_flap");
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let summary = json(&dir.join("summary.json"));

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
            "driven by {top} ({:.1} % of its HLM variance)",
            share * 100.0
        )),
        "{text}"
    );
    let verdict = &html[html.find("<section id=\"verdict\">").unwrap()
        ..html.find("<section id=\"study\">").unwrap()];
    assert!(verdict.contains("What drives the actuator force"));
    assert!(verdict.contains(&format!("<td class=\"name\">{top}</td>")));
}

/// `s` escaped as the report's template escapes text.
fn escaped(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&#39;")
}

/// Every shipped assembly that runs a study: the `.toml` and `.json` files of `assemblies/`
/// and its tutorial.
fn shipped() -> Vec<String> {
    let mut v = Vec::new();
    for dir in ["assemblies", "assemblies/tutorial"] {
        for e in std::fs::read_dir(root().join(dir)).unwrap() {
            let p = e.unwrap().path();
            if matches!(
                p.extension().and_then(|x| x.to_str()),
                Some("toml" | "json")
            ) {
                v.push(format!(
                    "{dir}/{}",
                    p.file_name().unwrap().to_str().unwrap()
                ));
            }
        }
    }
    v.sort();
    v
}

/// The status a verdict's words state, read from the words alone.
fn stated(words: &str) -> &'static str {
    if words.contains("NOT met") {
        "not_met"
    } else if words.contains("inconclusive") {
        "inconclusive"
    } else if words.contains(" met") {
        "met"
    } else {
        "not_judged"
    }
}

/// Runs `file` with `samples` and checks that the terminal, summary.json and report.html say
/// the verdict in the same words, and that the words state the status summary.json records.
/// Returns summary.json, or `None` for a file with a mechanism alone (no study to run).
fn verdict_of(file: &str, samples: u64) -> Option<serde_json::Value> {
    let tmp = tempfile::tempdir().unwrap();
    let out = cli_common::exec(&[
        "run",
        file,
        "--samples",
        &samples.to_string(),
        "--out",
        tmp.path().to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    if err.contains("the file has no parts and measures to study") {
        return None;
    }
    assert!(out.status.success(), "{file}: {err}");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    // The one report folder of the run.
    let dir = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.is_dir())
        .unwrap();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    let summary = json(&dir.join("summary.json"));
    let v = &summary["verdict"];
    // The terminal's verdict block: one line per part, in this order.
    let block: Vec<&str> = text
        .lines()
        .skip_while(|l| *l != "verdict:")
        .skip(1)
        .take_while(|l| !l.is_empty())
        .collect();
    let mut want = Vec::new();
    for (key, label) in [
        ("jam", "jam probability"),
        ("force", "actuator force"),
        ("capability", "worst capability"),
        ("pretension", "pretension"),
    ] {
        if v[key].is_null() {
            continue;
        }
        let words = v[key]["words"].as_str().unwrap();
        assert!(!words.is_empty(), "{file} {samples}: {key}");
        want.push(format!("  {label:<17} {words}"));
        // The report's verdict section carries the same words.
        let section = &html[html.find("<section id=\"verdict\">").unwrap()..];
        let section = &section[..section.find("</section>").unwrap()];
        assert!(
            section.contains(&escaped(words)),
            "{file} {samples}: report lacks {key} verdict {words:?}"
        );
        if let Some(status) = v[key]["status"].as_str() {
            assert_eq!(stated(words), status, "{file} {samples}: {words}");
        }
    }
    assert_eq!(block, want, "{file} {samples}");
    // The report's sentences count the actuators the file has.
    if let Some(dofs) = summary["mechanism"]["actuator_dofs"].as_array() {
        let two = html.contains("two actuators") || html.contains("both actuators");
        assert_eq!(two, dofs.len() == 2, "{file}: {} actuators", dofs.len());
    }
    // The jam status follows from the recorded interval and target.
    if let (Some(p), Some(t)) = (
        v["jam"]["probability"].as_array(),
        v["jam"]["target"].as_f64(),
    ) {
        let (lo, hi) = (p[1].as_f64().unwrap(), p[2].as_f64().unwrap());
        let status = if hi <= t {
            "met"
        } else if lo > t {
            "not_met"
        } else {
            "inconclusive"
        };
        assert_eq!(v["jam"]["status"], status, "{file} {samples}");
    }
    Some(summary)
}

/// [`verdict_of`] a file that runs a study.
fn same_verdict_everywhere(file: &str, samples: u64) -> serde_json::Value {
    verdict_of(file, samples).unwrap_or_else(|| panic!("{file} runs no study"))
}

#[test]
fn every_shipped_assembly_gives_one_verdict_in_terminal_summary_and_report() {
    let mut studies = 0;
    for file in &shipped() {
        for samples in [1500, 6000, 20000] {
            studies += usize::from(verdict_of(file, samples).is_some());
        }
    }
    // The shipped studies (all but the mechanism-only files), at three sample counts each.
    assert!(studies >= 3 * 12, "{studies}");
}

#[test]
fn the_flap_at_6000_samples_is_not_met_and_its_pretension_designed_in() {
    let s = same_verdict_everywhere("assemblies/fowler_flap.toml", 6000);
    let v = &s["verdict"];
    // Clopper-Pearson 95 % of the recorded count, by the beta quantiles: all of it above 1e-3
    // (the flap's 2.5e-2).
    let jam = &s["mechanism"]["jam"];
    let (k, n) = (
        jam["events"].as_u64().unwrap(),
        jam["trials"].as_u64().unwrap(),
    );
    let (lo, hi) = flapstack::stats::clopper_pearson(k, n, 0.95);
    assert!(1e-3 < lo && lo < hi, "{k} of {n}");
    assert_eq!(v["jam"]["status"], "not_met");
    // Every roller's interference is built in (systematic > 0): not a failing capability.
    for (i, p) in s["pretension"].as_array().unwrap().iter().enumerate() {
        assert!(p["systematic_m"].as_f64().unwrap() > 0.0, "roller {i}");
        let k = p["interference_measure"].as_u64().unwrap() as usize;
        assert_eq!(v["capability"]["measures"][k], "designed_in");
    }
    let worst = v["capability"]["worst"].as_u64().unwrap() as usize;
    let name = s["measures"][worst]["name"].as_str().unwrap();
    assert!(!name.ends_with(".interference"), "{name}");
    // The designed-in pretension is judged by its clearance band: its clearance's Cpk.
    let p = &v["pretension"];
    assert_eq!(p["designed_in"], true);
    let roller = &s["pretension"][p["roller"].as_u64().unwrap() as usize];
    let clearance = format!("{}.clearance", roller["name"].as_str().unwrap());
    let m = s["measures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == clearance.as_str())
        .unwrap();
    let cpk = m["mc"]["capability"]["cpk"]["value"].as_f64().unwrap();
    assert_eq!(p["status"], if cpk >= 1.33 { "met" } else { "not_met" });
    assert!(
        p["words"]
            .as_str()
            .unwrap()
            .contains(&format!("Cpk {cpk:.2}"))
    );
    // The force margin is the limit minus the 99.865 % quantile.
    let f = &v["force"];
    let q = s["mechanism"]["max_force"]["capability"]["q99865"]
        .as_f64()
        .unwrap();
    let limit = s["mechanism"]["actuator_limit_n"].as_f64().unwrap();
    assert_eq!(f["margin_n"].as_f64().unwrap(), limit - q);
}

#[test]
fn a_constant_measure_outside_its_limits_is_the_worst_capability_everywhere() {
    // The distance between two planes of one part that no tolerance moves: 0 mm in every
    // sample, outside [1, 2] mm.
    let mut text = std::fs::read_to_string(root().join("assemblies/linear_stack.toml")).unwrap();
    text.push_str(
        "\n[[measure]]\nname = \"constant_gap\"\nkind = \"distance\"\nfrom = \"housing.floor\"\n\
         to = \"housing.left\"\ndirection = [0, 0, 1]\nlsl = \"1 mm\"\nusl = \"2 mm\"\n",
    );
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("constant.toml");
    std::fs::write(&file, text).unwrap();
    let s = same_verdict_everywhere(file.to_str().unwrap(), 2000);
    let c = &s["verdict"]["capability"];
    let worst = c["worst"].as_u64().unwrap() as usize;
    assert_eq!(s["measures"][worst]["name"], "constant_gap");
    assert_eq!(c["measures"][worst], "constant_outside");
    assert_eq!(c["status"], "not_met");
    assert!(
        c["words"]
            .as_str()
            .unwrap()
            .contains("2000 of 2000 samples outside its limits")
    );
}
