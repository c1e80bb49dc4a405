//! `[[stack]]` dimension chains against their closed forms: the shipped gap stack (1D and the
//! same stack of 3-D parts), capability, worst case, RSS and contributors, through the same
//! runner and result as any measure.

use flapstack::montecarlo::NoObserver;
use flapstack::study::result::{MeasureResult, StudyResult, Timing};
use flapstack::study::run::{Provenance, Study, finish};
use std::path::Path;

fn parse(name: &str, text: String) -> flapstack::input::AssemblyFile {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assemblies")
        .join(name);
    flapstack::input::parse(&p, text).unwrap_or_else(|e| panic!("{e}"))
}

fn load(name: &str) -> flapstack::input::AssemblyFile {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assemblies")
        .join(name);
    flapstack::input::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs the file's study with `n` samples at confidence 0.99.
fn study(file: &flapstack::input::AssemblyFile, n: u64) -> StudyResult {
    let asm = file.assembly.as_ref().expect("tolerance model");
    let study = Study::new(asm, None).unwrap();
    let partial = study.run(n, 7, None, None, &NoObserver).unwrap();
    let prov = Provenance {
        name: &file.name,
        description: &file.description,
        fingerprint: &file.fingerprint,
        warnings: vec![],
        assumptions: vec![],
        tolerance_scale: 1.0,
    };
    let timing = Timing {
        elapsed_s: 0.0,
        samples_per_s: 0.0,
        threads: 1,
        date: String::new(),
        peak_rss_bytes: None,
    };
    finish(&study, &partial, 0.99, prov, timing).unwrap()
}

fn measure<'a>(r: &'a StudyResult, name: &str) -> &'a MeasureResult {
    r.measures.iter().find(|m| m.name == name).unwrap()
}

/// The closed form of the four-contributor gap stack (see `assemblies/gap_stack.toml`): mean,
/// sigma, worst-case half-width, Pp, Ppk (SI).
fn gap_closed_form() -> (f64, f64, f64, f64, f64) {
    let mean = 50e-3 - 45e-3 - 2.025e-3 - 2e-3;
    let sigma = ((0.10e-3f64 / 3.0).powi(2)
        + (0.08e-3f64 / 3.0).powi(2)
        + (0.25e-3f64).powi(2) / 12.0
        + (0.05e-3f64 / 3.0).powi(2))
    .sqrt();
    let wc = 0.10e-3 + 0.08e-3 + 0.125e-3 + 0.05e-3;
    let pp = (1.5e-3 - 0.5e-3) / (6.0 * sigma);
    let ppk = (mean - 0.5e-3) / (3.0 * sigma);
    (mean, sigma, wc, pp, ppk)
}

/// Mean, sigma, Pp and Ppk of a Monte Carlo measure against the closed form: the mean within
/// 4 standard errors, sigma within 1 %, the closed-form Pp and Ppk inside their 99 % intervals;
/// worst case and RSS (linear chain: exact) to rounding.
fn check_gap(m: &MeasureResult, n: u64) {
    let (mean, sigma, wc, pp, ppk) = gap_closed_form();
    let c = &m.mc.capability;
    assert!((m.nominal - mean).abs() < 1e-12, "nominal {}", m.nominal);
    assert!(
        (c.mean - mean).abs() < 4.0 * sigma / (n as f64).sqrt(),
        "mean {} vs {mean}",
        c.mean
    );
    assert!(
        (c.sigma_overall / sigma - 1.0).abs() < 0.01,
        "sigma {} vs {sigma}",
        c.sigma_overall
    );
    let (p, k) = (c.pp.unwrap(), c.ppk.unwrap());
    assert!(p.lower <= pp && pp <= p.upper, "Pp {p:?} vs {pp}");
    assert!(k.lower <= ppk && ppk <= k.upper, "Ppk {k:?} vs {ppk}");
    assert!((p.value / pp - 1.0).abs() < 0.01, "Pp {} vs {pp}", p.value);
    assert!(
        (k.value / ppk - 1.0).abs() < 0.01,
        "Ppk {} vs {ppk}",
        k.value
    );
    assert!(
        (m.worst_case_half - wc).abs() < 1e-12,
        "WC {}",
        m.worst_case_half
    );
    assert!((m.rss_sigma - sigma).abs() < 1e-12, "RSS {}", m.rss_sigma);
    // Every sample inside the worst case.
    assert!(c.min >= mean - wc - 1e-12 && c.max <= mean + wc + 1e-12);
    assert_eq!(m.lsl, Some(0.5e-3));
    assert_eq!(m.usl, Some(1.5e-3));
}

#[test]
fn the_1d_gap_stack_matches_its_closed_form() {
    let file = load("gap_stack.toml");
    let n = 400_000;
    let r = study(&file, n);
    let m = measure(&r, "gap");
    assert_eq!(m.unit, "mm");
    check_gap(m, n);
    // Contributors: the gasket (uniform, 0.25 mm zone) carries the largest share,
    // 0.25^2/12 / sigma^2.
    let (_, sigma, ..) = gap_closed_form();
    let top = &m.contributors[0];
    assert_eq!(top.source, "gap.gasket");
    let share = (0.25e-3f64).powi(2) / 12.0 / (sigma * sigma);
    assert!(
        (top.variance_share - share).abs() < 1e-9,
        "{top:?} vs {share}"
    );
    // The gasket's HLM ends are its zone 1.90..2.15 mm, subtracted.
    // At 1.90 mm the gap is 50 - 45 - 1.90 - 2 = 1.10 mm, at 2.15 mm it is 0.85 mm.
    assert!((top.low - 1.10e-3).abs() < 1e-12, "{top:?}");
    assert!((top.high - 0.85e-3).abs() < 1e-12, "{top:?}");
}

#[test]
fn a_chain_mixes_a_measure_of_the_3d_assembly_with_1d_contributors() {
    // The textbook four-block stack's lid gap (closed form in linear_stack.toml: 0.5 mm,
    // sigma 0.038944 mm) minus a shim 0.30 +0.02/-0.04 triangular.
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/linear_stack.toml"),
    )
    .unwrap();
    let text = format!(
        "{base}\n[[stack]]\nname = \"shim_gap\"\nlsl = 0.1\nusl = 0.3\ncontributors = [\n  \
         {{ measure = \"lid_gap\" }},\n  {{ name = \"shim\", nominal = 0.30, plus = 0.02, \
         minus = 0.04, dist = \"triangular\", sign = -1 }},\n]\n"
    );
    let file = parse("linear_stack.toml", text);
    let n = 200_000;
    let r = study(&file, n);
    let lid = measure(&r, "lid_gap");
    let m = measure(&r, "shim_gap");
    // Triangular on [0.26, 0.32]: mean 0.29, sigma 0.06 / sqrt(24).
    let shim_sigma = 0.06e-3 / 24f64.sqrt();
    let sigma = (0.038944e-3f64.powi(2) + shim_sigma * shim_sigma).sqrt();
    assert!(
        (m.nominal - (0.5e-3 - 0.29e-3)).abs() < 1e-12,
        "{}",
        m.nominal
    );
    assert!(
        (m.rss_sigma / sigma - 1.0).abs() < 1e-4,
        "{} vs {sigma}",
        m.rss_sigma
    );
    assert!((m.mc.capability.sigma_overall / sigma - 1.0).abs() < 0.01);
    assert!(
        (m.worst_case_half - (lid.worst_case_half + 0.03e-3)).abs() < 1e-12,
        "{} vs {}",
        m.worst_case_half,
        lid.worst_case_half
    );
    // The same samples: the chain's mean is the lid gap's mean minus the shim's.
    let se = sigma / (n as f64).sqrt();
    assert!((m.mc.capability.mean - (lid.mc.capability.mean - 0.29e-3)).abs() < 4.0 * se);
    // The geometric contributors appear in the chain's own contributor table.
    let names: Vec<&str> = m.contributors.iter().map(|c| c.source.as_str()).collect();
    assert!(names.contains(&"shim_gap.shim"), "{names:?}");
    assert!(names.len() >= 6, "{names:?}");
}

/// The message of a file that must not load.
fn refused(text: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/bad_stack.toml");
    flapstack::input::parse(&p, text.to_string())
        .err()
        .unwrap_or_else(|| panic!("loaded:\n{text}"))
        .to_string()
}

#[test]
fn bad_chains_are_refused_naming_the_line_and_field() {
    let head = "[assembly]\nname = \"s\"\n\n[[stack]]\nname = \"g\"\ncontributors = [\n";
    let cases = [
        (
            "  { name = \"a\", nominal = 1, tol = 0.1, sign = 2 },\n",
            "sign is +1 or -1",
        ),
        (
            "  { name = \"a\", nominal = 1, plus = 0.1 },\n",
            "needs both `plus` and `minus`",
        ),
        (
            "  { name = \"a\", nominal = 1, tol = 0.1, sigma = 0.1 },\n",
            "give one tolerance",
        ),
        (
            "  { name = \"a\", nominal = 1, tol = -0.1 },\n",
            "is a magnitude",
        ),
        (
            "  { name = \"a\", nominal = 1, plus = -0.2, minus = 0.1 },\n",
            "is empty",
        ),
        ("  { measure = \"nope\" },\n", "unknown measure `nope`"),
        (
            "  { name = \"a\", nominal = \"1 deg\", tol = 0.1 },\n",
            "contributors[0].nominal",
        ),
        (
            "  { name = \"a\", nominal = 1, tol = 0.1, dist = \"flat\" },\n",
            "valid: normal",
        ),
        (
            "  { name = \"a\", nominal = 1 },\n  { name = \"a\", nominal = 2 },\n",
            "appears twice",
        ),
        ("  { tol = 0.1 },\n", "needs `name`"),
    ];
    for (body, want) in cases {
        let msg = refused(&format!("{head}{body}]\n"));
        assert!(msg.contains(want), "{body}: {msg}");
        let line = 6 + body.lines().count();
        assert!(
            msg.contains(&format!("bad_stack.toml:{line}:")),
            "{body}: {msg}"
        );
        assert!(msg.contains("stack `g`"), "{body}: {msg}");
    }
    let msg = refused(&format!(
        "{head}  {{ name = \"a\", nominal = 1 }},\n]\nunit = \"kN\"\n"
    ));
    assert!(msg.contains("not a length or angle unit"), "{msg}");
    let msg = refused(&format!(
        "{head}  {{ name = \"a\", nominal = 1 }},\n]\nlsl = 2\nusl = 1\n"
    ));
    assert!(msg.contains("LSL 2 must be below USL 1"), "{msg}");
}

#[test]
fn an_angular_chain_in_degrees() {
    // Three angles: 90 +/-0.25 deg + 45 +/-0.10 deg - 135 (sigma 0.05 deg): nominal 0, sigma
    // sqrt((0.25/3)^2 + (0.10/3)^2 + 0.05^2) deg.
    let text = "[assembly]\nname = \"a\"\n\n[[stack]]\nname = \"corner\"\nunit = \"deg\"\n\
                lsl = -0.3\nusl = 0.3\ncontributors = [\n  { name = \"a\", nominal = 90, tol = \
                0.25 },\n  { name = \"b\", nominal = \"45 deg\", tol = \"6 arcmin\" },\n  { name \
                = \"c\", nominal = 135, sigma = 0.05, sign = -1 },\n]\n";
    let file = parse("angles.toml", text.to_string());
    let r = study(&file, 100_000);
    let m = measure(&r, "corner");
    assert_eq!(m.unit, "deg");
    let sigma = ((0.25f64 / 3.0).powi(2) + (0.10f64 / 3.0).powi(2) + 0.05f64.powi(2))
        .sqrt()
        .to_radians();
    assert!(m.nominal.abs() < 1e-12);
    assert!(
        (m.rss_sigma / sigma - 1.0).abs() < 1e-9,
        "{} vs {sigma}",
        m.rss_sigma
    );
    assert!((m.mc.capability.sigma_overall / sigma - 1.0).abs() < 0.015);
    assert_eq!(m.usl, Some(0.3f64.to_radians()));
}

#[test]
fn the_3d_gap_stack_matches_the_closed_form_and_the_1d_chain() {
    let n = 400_000;
    let d3 = study(&load("gap_stack_3d.toml"), n);
    let d1 = study(&load("gap_stack.toml"), n);
    let (m3, m1) = (measure(&d3, "gap"), measure(&d1, "gap"));
    check_gap(m3, n);
    // The two models agree: the same linear stack, so the same HLM ends and shares.
    assert!((m3.nominal - m1.nominal).abs() < 1e-12);
    assert!((m3.rss_sigma - m1.rss_sigma).abs() < 1e-12);
    assert!((m3.worst_case_half - m1.worst_case_half).abs() < 1e-12);
    let shares = |m: &MeasureResult| -> Vec<f64> {
        m.contributors.iter().map(|c| c.variance_share).collect()
    };
    for (a, b) in shares(m3).iter().zip(shares(m1)) {
        assert!((a - b).abs() < 1e-9, "{:?} vs {:?}", shares(m3), shares(m1));
    }
    assert_eq!(m3.contributors[0].source, "gasket.top profile");
    // Their Monte Carlo estimates agree within the sampling error of two independent runs.
    let (c3, c1) = (&m3.mc.capability, &m1.mc.capability);
    let se = m1.rss_sigma * (2.0 / n as f64).sqrt();
    assert!(
        (c3.mean - c1.mean).abs() < 4.0 * se,
        "{} vs {}",
        c3.mean,
        c1.mean
    );
    assert!((c3.sigma_overall / c1.sigma_overall - 1.0).abs() < 0.015);
}

/// The shipped 3-D gap stack with one tolerance line replaced.
fn gap_3d_with(old: &str, new: &str) -> String {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/gap_stack_3d.toml"),
    )
    .unwrap();
    assert!(text.contains(old), "{old}");
    text.replace(old, new)
}

#[test]
fn zones_off_the_drawn_nominal_load_without_redrawing_the_part() {
    // The gasket's zone wholly above its drawn face: 2 +0.20/+0.10 (minus = -0.10), uniform:
    // the gap's mean is 1 - 0.15 mm and the gasket's sigma 0.10 / sqrt(12).
    let gasket = "plus = \"0.15 mm\", minus = \"0.10 mm\"";
    let file = parse(
        "gap_stack_3d.toml",
        gap_3d_with(gasket, "plus = \"0.20 mm\", minus = \"-0.10 mm\""),
    );
    let r = study(&file, 50_000);
    let m = measure(&r, "gap");
    let sigma = ((0.10e-3f64 / 3.0).powi(2)
        + (0.08e-3f64 / 3.0).powi(2)
        + (0.10e-3f64).powi(2) / 12.0
        + (0.05e-3f64 / 3.0).powi(2))
    .sqrt();
    assert!((m.nominal - 0.85e-3).abs() < 1e-12, "{}", m.nominal);
    assert!(
        (m.rss_sigma - sigma).abs() < 1e-12,
        "{} vs {sigma}",
        m.rss_sigma
    );
    // A mean shift on a datum face (the bracket's top, which the gasket sits on) is accepted
    // too: the drawing is checked at zero deviation, the nominal result is at the means.
    let file = parse(
        "gap_stack_3d.toml",
        gap_3d_with(
            "value = \"0.10 mm\", datums = \"A\"",
            "value = \"0.10 mm\", mean_shift = \"0.04 mm\", datums = \"A\"",
        ),
    );
    let r = study(&file, 50_000);
    assert!((measure(&r, "gap").nominal - (0.975e-3 - 0.04e-3)).abs() < 1e-12);
    // An empty zone, and limits on a tolerance that has none, are refused with the field.
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/gap_stack_3d.toml");
    let bad = gap_3d_with(gasket, "plus = \"-0.10 mm\", minus = \"0.05 mm\"");
    let msg = flapstack::input::parse(&p, bad).unwrap_err().to_string();
    assert!(
        msg.contains("is empty") && msg.contains("gap_stack_3d.toml:"),
        "{msg}"
    );
    let bad = gap_3d_with(
        "kind = \"profile\", value = \"0.16 mm\"",
        "kind = \"flatness\", plus = \"0.16 mm\", minus = \"0 mm\"",
    );
    let msg = flapstack::input::parse(&p, bad).unwrap_err().to_string();
    assert!(msg.contains("not of a flatness"), "{msg}");
}

#[test]
fn an_orientation_tolerance_in_degrees() {
    // A face tilted within +/-0.25 deg (normal, 3 sigma) about both in-plane axes: its angle to
    // the floor about x has sigma 0.25/3 deg (to first order; the second-order coupling of the
    // two tilts is below 1e-5 relative).
    let text = "[assembly]\nname = \"tilt\"\n\n[[part]]\nname = \"p\"\nfeature = [\n  \
                { name = \"floor\", kind = \"plane\", origin = \"0, 0, 0 mm\", normal = [0, 0, 1] },\n  \
                { name = \"face\", kind = \"plane\", origin = \"0, 0, 10 mm\", normal = [0, 0, 1] },\n]\n\
                tolerance = [{ feature = \"face\", kind = \"orientation\", angle = \"0.25 deg\" }]\n\n\
                [[move]]\nkind = \"fixed\"\npart = \"p\"\n\n[[measure]]\nname = \"tilt\"\nkind = \
                \"angle\"\nfrom = \"p.floor\"\nto = \"p.face\"\nabout = [1, 0, 0]\n";
    let file = parse("tilt.toml", text.to_string());
    let n = 100_000;
    let r = study(&file, n);
    let m = measure(&r, "tilt");
    let sigma = (0.25f64 / 3.0).to_radians();
    assert!((m.mc.capability.sigma_overall / sigma - 1.0).abs() < 0.01);
    assert!((m.worst_case_half / 0.25f64.to_radians() - 1.0).abs() < 1e-4);
    let both = text.replace(
        "angle = \"0.25 deg\"",
        "angle = \"0.25 deg\", value = \"0.1 mm\"",
    );
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/tilt.toml");
    let msg = flapstack::input::parse(&p, both).unwrap_err().to_string();
    assert!(msg.contains("not both"), "{msg}");
}

/// A washer (bottom face, bore, top face) on a plate's face and pin: no third datum.
const WASHER: &str = r#"[assembly]
name = "washer"

[[part]]
name = "plate"
feature = [
  { name = "face", kind = "plane", origin = "0, 0, 0 mm", normal = [0, 0, 1] },
  { name = "pin", kind = "pin", origin = "50, 50, 0 mm", axis = [0, 0, 1], diameter = "8 mm" },
]

[[part]]
name = "washer"
datums = ["bottom", "bore"]
feature = [
  { name = "bottom", kind = "plane", origin = "50, 50, 0 mm", normal = [0, 0, -1] },
  { name = "bore", kind = "hole", origin = "50, 50, 0 mm", axis = [0, 0, 1], diameter = "8.2 mm" },
  { name = "top", kind = "plane", origin = "50, 50, 3 mm", normal = [0, 0, 1] },
]
tolerance = [{ feature = "top", kind = "profile", value = "0.06 mm", datums = "A" }]

[[move]]
kind = "fixed"
part = "plate"

[[move]]
kind = "locate"
part = "washer"
onto = ["plate.face", "plate.pin"]

[[measure]]
name = "height"
kind = "distance"
from = "plate.face"
to = "washer.top"
direction = [0, 0, 1]
"#;

#[test]
fn an_axisymmetric_part_locates_on_a_plane_and_a_pin_alone() {
    let file = parse("washer.toml", WASHER.to_string());
    assert!(
        file.warnings
            .iter()
            .any(|w| w.to_string().contains("symmetric about the axis") && w.is_note()),
        "{:?}",
        file.warnings
    );
    let n = 100_000;
    let r = study(&file, n);
    let m = measure(&r, "height");
    // The bore's float moves the washer across the axis only: the height is 3 mm with the top
    // face's profile, sigma 0.03 / 3 mm.
    assert!((m.nominal - 3e-3).abs() < 1e-12);
    assert!((m.rss_sigma - 0.01e-3).abs() < 1e-12, "{}", m.rss_sigma);
    assert!((m.mc.capability.sigma_overall / 0.01e-3 - 1.0).abs() < 0.01);
    // A feature off the axis would turn with the free rotation: refused, naming it.
    let off = WASHER.replace(
        "  { name = \"top\"",
        "  { name = \"tab\", kind = \"point\", origin = \"60, 50, 3 mm\" },\n  { name = \"top\"",
    );
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("assemblies/washer.toml");
    let msg = flapstack::input::parse(&p, off).unwrap_err().to_string();
    assert!(msg.contains("`washer.tab` is not symmetric"), "{msg}");
}
