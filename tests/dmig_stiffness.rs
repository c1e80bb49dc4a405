//! The panel stiffness from Nastran DMIG files: the paper's Table 1 written in every card
//! format reads into the same `PanelStiffness` as the CSV, bit for bit; `flapstack solve` on
//! the shipped DMIG twin of `paper_table2.toml` prints the same forces; errors in the assembly
//! or the DMIG file name the line; the shipped punch files are what `examples/panel_fe.rs`
//! regenerates and read back to the FE model's matrix.

use std::path::{Path, PathBuf};

use flapstack::fe::shipped;
use flapstack::input::dmig::read_matrix;
use flapstack::input::{Source, load};

mod cli_common;
use cli_common::{exec, root};

/// Table 1 as written in the CSV: labels (after `shipped::PAPER_LABELS`) and cell texts.
fn table1() -> (Vec<(u32, u8)>, Vec<Vec<String>>) {
    let csv =
        std::fs::read_to_string(root().join("assemblies/paper_table1_stiffness_kN_per_m.csv"))
            .unwrap();
    let mut lines = csv.lines();
    let labels = lines
        .next()
        .unwrap()
        .split(',')
        .skip(1)
        .map(|n| shipped::PAPER_LABELS.iter().find(|p| p.0 == n).unwrap().1)
        .collect();
    let cells = lines
        .map(|l| l.split(',').skip(1).map(String::from).collect())
        .collect();
    (labels, cells)
}

/// The stiffness matrix (canonical order) of an assembly file, as bits.
fn matrix_bits(path: &Path) -> Vec<u64> {
    let file = load(path).unwrap_or_else(|e| panic!("{e}"));
    let m = file.mechanism.unwrap();
    m.spec()
        .stiffness
        .matrix()
        .iter()
        .map(|v| v.to_bits())
        .collect()
}

/// The DMIG twin of paper_table2.toml, reading `pch` in `dir`.
fn write_case(dir: &Path, pch: &str, text: &str) -> PathBuf {
    std::fs::write(dir.join(pch), text).unwrap();
    let toml = std::fs::read_to_string(root().join("assemblies/paper_table2_dmig.toml"))
        .unwrap()
        .replace("paper_table1_stiffness.pch", pch);
    let p = dir.join(format!("{pch}.toml"));
    std::fs::write(&p, toml).unwrap();
    p
}

/// Nastran's implicit exponent form of a value (`6.29252+4`), its shortest round trip.
fn implicit(v: f64) -> String {
    let s = format!("{v:e}");
    let (m, e) = s.split_once('e').unwrap();
    let m = if m.contains('.') {
        m.to_string()
    } else {
        format!("{m}.")
    };
    if e.starts_with('-') {
        format!("{m}{e}")
    } else {
        format!("{m}+{e}")
    }
}

/// Entries (column j, row i) of a triangle or the whole matrix.
fn entries(n: usize, which: &str) -> Vec<(usize, Vec<usize>)> {
    (0..n)
        .map(|j| {
            let rows = (0..n)
                .filter(|&i| match which {
                    "lower" => i >= j,
                    "upper" => i <= j,
                    _ => true,
                })
                .collect();
            (j, rows)
        })
        .collect()
}

fn small_field(which: &str, ifo: u8) -> String {
    let (labels, cells) = table1();
    let mut t = format!(
        "$ Table 1, small field, {which}\nDMIG    KAAX           0{ifo:>8}       1       0\n"
    );
    for (j, rows) in entries(labels.len(), which) {
        let (gj, cj) = labels[j];
        t.push_str(&format!("DMIG    KAAX    {gj:>8}{cj:>8}        "));
        for (k, &i) in rows.iter().enumerate() {
            // Field 6 on the first card, then two entries per continuation card.
            if k % 2 == 1 {
                // Alternate the continuation markers: `+`, blank, `+C`.
                let first = ["+", "", "+C"][(k / 2) % 3];
                t.push_str(&format!("\n{first:<8}"));
            }
            let (g, c) = labels[i];
            t.push_str(&format!("{g:>8}{c:>8}{:>8}        ", cells[i][j]));
        }
        t.push('\n');
    }
    t
}

fn large_field(which: &str, ifo: u8, d_exponents: bool) -> String {
    let (labels, cells) = table1();
    let mut t = format!(
        "DMIG*   KAAX                           0{ifo:>16}               2\n*                      0\n",
    );
    for (j, rows) in entries(labels.len(), which) {
        let (gj, cj) = labels[j];
        t.push_str(&format!("DMIG*   KAAX            {gj:>16}{cj:>16}\n"));
        for i in rows {
            let (g, c) = labels[i];
            let v = if d_exponents {
                format!("{:E}", cells[i][j].parse::<f64>().unwrap()).replace('E', "D")
            } else {
                cells[i][j].clone()
            };
            t.push_str(&format!("*       {g:>16}{c:>16}{v:>16}\n"));
        }
    }
    t
}

fn free_field(which: &str) -> String {
    let (labels, cells) = table1();
    let mut t = String::from("DMIG,KAAX,0,6,2,0,,,10\n");
    for (j, rows) in entries(labels.len(), which) {
        let (gj, cj) = labels[j];
        // Field 6 on the first card, then two entries (G C A B) per continuation card.
        let mut card: Vec<String> = vec![
            "DMIG".into(),
            "KAAX".into(),
            gj.to_string(),
            cj.to_string(),
            String::new(),
        ];
        for (k, &i) in rows.iter().enumerate() {
            if k % 2 == 1 {
                t.push_str(&card.join(","));
                t.push('\n');
                card = vec![String::new()];
            }
            let (g, c) = labels[i];
            card.extend([
                g.to_string(),
                c.to_string(),
                implicit(cells[i][j].parse().unwrap()),
                String::new(),
            ]);
        }
        t.push_str(&card.join(","));
        t.push('\n');
    }
    t
}

/// Large-field column cards whose entries continue on `*` lines, small-field cards with a tab
/// for field 1, free-field cards continued by `+` lines: one matrix, its columns in turn.
fn mixed() -> String {
    let (labels, cells) = table1();
    let mut t = String::from("DMIG,KAAX,0,6,2\n");
    for (j, rows) in entries(labels.len(), "lower") {
        let (gj, cj) = labels[j];
        match j % 3 {
            0 => {
                t.push_str(&format!("DMIG*   KAAX            {gj:>16}{cj:>16}\n"));
                for i in rows {
                    let (g, c) = labels[i];
                    t.push_str(&format!("*       {g:>16}{c:>16}{:>16}\n", cells[i][j]));
                }
            }
            1 => {
                t.push_str(&format!("DMIG\tKAAX    {gj:>8}{cj:>8}        "));
                for (k, &i) in rows.iter().enumerate() {
                    if k % 2 == 1 {
                        t.push_str("\n\t");
                    }
                    let (g, c) = labels[i];
                    t.push_str(&format!("{g:>8}{c:>8}{:>8}        ", cells[i][j]));
                }
                t.push('\n');
            }
            _ => {
                t.push_str(&format!("DMIG,KAAX,{gj},{cj}\n"));
                for i in rows {
                    let (g, c) = labels[i];
                    t.push_str(&format!("+,{g},{c},{}\n", cells[i][j]));
                }
            }
        }
    }
    t
}

#[test]
fn table1_in_every_card_format_is_the_csv_matrix_to_the_bit() {
    let dir = tempfile::tempdir().unwrap();
    let want = matrix_bits(&root().join("assemblies/paper_table2.toml"));
    let cases = [
        ("small_lower.pch", small_field("lower", 6)),
        ("small_upper.pch", small_field("upper", 6)),
        ("small_square.pch", small_field("square", 1)),
        ("large_lower.pch", large_field("lower", 6, false)),
        ("large_upper_d.pch", large_field("upper", 6, true)),
        ("large_square_d.pch", large_field("square", 1, true)),
        ("free_lower.pch", free_field("lower")),
        ("free_upper.pch", free_field("upper")),
        ("mixed.pch", mixed()),
    ];
    for (name, text) in cases {
        let p = write_case(dir.path(), name, &text);
        assert_eq!(matrix_bits(&p), want, "{name}:\n{text}");
    }
    // The shipped punch file too.
    assert_eq!(
        matrix_bits(&root().join("assemblies/paper_table2_dmig.toml")),
        want
    );
}

fn solve_json(file: &str) -> serde_json::Value {
    let out = exec(&[
        "solve",
        file,
        "--misalign",
        "1=45deg",
        "--stroke",
        "0.4m",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn solve_prints_the_same_forces_from_the_csv_and_the_dmig_file() {
    let csv = solve_json("assemblies/paper_table2.toml");
    let dmig = solve_json("assemblies/paper_table2_dmig.toml");
    for (paper, label) in shipped::PAPER_LABELS.iter().skip(4) {
        let label = format!("{}:{}", label.0, label.1);
        let (a, b) = (&csv["forces_N"][paper], &dmig["forces_N"][&label]);
        assert!(a.is_f64(), "{paper}: {csv}");
        assert_eq!(a, b, "{paper} = {label}");
    }
    // Table 2 itself, kN.
    assert!((dmig["forces_N"]["1:3"].as_f64().unwrap() / 1e3 + 166.5).abs() < 0.1);
    assert!((dmig["forces_N"]["7:1"].as_f64().unwrap() / 1e3 - 147.8).abs() < 0.1);
    assert_eq!(csv["history"], dmig["history"]);
    assert_eq!(csv["max_actuator_force_N"], dmig["max_actuator_force_N"]);
}

/// The error text of loading `toml` (written beside the shipped Table 1 punch file).
fn load_error(dir: &Path, toml: &str) -> String {
    std::fs::copy(
        root().join("assemblies/paper_table1_stiffness.pch"),
        dir.join("paper_table1_stiffness.pch"),
    )
    .unwrap();
    let p = dir.join("case.toml");
    std::fs::write(&p, toml).unwrap();
    load(&p).map(|_| ()).expect_err(toml).to_string()
}

#[test]
fn assembly_errors_name_the_line_and_what_is_valid() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(root().join("assemblies/paper_table2_dmig.toml")).unwrap();
    let line_of = |t: &str, needle: &str| t.lines().position(|l| l.contains(needle)).unwrap() + 1;
    // A matrix name not in the file: at the assembly's line, with the names found.
    let t = good.replace("matrix = \"KAAX\"", "matrix = \"KGG\"");
    let e = load_error(dir.path(), &t);
    assert!(
        e.contains(&format!("case.toml:{}:", line_of(&t, "KGG"))),
        "{e}"
    );
    assert!(e.contains("mechanism.stiffness.matrix"), "{e}");
    assert!(
        e.contains("no DMIG matrix `KGG`; the matrices in it are: KAAX"),
        "{e}"
    );
    // A DOF label not in the matrix: the grids present.
    let t = good.replace("\"4:3\"]", "\"5:3\"]");
    let e = load_error(dir.path(), &t);
    assert!(
        e.contains(&format!("case.toml:{}:", line_of(&t, "5:3"))),
        "{e}"
    );
    assert!(e.contains("unknown DOF `5:3`"), "{e}");
    assert!(
        e.contains("grids (components): 1 (1, 3), 2 (1, 3), 3 (1, 3), 4 (1, 3), 7 (1), 8 (1)"),
        "{e}"
    );
    // Two sources, a matrix without its file, a file without its matrix, a missing file.
    let t = good.replace("matrix = \"KAAX\",", "matrix = \"KAAX\", csv = \"k.csv\",");
    assert!(load_error(dir.path(), &t).contains("exactly one matrix source"));
    let t = good.replace("dmig = \"paper_table1_stiffness.pch\", ", "");
    assert!(load_error(dir.path(), &t).contains("give it with `dmig"));
    let t = good.replace("matrix = \"KAAX\", ", "");
    assert!(load_error(dir.path(), &t).contains("needs `matrix = \"NAME\"`"));
    let t = good.replace("paper_table1_stiffness.pch", "nowhere.pch");
    assert!(load_error(dir.path(), &t).contains("cannot read"));
    // The unit is required, as for every source.
    let t = good.replace(", unit = \"kN/m\"", "");
    assert!(load_error(dir.path(), &t).contains("unit"));
}

#[test]
fn errors_in_the_dmig_file_point_into_it() {
    let dir = tempfile::tempdir().unwrap();
    let text =
        large_field("lower", 6, false).replacen("            -0.7\n", "           -0.7x\n", 1);
    let p = write_case(dir.path(), "bad.pch", &text);
    let line = text.lines().position(|l| l.ends_with("-0.7x")).unwrap() + 1;
    let e = load(&p).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains(&format!("bad.pch:{line}:")), "{e}");
    assert!(e.contains("mechanism.stiffness.dmig"), "{e}");
    assert!(e.contains("(A, the value): `-0.7x` is not a number"), "{e}");
    // A complex matrix.
    let p = write_case(
        dir.path(),
        "c.pch",
        &text.replacen("               2\n", "               3\n", 1),
    );
    let e = load(&p).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("c.pch:1:") && e.contains("complex"), "{e}");
    // An asymmetric square matrix: the stiffness check points at the DMIG entry.
    let sq = small_field("square", 1);
    let bad = sq.replacen(" 599.5", " 599.9", 1);
    // Either entry of the pair: the one changed or its transpose.
    let lines: Vec<usize> = bad
        .lines()
        .enumerate()
        .filter(|(_, l)| l.contains(" 599.9") || l.contains(" 599.5"))
        .map(|(i, _)| i + 1)
        .collect();
    let p = write_case(dir.path(), "asym.pch", &bad);
    let e = load(&p).map(|_| ()).unwrap_err().to_string();
    assert!(e.contains("not symmetric"), "{e}");
    assert!(
        lines.iter().any(|l| e.contains(&format!("asym.pch:{l}:"))),
        "{e} {lines:?}"
    );
}

#[test]
fn shipped_punch_files_are_what_the_example_regenerates() {
    let flap =
        std::fs::read_to_string(root().join("assemblies/three_track_flap_panel.pch")).unwrap();
    let regenerated =
        shipped::punch_file(&shipped::three_track_flap(), "Three-track flap").unwrap();
    assert_eq!(flap, regenerated);
    let csv =
        std::fs::read_to_string(root().join("assemblies/paper_table1_stiffness_kN_per_m.csv"))
            .unwrap();
    let paper =
        std::fs::read_to_string(root().join("assemblies/paper_table1_stiffness.pch")).unwrap();
    assert_eq!(paper, shipped::paper_table1_punch(&csv).unwrap());
}

#[test]
fn the_flap_punch_file_reads_back_to_the_model_matrix() {
    let path = root().join("assemblies/three_track_flap_panel.pch");
    let src = Source::new(&path, std::fs::read_to_string(&path).unwrap());
    let m = read_matrix(&src, "KAAX", "dmig").unwrap();
    assert_eq!((m.ifo, m.tin), (6, 2));
    let c = flapstack::fe::condense(&shipped::three_track_flap()).unwrap();
    let names: Vec<String> = c.labels.iter().map(|(g, k)| format!("{g}:{k}")).collect();
    let mut sorted = names.clone();
    sorted.sort_by_key(|l| {
        let (g, k) = l.split_once(':').unwrap();
        (g.parse::<u32>().unwrap(), k.parse::<u8>().unwrap())
    });
    let got: Vec<&str> = m.labels.iter().map(|l| l.0.as_str()).collect();
    assert_eq!(got, sorted);
    let diag = (0..names.len()).fold(0.0f64, |s, i| s.max(c.k[i][i]));
    for (i, ni) in names.iter().enumerate() {
        for (j, nj) in names.iter().enumerate() {
            let a = got.iter().position(|l| l == ni).unwrap();
            let b = got.iter().position(|l| l == nj).unwrap();
            // Ten significant digits, the lower triangle mirrored; entries below 1e-12 of the
            // largest diagonal are not punched.
            let (lo, hi) = if i >= j { (i, j) } else { (j, i) };
            let want = c.k[lo][hi];
            let tol = 5e-10 * want.abs() + shipped::DROP_BELOW * diag;
            assert!(
                (m.values[a][b] - want).abs() <= tol,
                "({ni}, {nj}): {} vs {want}",
                m.values[a][b]
            );
        }
    }
}
