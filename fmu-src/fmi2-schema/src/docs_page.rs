//! An FMU's `documentation/index.html` (FMI 2.0, section 2.3), generated from its model
//! description and a short Markdown text written beside it, so the page cannot drift from
//! what the FMU declares.
//!
//! The text is CommonMark. Fenced code blocks whose info string is one of these are
//! replaced by tables generated from the model description:
//!
//! - ```` ```summary ````: FMI version, identifiers, default experiment, capabilities and log
//!   categories;
//! - ```` ```variables ````: one variable per line, its name and optionally, after
//!   whitespace, where its default comes from; rendered as a table of name, type, causality
//!   and variability, start value, unit (and display unit), range and description. Every
//!   variable of the model description must be listed in exactly one such block;
//! - ```` ```dependencies ````: the direct feedthrough that ModelStructure declares;
//! - ```` ```units ````: the unit definitions, their display units and the variables using them.
//!
//! All text is escaped, the text's own raw HTML included; images and links that leave the
//! page are refused, so the page is self-contained.

use std::collections::HashMap;
use std::fmt::Write;

use pulldown_cmark::{CodeBlockKind, CowStr, Event, Options, Parser, Tag, TagEnd};

use crate::model::*;

/// A problem with the Markdown text, at a 1-based line of it when one is to blame.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{message}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
pub struct DocsError {
    pub line: Option<usize>,
    pub message: String,
}

fn refuse(line: usize, message: String) -> DocsError {
    DocsError { line: Some(line), message }
}

/// The HTML page for `md`, with `prose` (Markdown, see the module documentation) as its body.
pub fn render(md: &ModelDescription, prose: &str) -> Result<String, DocsError> {
    let body = render_body(md, prose)?;
    Ok(page(md, &body))
}

/// Escapes text for HTML element content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    pulldown_cmark_escape::escape_html(&mut out, text).expect("writing to a String cannot fail");
    out
}

fn page(md: &ModelDescription, body: &str) -> String {
    let name = escape(&md.model_name);
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"/>\n\
         <title>{name}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n<main>\n<h1>{name}</h1>\n"
    );
    if let Some(d) = &md.description {
        let _ = writeln!(s, "<p class=\"lead\">{}</p>", escape(d));
    }
    s.push_str(body);
    let _ = write!(
        s,
        "<footer>Generated from this FMU's <code>modelDescription.xml</code> (GUID <code>{}</code>) \
         and the text kept beside it: every table lists what the model description declares.</footer>\n\
         </main>\n</body>\n</html>\n",
        escape(&md.guid)
    );
    s
}

const STYLE: &str = "body { font-family: Helvetica, Arial, sans-serif; margin: 2em; color: #222; }
main { max-width: 70em; margin: auto; }
h1, h2 { border-bottom: 1px solid #ddd; padding-bottom: .3em; }
p.lead { font-size: 1.1em; }
pre, code { font-family: Menlo, Consolas, monospace; font-size: 90%; }
pre { background: #f6f8fa; padding: 1em; overflow: auto; }
table { border-collapse: collapse; margin: 1em 0; }
table.variables { width: 100%; }
th, td { border: 1px solid #ccc; padding: .3em .6em; text-align: left; vertical-align: top; }
th { background: #f0f0f0; }
td.start, td.range { white-space: nowrap; }
footer { margin-top: 3em; color: #666; font-size: .9em; }
";

/// What the variables blocks have placed so far: variable name -> line of the text.
type Placed = HashMap<String, usize>;

fn render_body(md: &ModelDescription, prose: &str) -> Result<String, DocsError> {
    let options = Options::ENABLE_TABLES | Options::ENABLE_HEADING_ATTRIBUTES;
    let line_of = |offset: usize| prose[..offset.min(prose.len())].matches('\n').count() + 1;
    let mut events: Vec<Event<'_>> = Vec::new();
    let mut placed = Placed::new();
    // The directive of the fenced block being read, with the line its text starts on.
    let mut directive: Option<(String, usize, String)> = None;
    for (event, range) in Parser::new_ext(prose, options).into_offset_iter() {
        let line = line_of(range.start);
        if let Some((name, first, text)) = &mut directive {
            match event {
                Event::Text(t) => text.push_str(&t),
                Event::End(TagEnd::CodeBlock) => {
                    let html = expand(md, name, text, *first, &mut placed)?;
                    events.push(Event::Html(CowStr::from(html)));
                    directive = None;
                }
                _ => {}
            }
            continue;
        }
        match event {
            Event::Start(Tag::CodeBlock(CodeBlockKind::Fenced(info))) if is_directive(&info) => {
                directive = Some((info.trim().to_string(), line + 1, String::new()));
            }
            // The text is Markdown only: its own markup is shown, not interpreted.
            Event::Html(t) | Event::InlineHtml(t) => events.push(Event::Text(t)),
            Event::Start(Tag::Image { .. }) => {
                return Err(refuse(line, "images are not allowed: the page must be self-contained".into()));
            }
            Event::Start(Tag::Link { dest_url, .. }) if !dest_url.starts_with('#') => {
                return Err(refuse(line, format!("link to {:?}: only links within the page (#...) are allowed", &*dest_url)));
            }
            other => events.push(other),
        }
    }
    check_all_placed(md, &placed)?;
    let mut html = String::new();
    pulldown_cmark::html::push_html(&mut html, events.into_iter());
    Ok(html)
}

fn is_directive(info: &str) -> bool {
    matches!(info.trim(), "summary" | "variables" | "dependencies" | "units")
}

fn expand(md: &ModelDescription, directive: &str, text: &str, first: usize, placed: &mut Placed) -> Result<String, DocsError> {
    let content = text.lines().position(|l| !l.trim().is_empty());
    if let (false, Some(i)) = (directive == "variables", content) {
        return Err(refuse(first + i, format!("a ```{directive} block takes no content")));
    }
    Ok(match directive {
        "summary" => summary_table(md),
        "dependencies" => dependencies_table(md),
        "units" => units_table(md),
        _ => variables_table(md, &variable_entries(md, text, first, placed)?),
    })
}

/// One row of a variables table: the variable and where its default comes from.
struct Entry<'a> {
    variable: &'a ScalarVariable,
    source: &'a str,
}

fn variable_entries<'a>(md: &'a ModelDescription, text: &'a str, first: usize, placed: &mut Placed) -> Result<Vec<Entry<'a>>, DocsError> {
    let mut entries = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = first + i;
        let raw = raw.trim();
        if raw.is_empty() {
            continue;
        }
        let (name, source) = raw.split_once(char::is_whitespace).unwrap_or((raw, ""));
        let Some(variable) = md.variable(name) else {
            return Err(refuse(line, format!("no variable named {name:?} in the model description")));
        };
        if let Some(earlier) = placed.insert(name.to_string(), line) {
            return Err(refuse(line, format!("variable {name:?} is listed a second time (first on line {earlier})")));
        }
        entries.push(Entry { variable, source: source.trim() });
    }
    Ok(entries)
}

fn check_all_placed(md: &ModelDescription, placed: &Placed) -> Result<(), DocsError> {
    let missing: Vec<&str> = md.model_variables.variables.iter().map(|v| v.name.as_str()).filter(|n| !placed.contains_key(*n)).collect();
    if missing.is_empty() {
        return Ok(());
    }
    Err(DocsError {
        line: None,
        message: format!("variables of the model description listed in no ```variables block: {}", missing.join(", ")),
    })
}

fn row(cells: &[(&str, String)]) -> String {
    row_with_id(None, cells)
}

fn row_with_id(id: Option<&str>, cells: &[(&str, String)]) -> String {
    let mut s = match id {
        Some(id) => format!("<tr id=\"{}\">", escape(id)),
        None => String::from("<tr>"),
    };
    for (class, html) in cells {
        let _ = write!(s, "<td class=\"{class}\">{html}</td>");
    }
    s.push_str("</tr>\n");
    s
}

fn table(class: &str, head: &[&str], rows: &str) -> String {
    let mut s = format!("<table class=\"{class}\">\n<thead><tr>");
    for h in head {
        let _ = write!(s, "<th>{}</th>", escape(h));
    }
    let _ = write!(s, "</tr></thead>\n<tbody>\n{rows}</tbody>\n</table>\n");
    s
}

fn variables_table(md: &ModelDescription, entries: &[Entry<'_>]) -> String {
    let with_sources = entries.iter().any(|e| !e.source.is_empty());
    let mut rows = String::new();
    for e in entries {
        let v = e.variable;
        let mut cells = vec![
            ("name", format!("<code>{}</code>", escape(&v.name))),
            ("type", escape(v.var_type().map(VarType::name).unwrap_or("?"))),
            ("kind", format!("{} {}", v.causality.name(), v.variability.name())),
            ("start", escape(&start_text(md, v))),
            ("unit", escape(&unit_text(md, v))),
            ("range", escape(&range_text(v))),
            ("description", escape(v.description.as_deref().unwrap_or(""))),
        ];
        if with_sources {
            cells.push(("source", escape(e.source)));
        }
        // An id may not contain whitespace; FMI names may.
        let id = format!("var-{}", v.name.replace(char::is_whitespace, "_"));
        rows.push_str(&row_with_id(Some(&id), &cells));
    }
    let mut head = vec!["Variable", "Type", "Causality, variability", "Start", "Unit", "Range", "Description"];
    if with_sources {
        head.push("Default from");
    }
    table("variables", &head, &rows)
}

/// The start value as the model description gives it, followed by the same value in the
/// display unit when the variable names one (`0.25 (14.3239 deg)`); `calculated` for
/// variables the FMU computes.
pub fn start_text(md: &ModelDescription, v: &ScalarVariable) -> String {
    match v.start() {
        Some(StartValue::Real(x)) => match md.display_unit_of(v) {
            Some(du) if x != 0.0 => format!("{} ({} {})", number(x), short(du.convert(x)), du.name),
            _ => number(x),
        },
        Some(StartValue::Integer(i)) => i.to_string(),
        Some(StartValue::Boolean(b)) => b.to_string(),
        Some(StartValue::String(s)) => format!("{s:?}"),
        None => match v.effective_initial() {
            Some(Initial::Calculated) => "calculated".into(),
            _ => String::new(),
        },
    }
}

/// The unit, with the display unit a tool shows it in (`rad, shown in deg`).
pub fn unit_text(md: &ModelDescription, v: &ScalarVariable) -> String {
    match (v.unit(), md.display_unit_of(v)) {
        (Some(unit), Some(du)) => format!("{unit}, shown in {}", du.name),
        (Some(unit), None) => unit.to_string(),
        _ => String::new(),
    }
}

fn range_text(v: &ScalarVariable) -> String {
    let (min, max) = match (&v.real, &v.integer) {
        (Some(r), _) => (r.min.map(number), r.max.map(number)),
        (_, Some(i)) => (i.min.map(|x| x.to_string()), i.max.map(|x| x.to_string())),
        _ => (None, None),
    };
    match (min, max) {
        (Some(lo), Some(hi)) => format!("{lo} to {hi}"),
        (Some(lo), None) => format!(">= {lo}"),
        (None, Some(hi)) => format!("<= {hi}"),
        (None, None) => String::new(),
    }
}

/// A value as a reader expects it: `0.0001`, `300000`, but `1e-9` rather than
/// `0.000000001` (scientific notation below 1e-4 and from 1e7 on).
pub fn number(x: f64) -> String {
    if x != 0.0 && (x.abs() < 1e-4 || x.abs() >= 1e7) { format!("{x:e}") } else { x.to_string() }
}

/// Six significant digits, trailing zeros dropped.
fn short(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return x.to_string();
    }
    let digits = (5 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

fn summary_table(md: &ModelDescription) -> String {
    let mut rows: Vec<(&str, String)> = vec![("FMI version", md.fmi_version.clone())];
    if let Some(cs) = &md.co_simulation {
        rows.push(("Interface", format!("co-simulation, modelIdentifier {}", cs.model_identifier)));
        rows.push(("Capabilities", capabilities(cs).join(", ")));
    }
    if md.model_exchange.is_some() {
        rows.push(("Interface", "model exchange".into()));
    }
    rows.push(("GUID", md.guid.clone()));
    if let Some(tool) = &md.generation_tool {
        rows.push(("Generation tool", tool.clone()));
    }
    if let Some(d) = &md.default_experiment {
        let f = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_else(|| "not given".into());
        rows.push(("Default experiment", format!("start {} s, stop {} s, step {} s", f(d.start_time), f(d.stop_time), f(d.step_size))));
    }
    let mut html = String::new();
    for (key, value) in rows {
        let _ = writeln!(html, "<tr><th scope=\"row\">{}</th><td>{}</td></tr>", escape(key), escape(&value));
    }
    let categories: Vec<String> = md
        .log_categories
        .iter()
        .flat_map(|l| &l.categories)
        .map(|c| format!("<code>{}</code>: {}", escape(&c.name), escape(c.description.as_deref().unwrap_or(""))))
        .collect();
    if !categories.is_empty() {
        let _ = writeln!(html, "<tr><th scope=\"row\">Log categories</th><td>{}</td></tr>", categories.join("<br/>"));
    }
    format!("<table class=\"summary\">\n<tbody>\n{html}</tbody>\n</table>\n")
}

fn capabilities(cs: &CoSimulation) -> Vec<&'static str> {
    cs.capability_flags().iter().filter(|f| f.1).map(|f| f.0).collect()
}

fn dependencies_table(md: &ModelDescription) -> String {
    let vars = &md.model_variables.variables;
    let mut rows = String::new();
    for u in md.model_structure.outputs.iter().flat_map(|o| &o.unknowns) {
        let Some(output) = vars.get(u.index.wrapping_sub(1)) else {
            continue;
        };
        let inputs = match u.dependency_indices() {
            Some(Ok(deps)) => {
                let names: Vec<String> = deps
                    .iter()
                    .filter_map(|&d| vars.get(d.wrapping_sub(1)))
                    .filter(|v| v.causality == Causality::Input)
                    .map(|v| format!("<code>{}</code>", escape(&v.name)))
                    .collect();
                if names.is_empty() { "none".to_string() } else { names.join(", ") }
            }
            _ => "all inputs (not declared)".to_string(),
        };
        rows.push_str(&row(&[("name", format!("<code>{}</code>", escape(&output.name))), ("inputs", inputs)]));
    }
    table("dependencies", &["Output", "Depends directly on the inputs"], &rows)
}

fn units_table(md: &ModelDescription) -> String {
    let mut rows = String::new();
    for unit in md.unit_definitions.iter().flat_map(|d| &d.units) {
        let base = unit.base_unit.as_ref().map(|b| escape(&b.to_string())).unwrap_or_default();
        let shown: Vec<String> = unit.display_units.iter().map(|d| escape(&d.relation(&unit.name))).collect();
        let users: Vec<String> = md
            .model_variables
            .variables
            .iter()
            .filter(|v| v.unit() == Some(unit.name.as_str()))
            .map(|v| format!("<code>{}</code>", escape(&v.name)))
            .collect();
        rows.push_str(&row(&[("unit", escape(&unit.name)), ("base", base), ("display", shown.join("<br/>")), ("users", users.join(", "))]));
    }
    table("units", &["Unit", "In SI base units", "Display units", "Variables"], &rows)
}
