//! Renderers of a tolerance allocation: `allocation.json`, `allocation.csv`, the chart
//! `allocation.svg` (each allocated value as a percentage of the file's), the report section
//! `allocation.html` (before/after table, cost, targets with the binding ones and their prices,
//! the chart) and the allocated assembly file: the input text with each allocated value
//! written in place (comments and layout kept), which `flapstack run` takes as it stands.

use crate::allocate::{Allocation, Spec};
use crate::plot::{Axis, BarChart};

/// `allocation.json` of an allocation of the assembly file at `source` (its path from the
/// report folder): the whole allocation, then `source_file`.
pub fn json(a: &Allocation, source: &std::path::Path) -> Vec<u8> {
    super::summary::json_of(a, source)
}

/// `allocation.csv`: one row per allocated value (`row` = tolerance, values in its unit and
/// in SI, costs), the total cost (`row` = total), then one row per target (`row` = target).
pub fn csv(a: &Allocation) -> Vec<u8> {
    let mut w = super::csv::writer(Vec::new());
    let head = [
        "row",
        "name",
        "unit",
        "from",
        "to",
        "min",
        "max",
        "from_si",
        "to_si",
        "cost_from",
        "cost_to",
        "at_bound",
        "kind",
        "target",
        "before",
        "achieved",
        "ci_low",
        "ci_high",
        "met",
        "binding",
        "feasible",
        "price",
        "price_unit",
    ];
    let _ = w.write_record(head);
    let blank = |n: usize| vec![String::new(); n];
    for t in &a.tolerances {
        let f = t.unit_factor;
        let mut r = vec![
            "tolerance".to_string(),
            super::csv::text(&t.name).into_owned(),
            super::csv::text(&t.unit).into_owned(),
            number(t.from_si * f),
            number(t.to_si * f),
            number(t.min_si * f),
            number(t.max_si * f),
            format!("{:e}", t.from_si),
            format!("{:e}", t.to_si),
            format!("{}", t.cost_from),
            format!("{}", t.cost_to),
            t.at_bound.clone().unwrap_or_default(),
        ];
        r.extend(blank(head.len() - r.len()));
        let _ = w.write_record(&r);
    }
    let mut r = vec!["total".to_string(), "total cost".to_string()];
    r.extend(blank(7));
    r.push(format!("{}", a.total_cost_from));
    r.push(format!("{}", a.total_cost_to));
    r.extend(blank(head.len() - r.len()));
    let _ = w.write_record(&r);
    let num = |v: Option<f64>| v.map(|v| format!("{v}")).unwrap_or_default();
    for t in &a.targets {
        let mut r = vec!["target".to_string(), super::csv::text(&t.name).into_owned()];
        r.extend(blank(10));
        r.extend([
            t.kind.clone(),
            format!("{}", t.target),
            num(t.before),
            num(t.achieved),
            num(t.ci_low),
            num(t.ci_high),
            t.met.to_string(),
            t.binding.to_string(),
            t.feasible.to_string(),
            format!("{}", t.price),
            t.price_unit.clone(),
        ]);
        let _ = w.write_record(&r);
    }
    super::csv::into_bytes(w)
}

/// `allocation.svg`: each allocated value as a percentage of the file's.
pub fn svg(a: &Allocation) -> String {
    let h = (120.0 + 28.0 * a.tolerances.len() as f64).clamp(180.0, 4000.0);
    let bars = a.tolerances.iter().map(|t| {
        let pct = if t.from_si > 0.0 {
            100.0 * t.to_si / t.from_si
        } else {
            0.0
        };
        (t.name.clone(), pct)
    });
    BarChart::new("Allocated tolerances (% of the file's value)", 760.0, h)
        .map(|c| {
            c.subtitle(format!(
                "total cost {:.4} -> {:.4}",
                a.total_cost_from, a.total_cost_to
            ))
            .value_axis(Axis::linear("allocated / file value", "%"))
            .bars(bars)
            .value_digits(1)
            .value_suffix(" %")
            .vline(100.0, "file")
            .render()
        })
        .unwrap_or_default()
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn g(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.4}")).unwrap_or_else(|| "n/a".into())
}

fn gp(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.3e}"))
        .unwrap_or_else(|| "n/a".into())
}

/// `allocation.html`: the report section of the allocation.
pub fn html(a: &Allocation) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{} allocation</title>\
         <style>body{{font-family:sans-serif;margin:2em;max-width:1100px}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}}td:first-child,th:first-child{{text-align:left}}\
         .bad{{color:#b00}}.bind{{font-weight:bold}}</style></head><body>\n",
        esc(&a.assembly)
    ));
    s.push_str(&format!(
        "<section id=\"allocation\"><h1>Tolerance allocation: {}</h1>\n<p>Total cost {:.4} at the \
         file's values, {:.4} allocated ({} samples per study, seed {}, {} correction{}).</p>\n",
        esc(&a.assembly),
        a.total_cost_from,
        a.total_cost_to,
        a.samples,
        a.seed,
        a.corrections,
        if a.corrections == 1 { "" } else { "s" }
    ));
    s.push_str("<h2>Tolerances</h2>\n<table><tr><th>name</th><th>unit</th><th>file</th><th>allocated</th><th>range</th><th>cost before</th><th>cost after</th><th>bound</th></tr>\n");
    for t in &a.tolerances {
        let f = t.unit_factor;
        s.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{:.5}</td><td>{:.5}</td><td>{:.5} .. {:.5}</td><td>{:.4}</td><td>{:.4}</td><td>{}</td></tr>\n",
            esc(&t.name),
            esc(&t.unit),
            t.from_si * f,
            t.to_si * f,
            t.min_si * f,
            t.max_si * f,
            t.cost_from,
            t.cost_to,
            t.at_bound.as_deref().unwrap_or("")
        ));
    }
    s.push_str("</table>\n<h2>Targets</h2>\n<table><tr><th>target</th><th>required</th><th>before</th><th>achieved</th><th>interval</th><th>met</th><th>binding</th><th>price</th></tr>\n");
    for t in &a.targets {
        let jam = t.kind == "jam_probability";
        let fmt = |v: Option<f64>| if jam { gp(v) } else { g(v) };
        let req = if jam {
            format!("&le; {:.3e}", t.target)
        } else {
            format!("&ge; {:.3}", t.target)
        };
        let cls = if !t.feasible || !t.met {
            " class=\"bad\""
        } else if t.binding {
            " class=\"bind\""
        } else {
            ""
        };
        s.push_str(&format!(
            "<tr{cls}><td>{}</td><td>{req}</td><td>{}</td><td>{}</td><td>{} .. {}</td><td>{}</td><td>{}</td><td>{:.4} {}</td></tr>\n",
            esc(&t.name),
            fmt(t.before),
            fmt(t.achieved),
            fmt(t.ci_low),
            fmt(t.ci_high),
            if !t.feasible {
                "infeasible"
            } else if t.met {
                "yes"
            } else {
                "no"
            },
            if t.binding { "yes" } else { "" },
            t.price,
            esc(&t.price_unit)
        ));
    }
    s.push_str("</table>\n");
    for t in a.targets.iter().filter(|t| t.reason.is_some()) {
        s.push_str(&format!(
            "<p class=\"bad\">{} cannot be met by tolerances: {}</p>\n",
            esc(&t.name),
            esc(t.reason.as_deref().unwrap_or(""))
        ));
    }
    s.push_str("<h2>Chart</h2>\n");
    s.push_str(&svg(a));
    s.push_str("\n<h2>Method</h2>\n<ul>\n");
    for m in &a.method {
        s.push_str(&format!("<li>{}</li>\n", esc(m)));
    }
    s.push_str("</ul></section></body></html>\n");
    s
}

/// A number in `unit` with 12 significant digits, trailing zeros dropped.
fn number(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let prec = (11 - v.abs().log10().floor() as i32).clamp(0, 20) as usize;
    let s = format!("{v:.prec$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" { "0".into() } else { s }
}

/// The allocated assembly file: `spec.text` with every allocated value written in place, each
/// relative file name of `spec.paths` replaced by `path(name)` (the name as seen from the
/// folder the file is written to) and the `[assembly] name` by its allocated name
/// (`<name>_allocated`: its studies write a report folder of their own).
pub fn allocated_file(spec: &Spec, a: &Allocation, path: &dyn Fn(&str) -> String) -> String {
    let mut edits: Vec<(std::ops::Range<usize>, String)> = vec![(
        spec.name.0.clone(),
        toml_string(&crate::allocate::allocated_name(&spec.name.1)),
    )];
    for (span, name) in &spec.paths {
        let p = path(name);
        if &p != name {
            edits.push((span.clone(), toml_string(&p)));
        }
    }
    for (it, t) in spec.items.iter().zip(&a.tolerances) {
        for e in &it.edits {
            let v = (e.scale * t.to_si + e.offset) * e.factor;
            let num = number(v);
            let text = if e.quoted {
                format!("\"{num} {}\"", e.unit)
            } else {
                num
            };
            edits.push((e.span.clone(), text));
        }
    }
    edits.sort_by_key(|e| std::cmp::Reverse(e.0.start));
    let mut out = spec.text.clone();
    for (span, text) in edits {
        out.replace_range(span, &text);
    }
    out
}

/// A TOML basic string.
fn toml_string(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if (c as u32) < 0x20 => o.push_str(&format!("\\u{:04X}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

/// The terminal summary of an allocation (`elapsed` seconds, the allocated file named
/// `allocated`).
pub fn render_terminal(r: &Allocation, elapsed: f64, allocated: &str) -> String {
    let mut out = String::new();
    outln!(
        out,
        "{}: allocation of {} values, {} samples per study, seed {} ({} correction{}, {:.1} s)",
        r.assembly,
        r.tolerances.len(),
        r.samples,
        r.seed,
        r.corrections,
        if r.corrections == 1 { "" } else { "s" },
        elapsed
    );
    outln!(
        out,
        "  {:<40} {:>6} {:>12} {:>12} {:>10} {:>10}",
        "value",
        "unit",
        "file",
        "allocated",
        "cost",
        "->"
    );
    for t in &r.tolerances {
        let f = t.unit_factor;
        outln!(
            out,
            "  {:<40} {:>6} {:>12.5} {:>12.5} {:>10.4} {:>10.4}{}",
            t.name,
            t.unit,
            t.from_si * f,
            t.to_si * f,
            t.cost_from,
            t.cost_to,
            t.at_bound
                .as_ref()
                .map(|b| format!("  (at {b})"))
                .unwrap_or_default()
        );
    }
    outln!(
        out,
        "  total cost {:.4} -> {:.4}",
        r.total_cost_from,
        r.total_cost_to
    );
    outln!(out, "targets:");
    for t in &r.targets {
        let jam = t.kind == "jam_probability";
        let v = |x: Option<f64>| match x {
            Some(x) if jam => format!("{x:.3e}"),
            Some(x) => format!("{x:.4}"),
            None => "n/a".into(),
        };
        let verdict = if !t.feasible {
            "INFEASIBLE"
        } else if t.met {
            "met"
        } else {
            "NOT MET"
        };
        outln!(
            out,
            "  {:<40} {} {}: before {}, after {} [{} .. {}] ({}){}  {verdict}",
            t.name,
            if jam { "<=" } else { ">=" },
            if jam {
                format!("{:.3e}", t.target)
            } else {
                format!("{:.3}", t.target)
            },
            v(t.before),
            v(t.achieved),
            v(t.ci_low),
            v(t.ci_high),
            t.estimator,
            if t.binding {
                format!(", binding: {:.4} {}", t.price, t.price_unit)
            } else {
                String::new()
            }
        );
        if let Some(reason) = &t.reason {
            outln!(out, "    cannot be met by tolerances: {reason}");
        }
    }
    outln!(
        out,
        "allocated file: {allocated} (run it with `flapstack run`)"
    );
    out
}

#[cfg(test)]
mod tests {
    use super::number;

    #[test]
    fn numbers_are_short_and_exact_enough() {
        assert_eq!(number(0.05), "0.05");
        assert_eq!(number(2.0), "2");
        assert_eq!(number(0.123456789012345), "0.123456789012");
        assert_eq!(number(-0.0), "0");
        assert_eq!(number(45.0), "45");
    }
}
