//! Whole-chart tests: every output is parsed by a small strict XML checker written here (tag
//! balance, attribute quoting, entity escapes, XML 1.0 characters, finite numbers), then the
//! drawn elements are counted and their pixel positions compared with hand-computed values.

use super::*;

/// A parsed XML element.
#[derive(Debug, Clone)]
struct Node {
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<Node>,
    /// Unescaped character data directly inside this element, concatenated.
    text: String,
}

impl Node {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(a, _)| a == k)
            .map(|(_, v)| v.as_str())
    }

    /// All descendants (and self) named `name`, document order.
    fn all<'a>(&'a self, name: &str, out: &mut Vec<&'a Node>) {
        if self.name == name {
            out.push(self);
        }
        for c in &self.children {
            c.all(name, out);
        }
    }

    fn find_all(&self, name: &str) -> Vec<&Node> {
        let mut v = Vec::new();
        self.all(name, &mut v);
        v
    }

    /// Descendant groups with the given class.
    fn class(&self, class: &str) -> Vec<&Node> {
        let mut v = Vec::new();
        self.all("g", &mut v);
        let mut all = v;
        let mut svgs = Vec::new();
        self.all("svg", &mut svgs);
        all.extend(svgs);
        all.into_iter()
            .filter(|n| n.attr("class") == Some(class))
            .collect()
    }

    /// All text content below this node (including tspans).
    fn deep_text(&self) -> String {
        let mut s = self.text.clone();
        for c in &self.children {
            s.push_str(&c.deep_text());
        }
        s
    }
}

/// Decodes one entity starting after `&`; returns the char and bytes consumed including `;`.
fn entity(s: &str) -> Result<(char, usize), String> {
    let end = s
        .find(';')
        .ok_or_else(|| format!("unterminated entity near {:?}", &s[..s.len().min(12)]))?;
    let name = &s[..end];
    let c = match name {
        "amp" => '&',
        "lt" => '<',
        "gt" => '>',
        "quot" => '"',
        "apos" => '\'',
        _ if name.starts_with("#x") => u32::from_str_radix(&name[2..], 16)
            .ok()
            .and_then(char::from_u32)
            .ok_or("bad hex char ref")?,
        _ if name.starts_with('#') => name[1..]
            .parse::<u32>()
            .ok()
            .and_then(char::from_u32)
            .ok_or("bad char ref")?,
        _ => return Err(format!("unknown entity &{name};")),
    };
    Ok((c, end + 1))
}

/// Unescapes character data or an attribute value, rejecting raw `<` and bare `&`.
fn unescape(s: &str, in_attr: bool) -> Result<String, String> {
    let mut out = String::new();
    let mut i = 0;
    while i < s.len() {
        let c = s[i..].chars().next().ok_or("utf8")?;
        match c {
            '<' => {
                return Err(format!(
                    "raw '<' in {}",
                    if in_attr { "attribute" } else { "text" }
                ));
            }
            '&' => {
                let (d, n) = entity(&s[i + 1..])?;
                out.push(d);
                i += 1 + n;
                continue;
            }
            '"' if in_attr => return Err("raw '\"' in attribute".into()),
            c if !matches!(c as u32, 0x9 | 0xA | 0xD | 0x20..=0xD7FF | 0xE000..=0xFFFD | 0x10000..=0x10_FFFF) =>
            {
                return Err(format!("character U+{:04X} not allowed in XML", c as u32));
            }
            _ => out.push(c),
        }
        i += c.len_utf8();
    }
    Ok(out)
}

fn is_name(s: &str) -> bool {
    let mut cs = s.chars();
    matches!(cs.next(), Some(c) if c.is_ascii_alphabetic())
        && cs.all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | ':' | '.'))
}

/// Strict parser for the subset of XML the renderer writes (no prolog, comments, CDATA).
fn parse(doc: &str) -> Result<Node, String> {
    let mut stack: Vec<Node> = Vec::new();
    let mut root: Option<Node> = None;
    let mut i = 0;
    let b = doc.as_bytes();
    while i < doc.len() {
        if b[i] == b'<' {
            let end = doc[i..].find('>').ok_or("unterminated tag")? + i;
            let inner = &doc[i + 1..end];
            if let Some(name) = inner.strip_prefix('/') {
                let open = stack.pop().ok_or(format!("stray </{name}>"))?;
                if open.name != name {
                    return Err(format!("</{name}> closes <{}>", open.name));
                }
                match stack.last_mut() {
                    Some(p) => p.children.push(open),
                    None => {
                        if root.is_some() {
                            return Err("two root elements".into());
                        }
                        root = Some(open);
                    }
                }
            } else {
                let self_closing = inner.ends_with('/');
                let inner = inner.strip_suffix('/').unwrap_or(inner);
                let (name, mut rest) = inner.split_at(inner.find(' ').unwrap_or(inner.len()));
                if !is_name(name) {
                    return Err(format!("bad element name {name:?}"));
                }
                let mut node = Node {
                    name: name.to_string(),
                    attrs: Vec::new(),
                    children: Vec::new(),
                    text: String::new(),
                };
                loop {
                    rest = rest.trim_start();
                    if rest.is_empty() {
                        break;
                    }
                    let eq = rest
                        .find('=')
                        .ok_or(format!("attribute without value in <{name}>"))?;
                    let key = &rest[..eq];
                    if !is_name(key) {
                        return Err(format!("bad attribute name {key:?}"));
                    }
                    let after = &rest[eq + 1..];
                    let after = after
                        .strip_prefix('"')
                        .ok_or(format!("unquoted attribute {key} in <{name}>"))?;
                    let close = after.find('"').ok_or("unterminated attribute")?;
                    let val = unescape(&after[..close], true)?;
                    if node.attrs.iter().any(|(k, _)| k == key) {
                        return Err(format!("duplicate attribute {key} in <{name}>"));
                    }
                    node.attrs.push((key.to_string(), val));
                    rest = &after[close + 1..];
                }
                if root.is_some() {
                    return Err("content after the root element".into());
                }
                if self_closing {
                    match stack.last_mut() {
                        Some(p) => p.children.push(node),
                        None => root = Some(node),
                    }
                } else {
                    stack.push(node);
                }
            }
            i = end + 1;
        } else {
            let end = doc[i..].find('<').map_or(doc.len(), |e| e + i);
            let text = unescape(&doc[i..end], false)?;
            match stack.last_mut() {
                Some(p) => p.text.push_str(&text),
                None if text.trim().is_empty() => {}
                None => return Err("text outside the root element".into()),
            }
            i = end;
        }
    }
    if !stack.is_empty() {
        return Err(format!("unclosed <{}>", stack[stack.len() - 1].name));
    }
    root.ok_or("no root element".into())
}

/// Attributes that must hold one finite number.
const NUMERIC: [&str; 16] = [
    "x",
    "y",
    "width",
    "height",
    "cx",
    "cy",
    "r",
    "x1",
    "y1",
    "x2",
    "y2",
    "stroke-width",
    "font-size",
    "fill-opacity",
    "dy",
    "dx",
];

fn check_numbers(n: &Node) -> Result<(), String> {
    for (k, v) in &n.attrs {
        if NUMERIC.contains(&k.as_str()) {
            let f: f64 = v
                .parse()
                .map_err(|_| format!("<{}> {k}={v:?} is not a number", n.name))?;
            if !f.is_finite() {
                return Err(format!("<{}> {k}={v:?} is not finite", n.name));
            }
        }
        if k == "points" || k == "stroke-dasharray" || k == "viewBox" {
            for p in v.split([' ', ',']) {
                let f: f64 = p
                    .parse()
                    .map_err(|_| format!("<{}> {k} holds {p:?}", n.name))?;
                if !f.is_finite() {
                    return Err(format!("<{}> {k} holds {p:?}", n.name));
                }
            }
        }
    }
    n.children.iter().try_for_each(check_numbers)
}

/// Parses `doc` and checks everything a self-contained SVG element must satisfy.
fn check(doc: &str) -> Node {
    let root = parse(doc).unwrap_or_else(|e| panic!("malformed XML: {e}\n{doc}"));
    assert_eq!(root.name, "svg");
    assert_eq!(root.attr("xmlns"), Some("http://www.w3.org/2000/svg"));
    let (w, h) = (root.attr("width").unwrap(), root.attr("height").unwrap());
    assert_eq!(root.attr("viewBox"), Some(format!("0 0 {w} {h}").as_str()));
    for bad in [
        "NaN", "inf", "Infinity", "<script", "<style", "<image", "@import",
    ] {
        assert!(!doc.contains(bad), "output contains {bad:?}");
    }
    // The only URL is the namespace: nothing external is referenced.
    assert_eq!(doc.matches("http").count(), 1);
    check_numbers(&root).unwrap_or_else(|e| panic!("{e}"));
    // Every url(#id) reference resolves to an id in the document.
    let mut ids = Vec::new();
    collect_ids(&root, &mut ids);
    let unique: std::collections::HashSet<_> = ids.iter().collect();
    assert_eq!(unique.len(), ids.len(), "duplicate ids");
    for part in doc.split("url(#").skip(1) {
        let id = &part[..part.find(')').unwrap()];
        assert!(ids.iter().any(|i| i == id), "dangling reference #{id}");
    }
    root
}

fn collect_ids(n: &Node, out: &mut Vec<String>) {
    if let Some(id) = n.attr("id") {
        out.push(id.to_string());
    }
    for c in &n.children {
        collect_ids(c, out);
    }
}

fn points(n: &Node) -> Vec<(f64, f64)> {
    n.attr("points")
        .unwrap()
        .split(' ')
        .map(|p| {
            let (a, b) = p.split_once(',').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect()
}

fn num(n: &Node, k: &str) -> f64 {
    n.attr(k).unwrap().parse().unwrap()
}

/// The plot frame: the root-level unfilled black rect drawn after the layers.
fn frame_rect(root: &Node) -> (f64, f64, f64, f64) {
    let r = root
        .children
        .iter()
        .find(|c| c.name == "rect" && c.attr("fill") == Some("none"))
        .expect("frame rect");
    let (x, y) = (num(r, "x"), num(r, "y"));
    (x, y, x + num(r, "width"), y + num(r, "height"))
}

fn count(root: &Node, class: &str, elem: &str) -> usize {
    root.class(class)
        .iter()
        .map(|g| g.find_all(elem).len())
        .sum()
}

#[test]
fn checker_rejects_malformed_documents() {
    // The checker itself must catch what it is meant to catch.
    assert!(parse("<svg><g></svg>").is_err());
    assert!(parse("<svg a=\"1\" a=\"2\"/>").is_err());
    assert!(parse("<svg>a & b</svg>").is_err());
    assert!(parse("<svg a=1/>").is_err());
    assert!(parse("<svg/><svg/>").is_err());
    assert!(parse("<svg><text>&lt;ok&amp;&#x41;</text></svg>").is_ok());
    let n = Node {
        name: "rect".into(),
        attrs: vec![("x".into(), "NaN".into())],
        children: vec![],
        text: String::new(),
    };
    assert!(check_numbers(&n).is_err());
}

/// One chart using every x-y element at once.
fn kitchen_sink() -> String {
    let xs: Vec<f64> = (0..=30).map(|i| i as f64 * 0.1).collect();
    let f: Vec<f64> = xs.iter().map(|x| 0.04 * x * x).collect();
    let lo: Vec<f64> = f.iter().map(|v| 0.8 * v).collect();
    let hi: Vec<f64> = f.iter().map(|v| 1.25 * v + 0.01).collect();
    let px: Vec<f64> = (0..200).map(|i| (i as f64 * 0.37) % 3.0).collect();
    let py: Vec<f64> = px
        .iter()
        .enumerate()
        .map(|(i, x)| 0.04 * x * x + 0.01 * ((i % 7) as f64 - 3.0))
        .collect();
    Chart::new("Max actuator force vs misalignment", 720.0, 420.0)
        .unwrap()
        .subtitle("seed 42, 10^6 samples")
        .x_axis(Axis::linear("Track misalignment", "deg"))
        .y_axis(Axis::linear("Max actuator force", "kN"))
        .heatmap(
            Heatmap::new(&[2.0, 2.5, 3.0], &[0.3, 0.4, 0.5], &[1.0, 2.0, 3.0, 4.0])
                .unwrap()
                .colour_axis(Axis::linear("Density", "1/kN")),
        )
        .region(Region::new("feasible", &[0.0, 1.5, 1.5, 0.0], &[0.0, 0.0, 0.3, 0.3]).unwrap())
        .region(
            Region::new("jam", &[2.0, 3.0, 3.0], &[0.3, 0.3, 0.45])
                .unwrap()
                .fill(Fill::grey(0.85)),
        )
        .histogram(Histogram::new("hist", &[0.0, 0.5, 1.0], &[0.05, 0.1]).unwrap())
        .band(Band::new("5-95 % band", &xs, &lo, &hi).unwrap())
        .scatter(Scatter::new("samples", &px, &py).unwrap())
        .line(
            Series::new("median", &xs, &f)
                .unwrap()
                .marker(Marker::Circle),
        )
        .line(
            Series::new("limit", &[0.0, 3.0], &[0.4, 0.4])
                .unwrap()
                .style(LineStyle::DashDot),
        )
        .vline(1.0, "LSL")
        .hline(0.35, "USL")
        .annotate(Annotation::new(2.0, 0.16, "knee <here> & \"there\"").dot(true))
        .legend(LegendPosition::TopLeft)
        .render()
}

#[test]
fn every_element_type_on_one_chart() {
    let doc = kitchen_sink();
    let root = check(&doc);
    for class in [
        "heatmap",
        "region",
        "histogram",
        "band",
        "scatter",
        "line",
        "markers",
        "refline",
        "annotation",
        "x-axis",
        "y-axis",
        "grid",
        "colour-bar",
        "legend",
    ] {
        assert!(!root.class(class).is_empty(), "no {class} group");
    }
    let texts: Vec<String> = root
        .find_all("text")
        .iter()
        .map(|t| t.deep_text())
        .collect();
    for want in [
        "Max actuator force vs misalignment",
        "seed 42, 10^6 samples",
        "Max actuator force [kN]",
        "Track misalignment [deg]",
        "Density [1/kN]",
        "feasible",
        "jam",
        "LSL",
        "USL",
        "knee <here> & \"there\"",
        "5-95 % band",
    ] {
        assert!(texts.iter().any(|t| t == want), "missing text {want:?}");
    }
    // 4 heatmap cells, 2 histogram bars, 200 scatter points, 31 markers, 2 regions.
    assert_eq!(count(&root, "heatmap", "rect"), 4);
    assert_eq!(count(&root, "histogram", "rect"), 2);
    assert_eq!(count(&root, "scatter", "circle"), 200);
    assert_eq!(count(&root, "markers", "circle"), 31);
    assert_eq!(count(&root, "region", "polygon"), 2);
    // Legend rows in order of addition: 2 regions, histogram, band, scatter, 2 lines.
    let legend: Vec<String> = root.class("legend")[0]
        .find_all("text")
        .iter()
        .map(|t| t.deep_text())
        .collect();
    assert_eq!(
        legend,
        [
            "feasible",
            "jam",
            "hist",
            "5-95 % band",
            "samples",
            "median",
            "limit"
        ]
    );
    // Deterministic output.
    assert_eq!(doc, kitchen_sink());
}

#[test]
fn histogram_with_ten_bins_has_ten_bars_and_overlays() {
    // Ten bins of width 0.1; pdf of N(0.5, 0.15) overlaid; LSL/USL lines.
    let edges: Vec<f64> = (0..=10).map(|i| i as f64 / 10.0).collect();
    let counts = [2.0, 5.0, 11.0, 20.0, 27.0, 27.0, 20.0, 11.0, 5.0, 2.0];
    let xs: Vec<f64> = (0..=100).map(|i| i as f64 / 100.0).collect();
    let pdf: Vec<f64> = xs
        .iter()
        .map(|x| {
            let z = (x - 0.5) / 0.15;
            (-0.5 * z * z).exp() / (0.15 * (2.0 * std::f64::consts::PI).sqrt())
        })
        .collect();
    let doc = Chart::new("Gap", 600.0, 360.0)
        .unwrap()
        .histogram(Histogram::density("sample", &edges, &counts).unwrap())
        .line(Series::new("normal fit", &xs, &pdf).unwrap())
        .vline(0.1, "LSL")
        .vline(0.9, "USL")
        .render();
    let root = check(&doc);
    assert_eq!(count(&root, "histogram", "rect"), 10);
    assert_eq!(root.class("refline").len(), 2);
    // Bars stand on y = 0, which is the bottom of the frame (auto range starts at 0).
    let (_, _, _, bottom) = frame_rect(&root);
    for r in root.class("histogram")[0].find_all("rect") {
        assert!((num(r, "y") + num(r, "height") - bottom).abs() < 0.02);
    }
    // Equal counts give equal bar heights: bins 4 and 5 (27 each).
    let bars = root.class("histogram")[0].find_all("rect");
    assert_eq!(bars[4].attr("height"), bars[5].attr("height"));
}

#[test]
fn data_maps_to_the_frame_corners_at_axis_ends() {
    // x 0..10, y -5..5 explicit: (0, -5) must land on the bottom-left corner of the frame
    // and (10, 5) on the top-right corner; (5, 0) in the middle.
    for yaxis in [
        Axis::linear("y", "").range(-5.0, 5.0).unwrap(),
        Axis::log10("p", "").range(1e-6, 1.0).unwrap(),
    ] {
        let log = yaxis.kind() == ScaleKind::Log10;
        let (y0, y1, ym) = if log {
            (1e-6, 1.0, 1e-3)
        } else {
            (-5.0, 5.0, 0.0)
        };
        let doc = Chart::new("", 500.0, 300.0)
            .unwrap()
            .x_axis(Axis::linear("x", "").range(0.0, 10.0).unwrap())
            .y_axis(yaxis)
            .line(Series::new("", &[0.0, 5.0, 10.0], &[y0, ym, y1]).unwrap())
            .render();
        let root = check(&doc);
        let (l, t, r, b) = frame_rect(&root);
        let p = points(root.class("line")[0].find_all("polyline")[0]);
        let close = |a: f64, b: f64| (a - b).abs() <= 0.011;
        assert!(close(p[0].0, l) && close(p[0].1, b), "{p:?} vs {l},{b}");
        assert!(close(p[2].0, r) && close(p[2].1, t), "{p:?} vs {r},{t}");
        assert!(close(p[1].0, (l + r) / 2.0) && close(p[1].1, (t + b) / 2.0));
    }
}

#[test]
fn non_finite_values_are_skipped() {
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let doc = Chart::new("t", 400.0, 300.0)
        .unwrap()
        .line(Series::new("a", &[0.0, 1.0, nan, 3.0, 4.0], &[0.0, 1.0, 2.0, inf, 4.0]).unwrap())
        .line(Series::new("b", &[0.0, 1.0, 2.0, 3.0, 4.0], &[1.0, nan, 1.0, 1.0, 1.0]).unwrap())
        .scatter(Scatter::new("s", &[nan, 1.0, inf, 2.0], &[1.0, 1.0, 1.0, -inf]).unwrap())
        .band(
            Band::new(
                "b",
                &[0.0, 1.0, 2.0, 3.0],
                &[0.0, 0.0, nan, 0.0],
                &[1.0, 1.0, 1.0, 1.0],
            )
            .unwrap(),
        )
        .histogram(Histogram::new("h", &[0.0, 1.0, 2.0], &[nan, 1.0]).unwrap())
        .heatmap(Heatmap::new(&[0.0, 1.0, 2.0], &[0.0, 1.0], &[nan, 2.0]).unwrap())
        .vline(nan, "bad")
        .hline(inf, "bad")
        .annotate(Annotation::new(nan, 1.0, "bad"))
        .render();
    let root = check(&doc);
    // Series a: finite points 0,1 then 4 alone -> one polyline of 2 points.
    // Series b: point 1 missing -> 2,3,4 form one polyline; point 0 alone is dropped.
    let lines = root.class("line");
    assert_eq!(lines[0].find_all("polyline").len(), 1);
    assert_eq!(points(lines[0].find_all("polyline")[0]).len(), 2);
    assert_eq!(points(lines[1].find_all("polyline")[0]).len(), 3);
    assert_eq!(count(&root, "scatter", "circle"), 1);
    // Band: samples 0-1 form a quad; samples 2 (NaN) and 3 (alone) draw nothing.
    assert_eq!(count(&root, "band", "polygon"), 1);
    assert_eq!(count(&root, "histogram", "rect"), 1);
    assert_eq!(count(&root, "heatmap", "rect"), 1);
    assert!(root.class("refline").is_empty());
    assert!(root.class("annotation").is_empty());
}

#[test]
fn empty_data_gives_valid_chart_with_note() {
    let no_data = |doc: &str| {
        let root = check(doc);
        root.find_all("text").iter().any(|t| t.text == "no data")
    };
    assert!(no_data(
        &Chart::new("Empty", 400.0, 300.0).unwrap().render()
    ));
    assert!(no_data(
        &Chart::new("Empty", 400.0, 300.0)
            .unwrap()
            .x_axis(Axis::log10("p", ""))
            .line(Series::new("s", &[], &[]).unwrap())
            .histogram(Histogram::new("h", &[], &[]).unwrap())
            .heatmap(Heatmap::new(&[], &[], &[]).unwrap())
            .scatter(Scatter::new("all missing", &[f64::NAN], &[1.0]).unwrap())
            .render()
    ));
    assert!(no_data(
        &BarChart::new("Empty", 400.0, 300.0).unwrap().render()
    ));
    // Data present: no note.
    let doc = Chart::new("x", 400.0, 300.0)
        .unwrap()
        .line(Series::new("s", &[1.0, 2.0], &[1.0, 2.0]).unwrap())
        .render();
    assert!(!no_data(&doc));
}

#[test]
fn text_is_escaped_and_round_trips() {
    let nasty = "F<sub> & \"q\" 'p' >\u{0}";
    let doc = Chart::new(nasty, 400.0, 300.0)
        .unwrap()
        .x_axis(Axis::linear(nasty, "µm"))
        .line(Series::new(nasty, &[0.0, 1.0], &[0.0, 1.0]).unwrap())
        .render();
    let root = check(&doc);
    let want = "F<sub> & \"q\" 'p' >\u{FFFD}";
    assert_eq!(root.find_all("title")[0].text, want);
    assert!(
        root.find_all("text")
            .iter()
            .any(|t| t.text == format!("{want} [µm]"))
    );
}

#[test]
fn line_styles_differ_in_grey_scale() {
    let mut c = Chart::new("styles", 400.0, 300.0).unwrap();
    for i in 0..4 {
        let y = i as f64;
        c = c.line(Series::new(format!("s{i}"), &[0.0, 1.0], &[y, y]).unwrap());
    }
    let root = check(&c.render());
    let dashes: Vec<Option<&str>> = root
        .class("line")
        .iter()
        .map(|g| g.attr("stroke-dasharray"))
        .collect();
    // Solid, dashed, dotted, dash-dot (width 1.6 px): patterns from LineStyle::dasharray.
    assert_eq!(
        dashes,
        [None, Some("6.4 4"), Some("1.6 3.2"), Some("9.6 4 1.6 4")]
    );
    // The legend repeats each pattern.
    let swatches: Vec<Option<&str>> = root.class("legend")[0]
        .find_all("line")
        .iter()
        .map(|l| l.attr("stroke-dasharray"))
        .collect();
    assert_eq!(swatches, dashes);
}

#[test]
fn explicit_ranges_clip_geometry_to_the_frame() {
    let xs: Vec<f64> = (0..=40).map(|i| i as f64 * 0.25).collect();
    let ys: Vec<f64> = xs.iter().map(|x| x * x).collect();
    let doc = Chart::new("clip", 500.0, 300.0)
        .unwrap()
        .x_axis(Axis::linear("x", "").range(2.0, 8.0).unwrap())
        .y_axis(Axis::linear("y", "").range(0.0, 40.0).unwrap())
        .line(Series::new("y = x^2", &xs, &ys).unwrap())
        .band(
            Band::new(
                "b",
                &xs,
                &ys.iter().map(|y| y - 5.0).collect::<Vec<_>>(),
                &ys,
            )
            .unwrap(),
        )
        .region(Region::new("r", &[-100.0, 100.0, 0.0], &[-100.0, -100.0, 1e9]).unwrap())
        .scatter(Scatter::new("s", &xs, &ys).unwrap())
        .render();
    let root = check(&doc);
    let (l, t, r, b) = frame_rect(&root);
    let inside =
        |p: &(f64, f64)| p.0 >= l - 0.01 && p.0 <= r + 0.01 && p.1 >= t - 0.01 && p.1 <= b + 0.01;
    for name in ["polyline", "polygon"] {
        for n in root.find_all(name) {
            assert!(points(n).iter().all(inside), "{name} outside the frame");
        }
    }
    // The polyline through y = x^2 leaves through the top (y = 40) on the chord from
    // x = 6.25 (y = 39.0625) to x = 6.5 (y = 42.25): at x = 6.25 + 0.25 * 0.9375 / 3.1875.
    let run = points(root.class("line")[0].find_all("polyline")[0]);
    let x_exit = l + (6.25 + 0.25 * 0.9375 / 3.1875 - 2.0) / 6.0 * (r - l);
    // Enters at the left edge at y = 4, with no repeated point.
    assert!((run[0].0 - l).abs() < 0.01 && (run[0].1 - (b - 4.0 / 40.0 * (b - t))).abs() < 0.02);
    assert_ne!(run[0], run[1]);
    let last = run[run.len() - 1];
    assert!(
        (last.0 - x_exit).abs() < 0.02 && (last.1 - t).abs() < 0.02,
        "{last:?} vs {x_exit}"
    );
    // Scatter: points with 2 <= x <= 6.25 (x^2 <= 40) on the 0.25 grid: 2.0..6.25 -> 18.
    assert_eq!(count(&root, "scatter", "circle"), 18);
}

#[test]
fn log_axis_for_jam_probabilities() {
    let angle = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0];
    let p = [0.0, 3e-7, 2e-5, 1e-3, 0.04, 0.5];
    let doc = Chart::new("Jam probability", 500.0, 340.0)
        .unwrap()
        .x_axis(Axis::linear("Misalignment", "deg"))
        .y_axis(Axis::log10("Jam probability", "").tick_hint(8))
        .line(
            Series::new("P(jam)", &angle, &p)
                .unwrap()
                .marker(Marker::Square),
        )
        .render();
    let root = check(&doc);
    // Auto range: 3e-7..0.5 widened to decades 1e-7..1 -> labels 10^-7 .. 10^0.
    let y_labels: Vec<String> = root.class("y-axis")[0]
        .find_all("text")
        .iter()
        .filter(|t| t.attr("text-anchor") == Some("end"))
        .map(|t| t.deep_text())
        .collect();
    assert_eq!(y_labels.first().map(String::as_str), Some("10-7"));
    assert_eq!(y_labels.last().map(String::as_str), Some("100"));
    assert!(doc.contains("<tspan"));
    // p = 0 cannot be shown: 5 markers and a 5-point line.
    assert_eq!(count(&root, "markers", "rect"), 5);
    assert_eq!(
        points(root.class("line")[0].find_all("polyline")[0]).len(),
        5
    );
    // Decades are evenly spaced: 1e-3 sits 4/7 of the way up from 1e-7.
    let (_, t, _, b) = frame_rect(&root);
    let run = points(root.class("line")[0].find_all("polyline")[0]);
    let y_1e3 = b - 4.0 / 7.0 * (b - t);
    assert!((run[2].1 - y_1e3).abs() < 0.02, "{} vs {y_1e3}", run[2].1);
}

#[test]
fn heatmap_cells_and_colour_bar() {
    // 3 x 2 grid, one NaN: 5 cells. Colour bar: 64 slices, labelled ticks, unit title.
    let v = [1e-6, 1e-5, 1e-4, 1e-3, f64::NAN, 1e-1];
    let doc = Chart::new("P(jam) map", 520.0, 340.0)
        .unwrap()
        .x_axis(Axis::linear("Clearance", "mm"))
        .y_axis(Axis::linear("Misalignment", "deg"))
        .heatmap(
            Heatmap::new(&[0.0, 0.1, 0.2, 0.3], &[0.0, 1.5, 3.0], &v)
                .unwrap()
                .ramp(ColourRamp::Grey)
                .colour_axis(Axis::log10("Jam probability", "-")),
        )
        .render();
    let root = check(&doc);
    let cells = root.class("heatmap")[0].find_all("rect");
    assert_eq!(cells.len(), 5);
    // Log colour scale 1e-6..1e-1 over the grey ramp: lowest value lightest, highest darkest.
    let lum = |n: &Node| {
        let h = n.attr("fill").unwrap();
        u8::from_str_radix(&h[1..3], 16).unwrap()
    };
    assert!(lum(cells[0]) > lum(cells[1]) && lum(cells[1]) > lum(cells[4]));
    assert_eq!(
        cells[0].attr("fill"),
        Some(ColourRamp::Grey.at(0.0).hex().as_str())
    );
    let bar = root.class("colour-bar")[0];
    assert_eq!(bar.find_all("rect").len(), 65);
    assert!(
        bar.find_all("text")
            .iter()
            .any(|t| t.text == "Jam probability [-]")
    );
}

#[test]
fn bar_chart_keeps_order_and_labels_values() {
    let doc = BarChart::new("Pareto of contributions", 640.0, 320.0)
        .unwrap()
        .value_axis(Axis::linear("Contribution", "%"))
        .bars([
            ("Track 4 angle", 41.5),
            ("Roller 2 offset", 22.26),
            ("Clearance", 9.0),
        ])
        .bar("Stiffness", f64::NAN)
        .bar("Jig peg", -3.0)
        .value_suffix(" %")
        .vline(50.0, "50 %")
        .render();
    let root = check(&doc);
    assert_eq!(count(&root, "bars", "rect"), 4);
    let texts = root.class("bar-labels")[0].find_all("text");
    let names: Vec<String> = texts
        .iter()
        .filter(|t| t.attr("class").is_none())
        .map(|t| t.text.clone())
        .collect();
    assert_eq!(
        names,
        [
            "Track 4 angle",
            "Roller 2 offset",
            "Clearance",
            "Stiffness",
            "Jig peg"
        ]
    );
    let values: Vec<String> = texts
        .iter()
        .filter(|t| t.attr("class") == Some("value"))
        .map(|t| t.deep_text())
        .collect();
    assert_eq!(values, ["41.5 %", "22.3 %", "9 %", "n/a", "-3 %"]);
    // Rows go down the page in the given order.
    let ys: Vec<f64> = texts.iter().step_by(2).map(|t| num(t, "y")).collect();
    assert!(ys.windows(2).all(|w| w[1] > w[0]));
    // Bar lengths are proportional to the values: 41.5 / 9.
    let bars = root.class("bars")[0].find_all("rect");
    let ratio = num(bars[0], "width") / num(bars[2], "width");
    assert!((ratio - 41.5 / 9.0).abs() < 0.01, "{ratio}");
}

#[test]
fn many_scatter_points_render() {
    let n = 5000;
    let xs: Vec<f64> = (0..n).map(|i| (i as f64 * 0.618_034) % 1.0).collect();
    let ys: Vec<f64> = (0..n).map(|i| (i as f64 * 0.414_214) % 1.0).collect();
    let doc = Chart::new("5000 points", 600.0, 400.0)
        .unwrap()
        .scatter(Scatter::new("samples", &xs, &ys).unwrap())
        .render();
    let root = check(&doc);
    assert_eq!(count(&root, "scatter", "circle"), n);
    // Compact: shared attributes on the group, about 40 bytes per point.
    assert!(doc.len() < 60 * n, "{} bytes", doc.len());
}

#[test]
fn ids_differ_between_charts_with_hatches() {
    let mk = |label: &str| {
        Chart::new("r", 300.0, 200.0)
            .unwrap()
            .region(Region::new(label, &[0.0, 1.0, 1.0], &[0.0, 0.0, 1.0]).unwrap())
            .render()
    };
    let (a, b) = (mk("feasible"), mk("jam"));
    let id = |d: &str| {
        let root = check(d);
        root.find_all("pattern")[0].attr("id").unwrap().to_string()
    };
    assert_ne!(id(&a), id(&b));
    assert_eq!(id(&a), id(&mk("feasible")));
}

#[test]
fn invalid_construction_is_an_error() {
    assert!(matches!(
        Chart::new("t", f64::NAN, 100.0),
        Err(PlotError::InvalidSize { .. })
    ));
    assert!(Chart::new("t", 50.0, 300.0).is_err());
    assert!(BarChart::new("t", 300.0, 1e9).is_err());
    let e = Chart::new("t", 0.0, 300.0).unwrap_err();
    assert!(e.to_string().contains("between 100 and 20000 px"), "{e}");
}

#[test]
fn legend_positions_and_outside_layout() {
    for pos in [
        LegendPosition::TopRight,
        LegendPosition::TopLeft,
        LegendPosition::BottomRight,
        LegendPosition::BottomLeft,
        LegendPosition::OutsideRight,
    ] {
        let doc = Chart::new("l", 500.0, 300.0)
            .unwrap()
            .line(Series::new("a long legend label", &[0.0, 1.0], &[0.0, 1.0]).unwrap())
            .legend(pos)
            .render();
        let root = check(&doc);
        let (l, t, r, b) = frame_rect(&root);
        let boxr = root.class("legend")[0].find_all("rect")[0];
        let (x, y) = (num(boxr, "x"), num(boxr, "y"));
        let x2 = x + num(boxr, "width");
        let y2 = y + num(boxr, "height");
        if pos == LegendPosition::OutsideRight {
            assert!(
                x > r && x2 <= 500.0,
                "outside legend at {x}..{x2}, frame right {r}"
            );
        } else {
            assert!(
                x >= l && x2 <= r && y >= t && y2 <= b,
                "{pos:?} legend outside plot"
            );
        }
    }
    let doc = Chart::new("l", 500.0, 300.0)
        .unwrap()
        .line(Series::new("a", &[0.0, 1.0], &[0.0, 1.0]).unwrap())
        .legend(LegendPosition::Hidden)
        .render();
    assert!(check(&doc).class("legend").is_empty());
}

#[test]
fn extreme_and_random_inputs_stay_valid() {
    // Property: whatever the numbers, the output passes the checker (no panic, no NaN/inf).
    let specials = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        0.0,
        -0.0,
        5e-324,
        1e-300,
        1e305,
        -1e305,
        f64::MAX,
        1.0,
        -1.0,
    ];
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        // SplitMix64 (Steele, Lea, Flood 2014), a fixed deterministic stream.
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    for case in 0..60 {
        let n = 1 + (next() % 12) as usize;
        let mut v = || {
            let r = next();
            if r % 3 == 0 {
                specials[(r / 3) as usize % specials.len()]
            } else {
                ((r >> 11) as f64 / (1u64 << 53) as f64 - 0.3) * 10f64.powi((r % 7) as i32 - 3)
            }
        };
        let xs: Vec<f64> = (0..n).map(|_| v()).collect();
        let ys: Vec<f64> = (0..n).map(|_| v()).collect();
        let zs: Vec<f64> = (0..n).map(|_| v()).collect();
        let ylog = case % 2 == 0;
        let yaxis = if ylog {
            Axis::log10("p", "")
        } else {
            Axis::linear("y", "u")
        };
        let edges: Vec<f64> = (0..=n).map(|i| i as f64 * 0.5 - 1.0).collect();
        let doc = Chart::new("fuzz", 300.0, 200.0)
            .unwrap()
            .y_axis(yaxis)
            .line(Series::new("l", &xs, &ys).unwrap().marker(Marker::Diamond))
            .scatter(Scatter::new("s", &ys, &xs).unwrap())
            .band(Band::new("b", &xs, &ys, &zs).unwrap())
            .region(Region::new("r", &xs, &zs).unwrap())
            .histogram(Histogram::new("h", &edges, &ys).unwrap())
            .heatmap(Heatmap::new(&edges, &[0.0, 1.0], &zs).unwrap())
            .vline(xs[0], "v")
            .hline(ys[0], "h")
            .annotate(Annotation::new(xs[0], ys[0], "a"))
            .render();
        check(&doc);
        let bars = BarChart::new("fuzz", 300.0, 200.0)
            .unwrap()
            .bars(xs.iter().map(|&x| ("b", x)))
            .render();
        check(&bars);
    }
}

#[test]
fn points_only_series_draw_markers_and_no_line() {
    let svg = Chart::new("categories", 500.0, 300.0)
        .unwrap()
        .x_axis(Axis::categories("tooling", vec!["on".into(), "off".into()]))
        .line(
            Series::new("P(jam)", &[0.0, 1.0], &[0.2, 0.4])
                .unwrap()
                .points_only(),
        )
        .render();
    let root = check(&svg);
    assert_eq!(
        count(&root, "line", "polyline"),
        0,
        "no line between categories"
    );
    assert_eq!(
        count(&root, "markers", "circle"),
        2,
        "one marker per category"
    );
    // The legend shows the marker alone.
    assert_eq!(count(&root, "legend", "line"), 0);
    assert_eq!(count(&root, "legend", "circle"), 1);
    // Two category labels on the x axis, no numbers.
    let labels: Vec<String> = root.class("x-axis")[0]
        .find_all("text")
        .iter()
        .map(|t| t.text.clone())
        .collect();
    assert!(labels.contains(&"on".to_string()) && labels.contains(&"off".to_string()));
    assert!(
        !labels.iter().any(|l| l.parse::<f64>().is_ok()),
        "{labels:?}"
    );
    // The categories sit a quarter and three quarters of the way along the frame.
    let (x0, _, x1, _) = frame_rect(&root);
    let c: Vec<f64> = root.class("markers")[0]
        .find_all("circle")
        .iter()
        .map(|n| num(n, "cx"))
        .collect();
    assert!((c[0] - (x0 + 0.25 * (x1 - x0))).abs() < 0.02, "{c:?}");
    assert!((c[1] - (x0 + 0.75 * (x1 - x0))).abs() < 0.02, "{c:?}");
}

#[test]
fn stacked_panels_share_the_plot_edges() {
    let top = Chart::new("top", 600.0, 300.0)
        .unwrap()
        .y_axis(Axis::linear("force", "N"))
        .line(Series::new("a", &[0.0, 1.0], &[1000.0, 123456.0]).unwrap())
        .legend(LegendPosition::OutsideRight);
    let bottom = Chart::new("", 500.0, 200.0)
        .unwrap()
        .y_axis(Axis::linear("p", "mm"))
        .line(Series::new("a much longer legend label", &[0.0, 1.0], &[0.1, 0.2]).unwrap())
        .legend(LegendPosition::OutsideRight);
    // Alone, their plots start and end at different x.
    let a = frame_rect(&check(&top.render()));
    let b = frame_rect(&check(&bottom.render()));
    assert!(a.0 != b.0 && a.2 != b.2, "{a:?} {b:?}");
    let doc = stack(&[top, bottom]);
    let root = check(&doc);
    assert_eq!(root.attr("width"), Some("600"));
    assert_eq!(root.attr("height"), Some("500"));
    let panels = root.class("panel");
    assert_eq!(panels.len(), 2);
    assert_eq!(panels[1].attr("transform"), Some("translate(0 300)"));
    let frames: Vec<_> = panels
        .iter()
        .map(|g| frame_rect(g.children.iter().find(|c| c.name == "svg").unwrap()))
        .collect();
    assert_eq!(frames[0].0, frames[1].0, "{frames:?}");
    assert_eq!(frames[0].2, frames[1].2, "{frames:?}");
    // The shared edges are the wider of the two: the top's y labels, the bottom's legend.
    assert_eq!(frames[0].0, a.0.max(b.0));
    assert!(frames[0].2 <= a.2.min(b.2));
}

#[test]
fn a_region_labelled_inside_can_stay_out_of_the_legend_and_text_can_have_a_backdrop() {
    let xs = [0.0, 1.0, 1.0, 0.0];
    let ys = [0.0, 0.0, 1.0, 1.0];
    let doc = Chart::new("", 400.0, 300.0)
        .unwrap()
        .region(Region::new("inside only", &xs, &ys).unwrap().legend(false))
        .region(Region::new("listed", &xs, &[1.0, 1.0, 2.0, 2.0]).unwrap())
        .annotate(Annotation::new(0.5, 0.5, "boxed").backdrop(true))
        .annotate(Annotation::new(0.5, 1.5, "plain"))
        .render();
    let root = check(&doc);
    let legend: Vec<String> = root.class("legend")[0]
        .find_all("text")
        .iter()
        .map(|t| t.deep_text())
        .collect();
    assert_eq!(legend, ["listed"]);
    let texts: Vec<String> = root
        .find_all("text")
        .iter()
        .map(|t| t.deep_text())
        .collect();
    // Both region labels are drawn inside their regions.
    assert!(texts.iter().any(|t| t == "inside only"));
    assert_eq!(texts.iter().filter(|t| *t == "listed").count(), 2);
    // The boxed annotation has its white box; the plain one none.
    let notes = root.class("annotation");
    assert_eq!(notes.len(), 2);
    assert_eq!(notes[0].find_all("rect").len(), 1);
    assert_eq!(notes[0].find_all("rect")[0].attr("fill"), Some("#ffffff"));
    assert!(notes[1].find_all("rect").is_empty());
}

#[test]
fn sparse_tails_spread_into_one_bar_and_keep_every_count() {
    // Quanta of 5: a tail quantile alone in the first bin, an empty bin, then the body; on the
    // right an empty bin between two one-quantum bins.
    let edges: Vec<f64> = (0..=10).map(f64::from).collect();
    let counts = [5.0, 0.0, 5.0, 10.0, 40.0, 60.0, 30.0, 5.0, 0.0, 5.0];
    let (e, c) = spread_sparse_tails(&edges, &counts);
    assert_eq!(e, [0.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0]);
    assert_eq!(c, [5.0, 5.0, 10.0, 40.0, 60.0, 30.0, 5.0, 5.0]);
    assert_eq!(c.iter().sum::<f64>(), counts.iter().sum::<f64>());
    // Drawn, no bar is zero high: every bar touches the next, none stands apart.
    let root = check(
        &Chart::new("tails", 600.0, 360.0)
            .unwrap()
            .histogram(Histogram::density("samples", &e, &c).unwrap())
            .render(),
    );
    let bars = root.class("histogram")[0].find_all("rect");
    assert_eq!(bars.len(), c.len());
    for w in bars.windows(2) {
        assert!(num(w[0], "height") > 0.0);
        assert!((num(w[0], "x") + num(w[0], "width") - num(w[1], "x")).abs() < 0.02);
    }
    // Tails without an empty bin, a body with a gap of its own (two modes) and malformed
    // input stay as they are.
    let two_modes = [5.0, 10.0, 40.0, 0.0, 0.0, 40.0, 10.0, 5.0];
    let e8: Vec<f64> = (0..=8).map(f64::from).collect();
    assert_eq!(
        spread_sparse_tails(&e8, &two_modes),
        (e8.clone(), two_modes.to_vec())
    );
    assert_eq!(spread_sparse_tails(&e8, &[1.0; 3]).1, [1.0; 3]);
}

#[test]
fn narrow_bins_merge_until_wide_enough_and_keep_their_mass() {
    // Widths 0.35, 0.09, 2.8, 4.3, 8.1, 0.5: the first three make one bar, the last joins
    // the one before it.
    let edges = [0.0, 0.35, 0.44, 3.24, 7.54, 15.64, 16.14];
    let masses = [0.001, 0.00035, 0.00865, 0.04, 0.2, 0.1];
    let (e, m) = merge_narrow_bins(&edges, &masses, 1.0);
    assert_eq!(e, [0.0, 3.24, 7.54, 16.14]);
    assert_eq!(m.len(), 3);
    assert!((m[0] - 0.01).abs() < 1e-15 && m[1] == 0.04 && (m[2] - 0.3).abs() < 1e-15);
    assert!(e.windows(2).all(|w| w[1] - w[0] >= 1.0));
    // Already wide enough, or nothing to merge by: unchanged.
    assert_eq!(merge_narrow_bins(&edges, &masses, 0.01).0, edges);
    assert_eq!(merge_narrow_bins(&edges, &masses, 0.0).1, masses);
    // All narrower than the width together: one bar.
    assert_eq!(
        merge_narrow_bins(&edges, &masses, 100.0),
        (vec![0.0, 16.14], vec![masses.iter().sum::<f64>()])
    );
}

/// The backdrop boxes of every reference-line label, (left, right).
fn label_boxes(root: &Node) -> Vec<(f64, f64)> {
    root.class("refline")
        .iter()
        .flat_map(|g| g.find_all("rect"))
        .map(|r| (num(r, "x"), num(r, "x") + num(r, "width")))
        .collect()
}

#[test]
fn reference_line_labels_stay_inside_the_plot() {
    // A narrow chart: "limit 5 kN" fits neither right nor left of a line in the middle, nor
    // right of one at the right edge; a label longer than the plot is cut with an ellipsis.
    for x in [0.5, 0.98, 1.0, 0.0, 0.02] {
        let doc = Chart::new("narrow", 170.0, 200.0)
            .unwrap()
            .line(Series::new("force", &[0.0, 1.0], &[0.0, 6.0]).unwrap())
            .legend(LegendPosition::Hidden)
            .vline(x, "limit 5 kN")
            .hline(5.0, "limit 5 kN")
            .hline(3.0, "the actuator limit of every actuator, 5 kN")
            .render();
        let root = check(&doc);
        let (left, _, right, _) = frame_rect(&root);
        let boxes = label_boxes(&root);
        assert_eq!(boxes.len(), 3, "x = {x}");
        for (a, b) in boxes {
            assert!(
                a >= left - 1e-9 && b <= right + 1e-9,
                "x = {x}: [{a}, {b}] in [{left}, {right}]"
            );
        }
        let texts: Vec<String> = root
            .class("refline")
            .iter()
            .flat_map(|g| g.find_all("text"))
            .map(|t| t.deep_text())
            .collect();
        assert!(texts.contains(&"limit 5 kN".to_string()), "{texts:?}");
        assert!(
            texts
                .iter()
                .any(|t| t.starts_with("the actuator") && t.ends_with('…')),
            "{texts:?}"
        );
    }
    // Where the label fits, it stays beside its line: right of it, or left near the edge.
    let root = check(
        &Chart::new("wide", 600.0, 300.0)
            .unwrap()
            .line(Series::new("force", &[0.0, 1.0], &[0.0, 6.0]).unwrap())
            .legend(LegendPosition::Hidden)
            .vline(0.5, "limit 5 kN")
            .vline(1.0, "limit")
            .render(),
    );
    let texts: Vec<&Node> = root
        .class("refline")
        .iter()
        .flat_map(|g| g.find_all("text"))
        .collect();
    assert_eq!(texts[0].attr("text-anchor"), Some("start"));
    assert_eq!(texts[1].attr("text-anchor"), Some("end"));
}
