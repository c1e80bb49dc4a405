//! The HTML report of the shipped fowler_flap study (20 000 samples and its sweep): every
//! section and chart present, clean text (no NaN, inf or script), odd data rendered as "n/a",
//! and, where Chromium is installed, the page opened headless with a screenshot kept under
//! `target/test-artifacts/`.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use flapstack::mechanism::sweep::SweepResult;
use flapstack::study::result::StudyResult;

/// Section ids and headings, in page order.
const SECTIONS: [(&str, &str); 9] = [
    ("verdict", "Verdict"),
    ("study", "Study"),
    ("capability", "Capability"),
    ("distributions", "Distributions"),
    ("contributors", "Contributors"),
    ("pretension", "Pretension per roller"),
    ("mechanism", "Mechanism"),
    ("design", "Design procedure"),
    ("abbreviations", "Abbreviations"),
];

/// The fowler_flap study at 20 000 samples and its design sweep, computed once per binary.
fn fowler() -> &'static (StudyResult, SweepResult) {
    static CELL: OnceLock<(StudyResult, SweepResult)> = OnceLock::new();
    CELL.get_or_init(|| {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/fowler_flap.toml");
        let file = flapstack::input::load(&path).expect("the shipped assembly is valid");
        let asm = file
            .assembly
            .as_ref()
            .expect("fowler_flap has a tolerance model");
        let study = flapstack::study::run::Study::new(asm, file.coupling.as_ref())
            .expect("the study can be set up");
        let partial = study
            .run(
                20_000,
                asm.study.seed,
                None,
                None,
                &flapstack::montecarlo::NoObserver,
            )
            .expect("the study runs");
        let prov = flapstack::study::run::Provenance {
            name: &file.name,
            description: &file.description,
            fingerprint: &file.fingerprint,
            warnings: vec![],
            assumptions: flapstack::study::assumptions::assumptions(file.mechanism.as_ref()),
            tolerance_scale: 1.0,
        };
        let timing = flapstack::study::result::Timing {
            elapsed_s: 1.0,
            samples_per_s: 2e4,
            threads: 1,
            date: "2026-12-13T00:00:00Z".into(),
            peak_rss_bytes: None,
        };
        let result =
            flapstack::study::run::finish(&study, &partial, asm.study.confidence, prov, timing)
                .expect("the study finishes");
        let mech = file
            .mechanism
            .as_ref()
            .expect("fowler_flap has a mechanism");
        let sweep = flapstack::mechanism::sweep::run(
            mech,
            file.sweep.as_ref().expect("a mechanism has sweep settings"),
        );
        (result, sweep)
    })
}

fn fowler_html() -> String {
    let (r, s) = fowler();
    String::from_utf8(flapstack::report::html::render(r, Some((s, &r.assembly))))
        .expect("the report is UTF-8")
}

/// The `<svg …>…</svg>` elements of a page (charts are never nested).
fn svgs(html: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find("<svg") {
        let Some(j) = rest[i..].find("</svg>") else {
            break;
        };
        out.push(&rest[i..i + j + 6]);
        rest = &rest[i + j + 6..];
    }
    out
}

/// Words of the visible text and markup, split at anything that is not a letter or digit.
fn tokens(s: &str) -> impl Iterator<Item = &str> {
    s.split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|t| !t.is_empty())
}

#[test]
fn every_section_and_chart_is_present() {
    let html = fowler_html();
    let (r, _) = fowler();
    let mut last = 0;
    for (id, name) in SECTIONS {
        let at = html
            .find(&format!("<section id=\"{id}\">"))
            .unwrap_or_else(|| panic!("section {id} missing"));
        assert!(at > last, "section {id} out of order");
        last = at;
        assert!(
            html[at..].contains(&format!("{name}</h2>")),
            "heading {name}"
        );
    }
    let charts = svgs(&html);
    // 20 measure histograms (24 measures less 4 interference ones), 6 Pareto charts (measures
    // with limits), the Pareto chart of the max actuator force beside the jam verdict, 4
    // interference histograms, the force envelope, the max-force distribution and exceedance,
    // the sweep chart.
    let pretension = r.pretension.len();
    let with_limits = r
        .measures
        .iter()
        .filter(|m| m.lsl.is_some() || m.usl.is_some())
        .count();
    let expected = (r.measures.len() - pretension) + with_limits + 1 + pretension + 3 + 1;
    assert_eq!(charts.len(), expected, "number of inline charts");
    assert_eq!((r.measures.len(), pretension, with_limits), (24, 4, 5));
    for svg in &charts {
        assert!(
            svg.matches("<rect").count() >= 2 || svg.contains("<path") || svg.contains("<polyline"),
            "chart without drawing elements: {}",
            &svg[..svg.len().min(300)]
        );
        assert!(!svg.contains("no data"), "chart without data");
    }
    // The verdict shows the jam probability with its interval and the missing target.
    let p = r
        .mechanism
        .as_ref()
        .unwrap()
        .jam
        .probability
        .as_ref()
        .unwrap();
    assert_eq!(
        (p.value * 2e4).round(),
        r.mechanism.as_ref().unwrap().jam.events as f64
    );
    // The jam verdict in the study's words (escaped as the template escapes text).
    let words = &r.verdict.jam.as_ref().unwrap().words;
    assert!(
        html.contains(&words.replace('&', "&amp;").replace('\'', "&#39;")),
        "jam target verdict missing: {words}"
    );
    assert!(html.contains("Clopper-Pearson"));
    // Each measure with limits has a capability row and a Pareto chart titled after it.
    for m in r.measures.iter().filter(|m| m.lsl.is_some()) {
        assert!(html.contains(&format!("{}: share of variance", m.name)));
    }
}

#[test]
fn page_is_self_contained_and_free_of_non_numbers() {
    let html = fowler_html();
    for bad in ["NaN", "nan", "inf", "Infinity", "undefined"] {
        assert!(
            tokens(&html).all(|t| t != bad),
            "the page contains the token {bad}"
        );
    }
    assert!(
        !html.contains("<script"),
        "the page must not need JavaScript"
    );
    assert!(!html.contains("http://") || only_svg_namespaces(&html));
    assert!(!html.contains("https://"), "nothing is fetched");
    assert!(!html.contains("{{"), "unfilled template tag");
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<style>"));
    // Rendering is a pure function of the result.
    assert_eq!(html, fowler_html());
}

/// The only `http://` strings allowed are XML namespace names (never fetched).
fn only_svg_namespaces(html: &str) -> bool {
    html.match_indices("http://").all(|(i, _)| {
        html[i..].starts_with("http://www.w3.org/2000/svg")
            || html[i..].starts_with("http://www.w3.org/1999/xlink")
    })
}

#[test]
fn odd_data_renders_as_not_available() {
    let (r, s) = fowler();
    let mut odd = r.clone();
    odd.mechanism = None;
    odd.warnings = vec![flapstack::input::InputWarning {
        severity: flapstack::input::Severity::Warning,
        location: "f.toml:1:1".into(),
        field: "mechanism.clearance".into(),
        message: "clearance below zero <&>".into(),
    }];
    for m in &mut odd.measures {
        m.histogram.edges.clear();
        m.histogram.counts.clear();
        m.mc.capability.mean = f64::NAN;
        m.mc.capability.sigma_overall = f64::INFINITY;
        m.mc.capability.q00135 = f64::NAN;
        m.mc.capability.cpk = None;
        m.rss_sigma = f64::NAN;
        m.contributors.clear();
    }
    for p in &mut odd.pretension {
        p.pretension_m = f64::NAN;
        p.interference_measure = 999;
    }
    odd.timing.elapsed_s = f64::NAN;
    let html = String::from_utf8(flapstack::report::html::render(&odd, Some((s, "x")))).unwrap();
    assert!(tokens(&html).all(|t| t != "NaN" && t != "inf"));
    assert!(html.contains("n/a: the file couples no mechanism"));
    assert!(html.contains("clearance below zero &lt;&amp;&gt;"));
    assert!(html.contains("n/a"));
    // No measures, no pretension, no sweep.
    let mut empty = odd.clone();
    empty.measures.clear();
    empty.pretension.clear();
    let html = String::from_utf8(flapstack::report::html::render(&empty, None)).unwrap();
    for (id, _) in SECTIONS {
        assert!(html.contains(&format!("<section id=\"{id}\">")));
    }
    assert!(html.contains("n/a: the study has no measures."));
    assert!(html.contains("n/a: no design-procedure sweep"));
    assert!(svgs(&html).is_empty());
}

#[test]
fn failing_capability_is_marked_without_colour() {
    let (r, _) = fowler();
    let mut low = r.clone();
    let m = low
        .measures
        .iter_mut()
        .find(|m| m.name == "roller1.clearance")
        .expect("fowler_flap measures roller1.clearance");
    let cpk =
        m.mc.capability
            .cpk
            .as_mut()
            .expect("a measure with limits has a Cpk");
    (cpk.value, cpk.lower, cpk.upper) = (1.1, 1.05, 1.15);
    // The verdict is judged from the figures, so judge it again.
    low.verdict = flapstack::study::verdict::Verdict::of(&low);
    let html = String::from_utf8(flapstack::report::html::render(&low, None)).unwrap();
    std::fs::write(artifacts().join("report_failing_row.html"), &html).expect("artifact");
    // One more bold row (the shipped flap's interference rows are bold already: every roller
    // carries the assembly pretension), with the symbol; the verdict names it and the card is
    // double-ruled.
    let base = String::from_utf8(flapstack::report::html::render(r, None)).unwrap();
    let fails = |h: &str| h.matches("<tr class=\"fail\">").count();
    assert_eq!(fails(&html), fails(&base) + 1);
    let at = html
        .match_indices("<tr class=\"fail\">")
        .map(|(i, _)| i)
        .find(|&i| html[i..].starts_with("<tr class=\"fail\"><td class=\"name\">roller1.clearance"))
        .expect("the roller1.clearance row is bold");
    let row = &html[at..];
    let row = &row[..row.find("</tr>").unwrap()];
    assert!(row.contains("roller1.clearance") && row.contains("✗ Cpk &lt; 1.33"));
    assert!(row.contains(">1.10<") && row.contains("[1.05, 1.15]"));
    // The card shows the worst Cpk: the lowered clearance (the interferences are the flap's
    // designed-in pretension, judged by their clearance bands, not failing capabilities), and
    // it is the one failing characteristic.
    assert!(html.contains("<div class=\"big\">1.10</div>"));
    assert!(html.contains("<div class=\"big\">1 of 5</div>"));
    assert!(
        html.contains(
            "roller1.clearance Cpk 1.10, 95 % interval [1.05, 1.15]; target 1.33 NOT met"
        )
    );
    assert!(html.contains("<div class=\"card fail\">"));
}

/// `target/test-artifacts`, created.
fn artifacts() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target"));
    let dir = target.join("test-artifacts");
    std::fs::create_dir_all(&dir).expect("target/test-artifacts can be created");
    dir
}

/// Runs a command with a deadline; returns (success, stdout, stderr).
fn run_with_deadline(cmd: &mut Command, limit: Duration) -> (bool, String, String) {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chromium starts");
    // Drain the pipes on threads so a chatty browser cannot block on a full pipe.
    let mut out = child.stdout.take().expect("piped stdout");
    let mut err = child.stderr.take().expect("piped stderr");
    let t_out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut out, &mut s);
        s
    });
    let t_err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut err, &mut s);
        s
    });
    let start = Instant::now();
    let ok = loop {
        if let Some(status) = child.try_wait().expect("waiting for chromium") {
            break status.success();
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("chromium did not finish within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    (
        ok,
        t_out.join().unwrap_or_default(),
        t_err.join().unwrap_or_default(),
    )
}

#[test]
fn headless_chromium_renders_the_page() {
    let chromium = Path::new("/usr/bin/chromium");
    let html = fowler_html();
    let art = artifacts();
    std::fs::write(art.join("report_fowler_flap.html"), &html).expect("artifact written");
    if !chromium.exists() {
        println!(
            "SKIPPED the browser check: /usr/bin/chromium is not installed (apt-get install \
             chromium); only the static checks of this file ran"
        );
        return;
    }
    let tmp = tempfile::tempdir().expect("temp dir");
    let page = tmp.path().join("report.html");
    std::fs::write(&page, &html).expect("page written");
    let url = format!("file://{}", page.display());
    let shot = tmp.path().join("report-screenshot.png");
    let common = |profile: &str| {
        let mut c = Command::new(chromium);
        c.args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!(
            "--user-data-dir={}",
            tmp.path().join(profile).display()
        ));
        c
    };
    let (ok, _, err) = run_with_deadline(
        common("shot")
            .arg(format!("--screenshot={}", shot.display()))
            .arg("--window-size=1280,4000")
            .arg(&url),
        Duration::from_secs(60),
    );
    assert!(ok, "chromium --screenshot failed: {err}");
    let png = std::fs::read(&shot).expect("chromium wrote the screenshot");
    assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "PNG");
    std::fs::write(art.join("report_fowler_flap.png"), &png).expect("screenshot kept");

    let (ok, dom, err) = run_with_deadline(
        common("dom").arg("--dump-dom").arg(&url),
        Duration::from_secs(60),
    );
    assert!(ok, "chromium --dump-dom failed: {err}");
    for (id, name) in SECTIONS {
        assert!(
            dom.contains(&format!("id=\"{id}\"")),
            "DOM lacks section {id}"
        );
        assert!(dom.contains(name), "DOM lacks heading {name}");
    }
    assert_eq!(svgs(&dom).len(), svgs(&html).len(), "every chart parsed");
    // Console messages (script errors, failed loads) are logged with CONSOLE in the line.
    let console: Vec<&str> = err
        .lines()
        .filter(|l| l.contains("CONSOLE") || l.contains("Failed to load resource"))
        .collect();
    assert!(console.is_empty(), "console messages: {console:#?}");
    println!(
        "chromium rendered the page; screenshot at {}",
        art.join("report_fowler_flap.png").display()
    );
}

#[test]
fn every_abbreviation_of_the_page_is_defined_in_its_glossary() {
    let html = fowler_html();
    let at = html.find("<section id=\"abbreviations\">").unwrap();
    let glossary = &html[at..html[at..].find("</section>").unwrap() + at];
    let terms: Vec<&str> = glossary
        .split("<dt>")
        .skip(1)
        .filter_map(|t| t.split("</dt>").next())
        .collect();
    for abbr in [
        "LSL",
        "USL",
        "MC",
        "C<sub>p</sub>",
        "C<sub>pk</sub>",
        "P<sub>p</sub>",
        "P<sub>pk</sub>",
        "PPM",
        "HLM",
        "WC",
        "RSS",
        "CI",
        "P(jam)",
        "FORM",
        "IS",
        "CoV",
        "DOF",
    ] {
        assert!(
            terms.iter().any(|t| t.contains(abbr)),
            "{abbr} not in the glossary: {terms:?}"
        );
    }
    // The capability table's abbreviated headers carry their meaning as a tooltip.
    let cap = &html[html.find("<table class=\"cap wide\">").unwrap()..];
    let head = &cap[..cap.find("</thead>").unwrap()];
    for title in [
        "lower specification limit",
        "upper specification limit",
        "parts per million",
        "Monte Carlo standard deviation",
    ] {
        assert!(
            head.contains(&format!("<abbr title=\"{title}\">")),
            "{title}"
        );
    }
}
