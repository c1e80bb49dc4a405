//! The reader on each card format against the same matrix written as CSV (bit for bit), and
//! each error at its line.

use std::path::Path;

use super::*;

/// The reference: a symmetric 4 x 4 matrix over a grid's x and z, a second grid's x and a
/// scalar point, written as a labelled CSV.
const CSV: &str = "\
dof,101:1,101:3,102:1,7:0
101:1,62925.2,-0.7,-47041.4,-20152.3
101:3,-0.7,297.6,0.0,1500.0
102:1,-47041.4,0.0,60353.1,0.0015
7:0,-20152.3,1500.0,0.0015,54160.2
";

fn csv_matrix(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .skip(1)
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| l.split(',').skip(1).map(|v| v.parse().unwrap()).collect())
        .collect();
    (names, rows)
}

fn src(text: &str) -> Source {
    Source::new(Path::new("panel.pch"), text.to_string())
}

fn read(text: &str) -> Result<DmigMatrix, DmigError> {
    read_matrix(&src(text), "KAAX", "mechanism.stiffness.dmig")
}

/// The matrix equals the CSV's to the bit, label by label.
fn assert_same_as_csv(text: &str) {
    let m = read(text).unwrap_or_else(|e| panic!("{e:?}\n{text}"));
    let (names, rows) = csv_matrix(CSV);
    let got: Vec<&str> = m.labels.iter().map(|l| l.0.as_str()).collect();
    let mut want: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    // Labels come sorted by grid then component.
    want.sort_by_key(|l| {
        let (g, c) = l.split_once(':').unwrap();
        (g.parse::<u32>().unwrap(), c.parse::<u8>().unwrap())
    });
    assert_eq!(got, want, "{text}");
    for (i, ni) in names.iter().enumerate() {
        for (j, nj) in names.iter().enumerate() {
            let (a, b) = (
                got.iter().position(|l| l == ni).unwrap(),
                got.iter().position(|l| l == nj).unwrap(),
            );
            assert_eq!(
                m.values[a][b].to_bits(),
                rows[i][j].to_bits(),
                "({ni}, {nj}): {} vs {}\n{text}",
                m.values[a][b],
                rows[i][j]
            );
        }
    }
}

/// The line of an error.
fn line_of(e: DmigError) -> (usize, String) {
    match e {
        DmigError::Input(e) => (e.location.line, e.message),
        other => panic!("not a located error: {other:?}"),
    }
}

fn err_line(text: &str) -> (usize, String) {
    line_of(read(text).expect_err(text))
}

#[test]
fn small_field_lower_triangle() {
    // Columns 1-8 field 1, then 8-column fields; B fields blank; one continuation marker in
    // columns 73-80 (ignored), the others blank or `+`.
    assert_same_as_csv(
        "\
$ small field, lower triangle
DMIG    KAAX           0       6       2       0                       4
DMIG    KAAX         101       1             101       1 62925.2
+            101       3    -0.7             102       1-47041.4        +C1
+C1            7       0-20152.3
DMIG    KAAX         101       3             101       3   297.6
               7       0  1500.0
DMIG    KAAX         102       1             102       1 60353.1
+              7       0   .0015
DMIG    KAAX           7                       7        54160.2
",
    );
}

#[test]
fn large_field_upper_triangle_with_d_exponents() {
    assert_same_as_csv(
        "\
$ large field as EXTSEOUT punches it, upper triangle, double precision
DMIG    KAAX           0       6       2       0                       4
DMIG*   KAAX                         101               1
*                    101               1 6.292520000D+04
DMIG*   KAAX                         101               3
*                    101               1-7.000000000D-01
*                    101               3 2.976000000D+02
DMIG*   KAAX                         102               1
*                    101               1-4.704140000D+04
*                    102               1 6.035310000D+04
DMIG*   KAAX                           7               0
*                    101               1-2.015230000D+04
*                    101               3 1.500000000D+03
*                    102               1 1.500000000D-03
*                      7               0 5.416020000D+04
",
    );
}

#[test]
fn free_field_with_implicit_exponents() {
    assert_same_as_csv(
        "\
DMIG,KAAX,0,6,1,0,,,4
dmig,kaax,101,1,,101,1,6.29252+4
,101,3,-7.-1,,102,1,-4.70414+4
+,7,0,-2.01523+4
DMIG, KAAX, 101, 3, , 101, 3, 2.976+2
 , 7, 0, 1.5+3
DMIG,KAAX,102,1,,102,1,6.03531+4,,+A
+A,7,,1.5-3
DMIG,KAAX,7,0,,7,,5.41602E4
",
    );
}

#[test]
fn mixed_continuations_and_tabs() {
    // A large-field card continued by `*` lines, a small-field card continued by a blank
    // field 1 and by `+`, a free-field header, tabs advancing to the next 8-column stop.
    assert_same_as_csv(
        "\
DMIG,KAAX,0,6,2
DMIG*   KAAX                         101               1
*                    101               1         62925.2
*                    101               3            -0.7
*                    102               1        -47041.4
*                      7               0        -20152.3
DMIG\tKAAX\t101\t3\t\t101\t3\t297.6
\t7\t0\t1500.0
DMIG    KAAX         102       1             102       1 60353.1
+              7        1.5000-3
DMIG*,KAAX,7,0
*,7,0,5.41602+4
",
    );
}

#[test]
fn square_form_gives_every_entry() {
    let (names, rows) = csv_matrix(CSV);
    let mut text = String::from("DMIG,KAAX,0,1,2,0,,,4\n");
    for (j, nj) in names.iter().enumerate() {
        let (gj, cj) = nj.split_once(':').unwrap();
        text.push_str(&format!("DMIG,KAAX,{gj},{cj}\n"));
        for (i, ni) in names.iter().enumerate() {
            let (g, c) = ni.split_once(':').unwrap();
            text.push_str(&format!(",{g},{c},{:E}\n", rows[i][j]));
        }
    }
    assert_same_as_csv(&text);
    let m = read(&text).unwrap();
    assert_eq!((m.ifo, m.tin), (1, 2));
}

#[test]
fn square_form_keeps_an_asymmetric_matrix() {
    let m = read(
        "DMIG,KAAX,0,1,1\nDMIG,KAAX,1,1,,1,1,2.0\n,2,1,-1.0\nDMIG,KAAX,2,1,,1,1,-1.5\n,2,1,3.\n",
    )
    .unwrap();
    assert_eq!(m.values, vec![vec![2.0, -1.5], vec![-1.0, 3.0]]);
}

#[test]
fn both_triangles_of_a_symmetric_matrix_must_agree() {
    let ok = "DMIG,KAAX,0,6,2\nDMIG,KAAX,1,1,,1,1,2.0\n,2,1,-1.0\nDMIG,KAAX,2,1,,1,1,-1.0,,+A\n+A,2,1,3.\n";
    assert_eq!(
        read(ok).unwrap().values,
        vec![vec![2.0, -1.0], vec![-1.0, 3.0]]
    );
    let bad = ok.replace(",1,1,-1.0,", ",1,1,-1.1,");
    let (line, msg) = err_line(&bad);
    assert_eq!(line, 4, "{msg}");
    assert!(
        msg.contains("symmetric (IFO 6)") && msg.contains("on line 3"),
        "{msg}"
    );
    assert!(msg.contains("use IFO 1"), "{msg}");
}

#[test]
fn an_entry_given_twice_with_different_values_is_refused() {
    let text = "DMIG,KAAX,0,6,2\nDMIG,KAAX,1,1,,1,1,2.0\nDMIG,KAAX,1,1,,1,1,2.5\n";
    let (line, msg) = err_line(text);
    assert_eq!(line, 3);
    assert!(
        msg.contains("given twice") && msg.contains("line 2"),
        "{msg}"
    );
    // The same value twice is the same matrix.
    let m = read(&text.replace("2.5", "2.")).unwrap();
    assert_eq!(m.values, vec![vec![2.0]]);
}

#[test]
fn number_forms() {
    for (t, v) in [
        ("6.2925+7", 6.2925e7),
        ("-1.5-3", -1.5e-3),
        (".5+2", 50.0),
        ("-.5E1", -5.0),
        ("1.", 1.0),
        ("1.0D-3", 1e-3),
        ("+2.5d+2", 250.0),
        ("7", 7.0),
        ("1.e5", 1e5),
    ] {
        assert_eq!(parse_real(t), Some(v), "{t}");
    }
    for t in [
        "", "E5", ".", "1.0E", "1.0+", "1..0", "nan", "inf", "1.0 E5", "0x10", "1-2-3",
    ] {
        assert_eq!(parse_real(t), None, "{t}");
    }
}

#[test]
fn scalar_points_and_labels() {
    let m = read("DMIG,KAAX,0,6,2\nDMIG,KAAX,9,0,,9,,4.\nDMIG,KAAX,10,3,,9,0,1.\n").unwrap();
    let labels: Vec<&str> = m.labels.iter().map(|l| l.0.as_str()).collect();
    assert_eq!(labels, ["9:0", "10:3"]);
    assert_eq!(m.values, vec![vec![4.0, 1.0], vec![1.0, 0.0]]);
    assert_eq!(grids_present(labels).unwrap(), "9 (0), 10 (3)".to_string());
}

#[test]
fn several_matrices_in_one_file() {
    let text = "\
DMIG,MAAX,0,6,2
DMIG,MAAX,1,1,,1,1,9.
DMIG,KAAX,0,6,2
DMIG,KAAX,1,1,,1,1,2.
DMIG,PAX,0,9,2,,,,1
";
    assert_eq!(read(text).unwrap().values, vec![vec![2.0]]);
    let m = read_matrix(&src(text), "maax", "f").unwrap();
    assert_eq!((m.name.as_str(), m.values[0][0]), ("MAAX", 9.0));
    match read_matrix(&src(text), "KGG", "f").unwrap_err() {
        DmigError::NoSuchMatrix { name, found } => {
            assert_eq!(name, "KGG");
            assert_eq!(found, ["MAAX", "KAAX", "PAX"]);
            let msg = DmigError::missing_message(&name, &found, "p.pch");
            assert!(msg.contains("MAAX, KAAX, PAX"), "{msg}");
        }
        e => panic!("{e:?}"),
    }
    // Other bulk entries and their continuations are skipped.
    let text = "BEGIN BULK\nGRID,1,,0.,0.,0.\n+,1.,2.\nDMIG,KAAX,0,6,2\nDMIG,KAAX,1,1,,1,1,2.\nENDDATA\nDMIG,KAAX,1,1,,1,1,3.\n";
    assert_eq!(read(text).unwrap().values, vec![vec![2.0]]);
}

#[test]
fn each_error_at_its_line() {
    let head = "$ header\nDMIG    KAAX           0       6       2       0\n";
    let cases: Vec<(String, usize, &str)> = vec![
        // Malformed value (small field).
        (
            format!("{head}DMIG    KAAX           1       1               1       1 1.0x\n"),
            3,
            "field 8 (A, the value): `1.0x` is not a number",
        ),
        // Malformed value on a large-field continuation, reported with its field number.
        (
            format!(
                "{head}DMIG*   KAAX                           1               1\n*                      1               1          1..5\n"
            ),
            4,
            "field 8 (A, the value): `1..5`",
        ),
        // A bad grid and a bad component.
        (
            format!("{head}DMIG,KAAX,1,1,,x1,1,1.0\n"),
            3,
            "field 6 (G, the row's grid): `x1` is not valid",
        ),
        (
            format!("{head}DMIG,KAAX,1,7,,1,1,1.0\n"),
            3,
            "field 4 (CJ, the column's component): `7` is not a component",
        ),
        // A value missing.
        (
            format!("{head}DMIG,KAAX,1,1,,1,1\n"),
            3,
            "field 8 (A, the value) is blank",
        ),
        // B given on a real matrix.
        (
            format!("{head}DMIG,KAAX,1,1,,1,1,1.0,2.0\n"),
            3,
            "the matrix is real (TIN 2), so B stays blank",
        ),
        // Field 5 not blank.
        (
            format!("{head}DMIG,KAAX,1,1,3,1,1,1.0\n"),
            3,
            "field 5 of a DMIG column card is blank",
        ),
        // Complex type, rectangular form, unknown form.
        (
            "DMIG,KAAX,0,6,3\n".to_string(),
            1,
            "type 3 is a complex matrix",
        ),
        ("DMIG,KAAX,0,6,4\n".to_string(), 1, "complex"),
        (
            "DMIG,KAAX,0,2,2\n".to_string(),
            1,
            "form 2 is a rectangular matrix",
        ),
        (
            "DMIG,KAAX,0,5,2\n".to_string(),
            1,
            "`5` is not valid; valid: 6 (symmetric) or 1",
        ),
        // No header, two headers.
        (
            "$\n\nDMIG,KAAX,1,1,,1,1,1.0\n".to_string(),
            3,
            "has no header card",
        ),
        (
            format!("{head}DMIG,KAAX,0,6,2\n"),
            3,
            "second header card (the first is on line 2)",
        ),
        // Layout errors.
        (
            format!("{head}DMIG KAAX 1 1 1 1 1.0\n"),
            3,
            "fixed-field cards have 8-column fields",
        ),
        (
            format!(
                "{head}DMIG    KAAX           1       1               1       1     1.0{:>20}\n",
                "2"
            ),
            3,
            "beyond column 80",
        ),
        (
            "        1       1\nDMIG,KAAX,0,6,2\n".to_string(),
            1,
            "continuation line",
        ),
        (
            format!("{head}DMIG,KAAX,1,1,,1,1,1.0,,2,1,1.0,,3\n"),
            3,
            "free-field line holds field 1, 8 data fields",
        ),
    ];
    for (text, line, words) in cases {
        let (l, msg) = err_line(&text);
        assert!(msg.contains(words), "{msg}\nwanted: {words}\n{text}");
        assert!(msg.contains("DMIG") || msg.contains("field"), "{msg}");
        assert_eq!(l, line, "{msg}\n{text}");
    }
}

#[test]
fn error_columns_point_at_the_field() {
    let text = "DMIG    KAAX           0       6       2\nDMIG    KAAX           1       1               1       1 1.0x\n";
    match read(text).unwrap_err() {
        DmigError::Input(e) => {
            assert_eq!(e.location.to_string(), "panel.pch:2:58");
            assert_eq!(e.field, "mechanism.stiffness.dmig");
        }
        e => panic!("{e:?}"),
    }
}

#[test]
fn spans_point_at_the_value_or_its_mirror() {
    let text = "DMIG,KAAX,0,6,2\nDMIG,KAAX,1,1,,1,1,2.0\n,2,1,-1.0\nDMIG,KAAX,2,1,,2,1,3.\n";
    let s = src(text);
    let m = read(text).unwrap();
    assert_eq!(&text[m.spans[1][0].clone()], "-1.0");
    assert_eq!(&text[m.spans[0][1].clone()], "-1.0");
    assert_eq!(s.at(&m.spans[1][1]).line, 4);
}
