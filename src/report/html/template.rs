//! A small Mustache-like template engine over a `serde_json::Value`.
//!
//! Tags: `{{name}}` the value HTML-escaped (strings, numbers, booleans; null shows "n/a");
//! `{{{name}}}` the value unescaped (trusted SVG from the plot module); `{{#name}}…{{/name}}`
//! repeats the body for each element of a list, or renders it once with the value as context
//! when it is a non-empty object or string or `true`; `{{?name}}…{{/name}}` renders the body
//! once, without changing the context, when the value is truthy (non-empty list, `true`,
//! non-empty string, number, object); `{{^name}}…{{/name}}` renders it when the value is
//! falsy; `{{! comment }}`. Names are dotted paths looked up from the innermost context out;
//! `.` is the current context. A name missing from the model is an error, so the template and
//! the view-model cannot drift apart silently.

use serde_json::Value;

/// Why a template could not be filled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub(super) enum TemplateError {
    /// Malformed template.
    #[error("template byte {at}: {message}")]
    Syntax {
        /// Byte offset of the offending tag.
        at: usize,
        /// What is wrong.
        message: String,
    },
    /// A name the model does not have.
    #[error("template names `{0}`, which the report model does not have")]
    Missing(String),
    /// A list or object where text is expected.
    #[error("template writes `{0}` as text, but it is a list or object")]
    NotText(String),
    /// The model could not be serialised.
    #[error("the report model could not be serialised: {0}")]
    Model(String),
}

/// Kind of section.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Kind {
    /// `#`: iterate or enter.
    Each,
    /// `?`: render once when truthy.
    If,
    /// `^`: render once when falsy.
    Not,
}

/// A parsed template element.
#[derive(Debug, PartialEq)]
pub(super) enum Node<'t> {
    /// Literal text.
    Text(&'t str),
    /// A value, escaped unless `raw`.
    Var { name: &'t str, raw: bool },
    /// A section with its body.
    Section {
        name: &'t str,
        kind: Kind,
        body: Vec<Node<'t>>,
    },
}

/// Parses `src` into nodes.
pub(super) fn parse(src: &str) -> Result<Vec<Node<'_>>, TemplateError> {
    let syntax = |at: usize, message: String| TemplateError::Syntax { at, message };
    // Open sections: (name, kind, the nodes before it, offset).
    let mut open: Vec<(&str, Kind, Vec<Node>, usize)> = Vec::new();
    let mut cur: Vec<Node> = Vec::new();
    let mut pos = 0;
    while let Some(i) = src[pos..].find("{{") {
        let at = pos + i;
        if i > 0 {
            cur.push(Node::Text(&src[pos..at]));
        }
        let raw = src[at + 2..].starts_with('{');
        let (start, close) = if raw { (at + 3, "}}}") } else { (at + 2, "}}") };
        let end = src[start..]
            .find(close)
            .map(|e| start + e)
            .ok_or_else(|| syntax(at, format!("`{{{{` without a closing `{close}`")))?;
        let tag = src[start..end].trim();
        pos = end + close.len();
        if tag.is_empty() {
            return Err(syntax(at, "empty tag".into()));
        }
        if raw {
            cur.push(Node::Var {
                name: tag,
                raw: true,
            });
            continue;
        }
        let (sigil, rest) = tag.split_at(1);
        let kind = match sigil {
            "#" => Some(Kind::Each),
            "?" => Some(Kind::If),
            "^" => Some(Kind::Not),
            _ => None,
        };
        if let Some(kind) = kind {
            open.push((rest.trim(), kind, std::mem::take(&mut cur), at));
        } else if sigil == "/" {
            let name = rest.trim();
            let Some((open_name, kind, before, _)) = open.pop() else {
                return Err(syntax(
                    at,
                    format!("`{{{{/{name}}}}}` closes no open section"),
                ));
            };
            if open_name != name {
                return Err(syntax(
                    at,
                    format!("`{{{{/{name}}}}}` closes section `{open_name}`"),
                ));
            }
            let body = std::mem::replace(&mut cur, before);
            cur.push(Node::Section {
                name: open_name,
                kind,
                body,
            });
        } else if sigil != "!" {
            cur.push(Node::Var {
                name: tag,
                raw: false,
            });
        }
    }
    if pos < src.len() {
        cur.push(Node::Text(&src[pos..]));
    }
    if let Some((name, _, _, at)) = open.last() {
        return Err(syntax(*at, format!("section `{name}` is never closed")));
    }
    Ok(cur)
}

/// Appends `s` escaped for HTML text and double- or single-quoted attributes.
pub(super) fn escape_into(out: &mut String, s: &str) {
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
}

/// `s` escaped for HTML.
pub(super) fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    escape_into(&mut out, s);
    out
}

/// Fills `nodes` from `model`.
pub(super) fn render(nodes: &[Node], model: &Value) -> Result<String, TemplateError> {
    let mut out = String::new();
    let mut stack = vec![model];
    render_into(nodes, &mut stack, &mut out)?;
    Ok(out)
}

/// Looks a dotted name up from the innermost context out.
fn lookup<'v>(stack: &[&'v Value], name: &str) -> Option<&'v Value> {
    if name == "." {
        return stack.last().copied();
    }
    let mut parts = name.split('.');
    let first = parts.next()?;
    let mut v = stack.iter().rev().find_map(|ctx| ctx.get(first))?;
    for p in parts {
        v = v.get(p)?;
    }
    Some(v)
}

/// Mustache truthiness.
fn truthy(v: &Value) -> bool {
    match v {
        Value::Null => false,
        Value::Bool(b) => *b,
        Value::Array(a) => !a.is_empty(),
        Value::String(s) => !s.is_empty(),
        Value::Number(_) | Value::Object(_) => true,
    }
}

fn render_into(
    nodes: &[Node],
    stack: &mut Vec<&Value>,
    out: &mut String,
) -> Result<(), TemplateError> {
    for n in nodes {
        match n {
            Node::Text(t) => out.push_str(t),
            Node::Var { name, raw } => {
                let v =
                    lookup(stack, name).ok_or_else(|| TemplateError::Missing(name.to_string()))?;
                let text = match v {
                    Value::String(s) => s.clone(),
                    Value::Number(x) => x.to_string(),
                    Value::Bool(b) => b.to_string(),
                    Value::Null => super::fmt::NA.to_string(),
                    _ => return Err(TemplateError::NotText(name.to_string())),
                };
                if *raw {
                    out.push_str(&text);
                } else {
                    escape_into(out, &text);
                }
            }
            Node::Section { name, kind, body } => {
                let v =
                    lookup(stack, name).ok_or_else(|| TemplateError::Missing(name.to_string()))?;
                match (kind, v) {
                    (Kind::Not, v) if !truthy(v) => render_into(body, stack, out)?,
                    (Kind::If, v) if truthy(v) => render_into(body, stack, out)?,
                    (Kind::Each, Value::Array(items)) => {
                        for item in items {
                            stack.push(item);
                            let r = render_into(body, stack, out);
                            stack.pop();
                            r?;
                        }
                    }
                    (Kind::Each, v) if truthy(v) => {
                        stack.push(v);
                        let r = render_into(body, stack, out);
                        stack.pop();
                        r?;
                    }
                    _ => {}
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn fill(t: &str, model: &Value) -> Result<String, TemplateError> {
        render(&parse(t)?, model)
    }

    #[test]
    fn values_are_escaped_unless_triple() {
        let m = json!({"a": "<b>&'\"", "svg": "<svg/>", "n": 3, "t": true, "z": null});
        assert_eq!(
            fill("{{a}}|{{{svg}}}|{{n}}|{{t}}|{{z}}", &m).unwrap(),
            "&lt;b&gt;&amp;&#39;&quot;|<svg/>|3|true|n/a"
        );
    }

    #[test]
    fn sections_iterate_enter_test_and_invert() {
        let m = json!({
            "rows": [{"x": "1"}, {"x": "2"}],
            "none": [],
            "obj": {"y": "in"},
            "top": "outer",
            "list": ["p", "q"],
            "off": false
        });
        let t = "{{?rows}}<t>{{#rows}}[{{x}}{{top}}]{{/rows}}</t>{{/rows}}\
                 {{?none}}never{{/none}}{{^none}}empty{{/none}}\
                 {{#obj}}{{y}}/{{top}}{{/obj}}{{#list}}{{.}},{{/list}}\
                 {{#off}}no{{/off}}{{^off}}yes{{/off}}{{! a comment }}{{obj.y}}";
        assert_eq!(
            fill(t, &m).unwrap(),
            "<t>[1outer][2outer]</t>emptyin/outerp,q,yesin"
        );
    }

    #[test]
    fn nested_sections_of_the_same_name_match_inner_first() {
        let m = json!({"r": ["a", "b"]});
        assert_eq!(fill("{{?r}}({{#r}}{{.}}{{/r}}){{/r}}", &m).unwrap(), "(ab)");
    }

    #[test]
    fn errors_name_the_problem() {
        let m = json!({"a": "x", "l": [1]});
        assert_eq!(fill("{{b}}", &m), Err(TemplateError::Missing("b".into())));
        assert_eq!(fill("{{l}}", &m), Err(TemplateError::NotText("l".into())));
        assert!(matches!(
            parse("x {{a"),
            Err(TemplateError::Syntax { at: 2, .. })
        ));
        assert!(matches!(
            parse("{{#a}}{{/b}}"),
            Err(TemplateError::Syntax { at: 6, .. })
        ));
        assert!(matches!(
            parse("{{#a}}x"),
            Err(TemplateError::Syntax { at: 0, .. })
        ));
        assert!(matches!(parse("{{/a}}"), Err(TemplateError::Syntax { .. })));
    }
}
