//! An FMU's `documentation/index.html` (FMI 2.0, section 2.3; FMI 3.0, section 2.5),
//! generated from its model description and a short Markdown text written beside it, so the
//! page cannot drift from what the FMU declares.
//!
//! One text gives the page of both archives: [`render_for`] writes it in the terms of either
//! FMI version ([`FmiVersion`]): type names (`Real` or `Float64`), the token (`guid` or
//! `instantiationToken`), capability flags, function names, and the variables only FMI 3.0
//! has (`time` and the arrays, see [`crate::fmi3`]), all taken from the FMI 2.0 description.
//!
//! The text is CommonMark. Fenced code blocks whose info string is one of these are
//! replaced by what the model description declares:
//!
//! - ```` ```summary ````: FMI version, identifiers, default experiment, capabilities and log
//!   categories;
//! - ```` ```variables ````: one variable per line, its name and optionally, after
//!   whitespace, where its default comes from; rendered as a table of name, type, causality
//!   and variability, start value, unit (and display unit), range and description. Every
//!   variable of the version's description must be listed in exactly one such block; a
//!   variable only FMI 3.0 has is left out of the FMI 2.0 page. A first line `### heading`
//!   (levels 2 to 6) is the block's own heading, shown with its table and left out with it
//!   (a block of FMI 3.0's `time` alone is absent from the FMI 2.0 page);
//! - ```` ```dependencies ````: the direct feedthrough that ModelStructure declares;
//! - ```` ```units ````: the unit definitions, their display units and the variables using them;
//! - ```` ```calling-sequence ````: its content (a master's loop over the communication points,
//!   in version-neutral pseudo-code) inside the version's calls before and after it, with the
//!   start and stop time of the default experiment.
//!
//! All text is escaped, the text's own raw HTML included; images and links that leave the
//! page are refused, so the page is self-contained.

use std::collections::HashMap;
use std::fmt::Write;

use pulldown_cmark::{CodeBlockKind, CowStr, Event, Options, Parser, Tag, TagEnd};

use crate::fmi3;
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

/// The FMI version whose archive a page goes into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    Fmi2,
    Fmi3,
}

impl FmiVersion {
    fn number(self) -> &'static str {
        match self {
            FmiVersion::Fmi2 => "2.0",
            FmiVersion::Fmi3 => "3.0",
        }
    }

    /// What the model description calls the token an instance must be given back.
    fn token(self) -> &'static str {
        match self {
            FmiVersion::Fmi2 => "GUID",
            FmiVersion::Fmi3 => "instantiationToken",
        }
    }

    fn type_name(self, t: VarType) -> &'static str {
        match self {
            FmiVersion::Fmi2 => t.name(),
            FmiVersion::Fmi3 => fmi3::type_name(t),
        }
    }

    /// The functions a master calls around its loop, and the ones it calls in it.
    fn calls(self) -> [&'static str; 4] {
        match self {
            FmiVersion::Fmi2 => [
                "instantiate both (fmi2Instantiate); fmi2SetupExperiment(start {start}, stop {stop}) on each",
                "fmi2EnterInitializationMode; set parameters (optional); fmi2ExitInitializationMode",
                "fmi2Terminate; fmi2FreeInstance",
                "get, set and doStep are fmi2GetReal (fmi2GetInteger, fmi2GetBoolean), fmi2SetReal, fmi2DoStep",
            ],
            FmiVersion::Fmi3 => [
                "instantiate both (fmi3InstantiateCoSimulation, event mode not used, no early return)",
                "fmi3EnterInitializationMode(start {start}, stop {stop}); set parameters (optional); fmi3ExitInitializationMode",
                "fmi3Terminate; fmi3FreeInstance",
                "get, set and doStep are fmi3GetFloat64 (fmi3GetInt32, fmi3GetBoolean), fmi3SetFloat64, fmi3DoStep; \
                 a value reference is the variable's 1-based position in this description, not its FMI 2.0 one: look it up by name",
            ],
        }
    }
}

/// The HTML page for `md`, with `prose` (Markdown, see the module documentation) as its
/// body, for the FMI 2.0 archive.
pub fn render(md: &ModelDescription, prose: &str) -> Result<String, DocsError> {
    render_for(md, prose, FmiVersion::Fmi2)
}

/// The HTML page for the archive of `version` of the FMU that `md` (the FMI 2.0 description)
/// declares.
pub fn render_for(md: &ModelDescription, prose: &str, version: FmiVersion) -> Result<String, DocsError> {
    let arrays = fmi3::arrays(md).map_err(|message| DocsError { line: None, message })?;
    let ctx = Page { md, version, arrays };
    let body = render_body(&ctx, prose)?;
    Ok(page(&ctx, &body))
}

/// What the page is written from: the FMI 2.0 description, the version, FMI 3.0's arrays.
struct Page<'a> {
    md: &'a ModelDescription,
    version: FmiVersion,
    arrays: Vec<fmi3::ArrayView<'a>>,
}

/// Something a variables table can list.
#[derive(Clone, Copy)]
enum Item<'a> {
    Scalar(&'a ScalarVariable),
    /// FMI 3.0's independent variable.
    Time,
    Array(&'a fmi3::ArrayView<'a>),
}

impl<'a> Page<'a> {
    fn item(&'a self, name: &str) -> Option<Item<'a>> {
        if let Some(v) = self.md.variable(name) {
            return Some(Item::Scalar(v));
        }
        if name == fmi3::TIME_NAME {
            return Some(Item::Time);
        }
        self.arrays.iter().find(|a| a.name == name).map(Item::Array)
    }

    /// Whether the version's description declares `item`.
    fn declares(&self, item: Item<'_>) -> bool {
        matches!(item, Item::Scalar(_)) || self.version == FmiVersion::Fmi3
    }

    /// The names of every variable the version's description declares.
    fn names(&self) -> Vec<&str> {
        let mut names: Vec<&str> = self.md.model_variables.variables.iter().map(|v| v.name.as_str()).collect();
        if self.version == FmiVersion::Fmi3 {
            names.push(fmi3::TIME_NAME);
            names.extend(self.arrays.iter().map(|a| a.name));
        }
        names
    }
}

/// Escapes text for HTML element content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    pulldown_cmark_escape::escape_html(&mut out, text).expect("writing to a String cannot fail");
    out
}

fn page(ctx: &Page<'_>, body: &str) -> String {
    let md = ctx.md;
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
        "<footer>Generated from this FMU's <code>modelDescription.xml</code> (FMI {}, {} <code>{}</code>) \
         and the text kept beside it: every table lists what the model description declares.</footer>\n\
         </main>\n</body>\n</html>\n",
        ctx.version.number(),
        ctx.version.token(),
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

fn render_body(ctx: &Page<'_>, prose: &str) -> Result<String, DocsError> {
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
                    let html = expand(ctx, name, text, *first, &mut placed)?;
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
    check_all_placed(ctx, &placed)?;
    let mut html = String::new();
    pulldown_cmark::html::push_html(&mut html, events.into_iter());
    Ok(html)
}

fn is_directive(info: &str) -> bool {
    matches!(info.trim(), "summary" | "variables" | "dependencies" | "units" | "calling-sequence")
}

fn expand(ctx: &Page<'_>, directive: &str, text: &str, first: usize, placed: &mut Placed) -> Result<String, DocsError> {
    let md = ctx.md;
    let content = text.lines().position(|l| !l.trim().is_empty());
    if let (false, Some(i)) = (matches!(directive, "variables" | "calling-sequence"), content) {
        return Err(refuse(first + i, format!("a ```{directive} block takes no content")));
    }
    Ok(match directive {
        "summary" => summary_table(ctx),
        "dependencies" => dependencies_table(md),
        "units" => units_table(md),
        "calling-sequence" => calling_sequence(ctx, text),
        _ => {
            let (heading, entries) = variable_entries(ctx, text, first, placed)?;
            variables_section(ctx, heading, &entries)
        }
    })
}

/// The loop of a ```calling-sequence block inside the version's calls.
fn calling_sequence(ctx: &Page<'_>, body: &str) -> String {
    let [before, init, after, in_loop] = ctx.version.calls();
    let experiment = ctx.md.default_experiment.as_ref();
    let time = |t: Option<f64>, default: &str| t.map(number).unwrap_or_else(|| default.into());
    let start = time(experiment.and_then(|d| d.start_time), "t0");
    let stop = time(experiment.and_then(|d| d.stop_time), "tEnd");
    let fill = |line: &str| line.replace("{start}", &start).replace("{stop}", &stop);
    let text = format!("{}\n{}\n{}{}\n({in_loop})\n", fill(before), fill(init), body, after);
    format!("<pre><code class=\"language-text\">{}</code></pre>\n", escape(&text))
}

/// One row of a variables table: the variable and where its default comes from.
struct Entry<'a> {
    item: Item<'a>,
    source: &'a str,
}

/// A ```variables block's own heading (`### Independent variable` as its first line): shown
/// with the table, and left out with it on a version's page that declares none of the block's
/// variables (FMI 3.0's `time` on the FMI 2.0 page).
struct BlockHeading<'a> {
    level: usize,
    text: &'a str,
}

type Heading<'a> = Option<BlockHeading<'a>>;

fn variable_entries<'a>(
    ctx: &'a Page<'a>,
    text: &'a str,
    first: usize,
    placed: &mut Placed,
) -> Result<(Heading<'a>, Vec<Entry<'a>>), DocsError> {
    let mut entries = Vec::new();
    let mut heading = None;
    let mut content_seen = false;
    for (i, raw) in text.lines().enumerate() {
        let line = first + i;
        let raw = raw.trim();
        if raw.is_empty() {
            continue;
        }
        if raw.starts_with('#') {
            if content_seen {
                return Err(refuse(line, "a heading must be the first line of its ```variables block".into()));
            }
            heading = Some(block_heading(raw, line)?);
            content_seen = true;
            continue;
        }
        content_seen = true;
        let (name, source) = raw.split_once(char::is_whitespace).unwrap_or((raw, ""));
        let Some(item) = ctx.item(name) else {
            return Err(refuse(line, format!("no variable named {name:?} in the model description")));
        };
        if let Some(earlier) = placed.insert(name.to_string(), line) {
            return Err(refuse(line, format!("variable {name:?} is listed a second time (first on line {earlier})")));
        }
        if ctx.declares(item) {
            entries.push(Entry { item, source: source.trim() });
        }
    }
    Ok((heading, entries))
}

/// `### text` (two to six `#`, as Markdown's headings below the page's title).
fn block_heading(raw: &str, line: usize) -> Result<BlockHeading<'_>, DocsError> {
    let level = raw.chars().take_while(|&c| c == '#').count();
    let text = raw[level..].trim();
    if !(2..=6).contains(&level) || text.is_empty() || !raw[level..].starts_with(' ') {
        return Err(refuse(line, format!("{raw:?} is not a heading of level 2 to 6 (\"## text\" to \"###### text\")")));
    }
    Ok(BlockHeading { level, text })
}

/// The block's heading and table, or nothing when the version declares none of its variables.
fn variables_section(ctx: &Page<'_>, heading: Heading<'_>, entries: &[Entry<'_>]) -> String {
    let table = variables_table(ctx, entries);
    match heading {
        Some(h) if !table.is_empty() => format!("<h{0}>{1}</h{0}>\n{table}", h.level, escape(h.text)),
        _ => table,
    }
}

fn check_all_placed(ctx: &Page<'_>, placed: &Placed) -> Result<(), DocsError> {
    let missing: Vec<&str> = ctx.names().into_iter().filter(|n| !placed.contains_key(*n)).collect();
    if missing.is_empty() {
        return Ok(());
    }
    Err(DocsError {
        line: None,
        message: format!(
            "variables of the FMI {} model description listed in no ```variables block: {}",
            ctx.version.number(),
            missing.join(", ")
        ),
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

fn variables_table(ctx: &Page<'_>, entries: &[Entry<'_>]) -> String {
    if entries.is_empty() {
        // A block of FMI 3.0 variables on the FMI 2.0 page.
        return String::new();
    }
    let with_sources = entries.iter().any(|e| !e.source.is_empty());
    let mut rows = String::new();
    for e in entries {
        let (name, mut cells) = item_cells(ctx, e.item);
        if with_sources {
            cells.push(("source", escape(e.source)));
        }
        // An id may not contain whitespace; FMI names may.
        let id = format!("var-{}", name.replace(char::is_whitespace, "_"));
        rows.push_str(&row_with_id(Some(&id), &cells));
    }
    let mut head = vec!["Variable", "Type", "Causality, variability", "Start", "Unit", "Range", "Description"];
    if with_sources {
        head.push("Default from");
    }
    table("variables", &head, &rows)
}

/// One variable's row, as text (the type cell as HTML).
struct RowText<'a> {
    name: &'a str,
    type_html: String,
    causality: &'static str,
    variability: &'static str,
    start: String,
    unit: String,
    range: String,
    description: &'a str,
}

fn row_text<'a>(ctx: &Page<'a>, item: Item<'a>) -> RowText<'a> {
    let code = |name: &str| format!("<code>{}</code>", escape(name));
    match item {
        Item::Scalar(v) => RowText {
            name: &v.name,
            type_html: escape(v.var_type().map(|t| ctx.version.type_name(t)).unwrap_or("?")),
            causality: v.causality.name(),
            variability: v.variability.name(),
            start: start_text(ctx.md, v),
            unit: unit_text(ctx.md, v),
            range: range_text(v),
            description: v.description.as_deref().unwrap_or(""),
        },
        Item::Time => RowText {
            name: fmi3::TIME_NAME,
            type_html: "Float64".into(),
            causality: "independent",
            variability: "continuous",
            start: String::new(),
            unit: String::new(),
            range: String::new(),
            description: fmi3::TIME_DESCRIPTION,
        },
        Item::Array(a) => {
            let links: Vec<String> =
                a.elements.iter().map(|x| format!("<a href=\"#var-{}\">{}</a>", escape(&x.name), code(&x.name))).collect();
            RowText {
                name: a.name,
                type_html: format!("Float64[{}] of {}", a.elements.len(), links.join(", ")),
                causality: a.elements[0].causality.name(),
                variability: a.elements[0].variability.name(),
                // The FMI 3.0 description gives an array no start: an output's is calculated.
                start: if a.elements[0].causality == Causality::Output { "calculated".into() } else { String::new() },
                unit: a.unit().unwrap_or("").to_string(),
                range: String::new(),
                description: a.description.unwrap_or(""),
            }
        }
    }
}

/// The item's name and its cells: name, type, causality and variability, start, unit, range, description.
fn item_cells<'a>(ctx: &Page<'a>, item: Item<'a>) -> (&'a str, Vec<(&'static str, String)>) {
    let r = row_text(ctx, item);
    let cells = vec![
        ("name", format!("<code>{}</code>", escape(r.name))),
        ("type", r.type_html),
        ("kind", format!("{} {}", r.causality, r.variability)),
        ("start", escape(&r.start)),
        ("unit", escape(&r.unit)),
        ("range", escape(&r.range)),
        ("description", escape(r.description)),
    ];
    (r.name, cells)
}

/// The variable table of the project's interface document for `md`: a Markdown table with
/// one row per variable in the model description's order (name, type, causality, start,
/// unit, meaning), so the document can be checked against, and regenerated from, the model
/// description it describes.
pub fn interface_table(md: &ModelDescription) -> String {
    let cell = |text: &str| text.replace('|', "\\|");
    let mut table = String::from("| name | type | causality | start | unit | meaning |\n|---|---|---|---|---|---|\n");
    for v in &md.model_variables.variables {
        let start = declared_start(v).unwrap_or_default();
        let unit = unit_shown(md, v, |unit, display| format!("{unit} (shown in {display})"));
        let ty = v.var_type().map_or("", |t| t.name());
        let row = [ty, v.causality.name(), &start, &unit, v.description.as_deref().unwrap_or("")].map(cell);
        table.push_str(&format!("| `{}` | {} |\n", v.name, row.join(" | ")));
    }
    table
}

/// The start value as the model description gives it, followed by the same value in the
/// display unit when the variable names one (`0.25 (14.3239 deg)`); `calculated` for
/// variables the FMU computes.
pub fn start_text(md: &ModelDescription, v: &ScalarVariable) -> String {
    let Some(start) = declared_start(v) else {
        return if matches!(v.effective_initial(), Some(Initial::Calculated)) { "calculated".into() } else { String::new() };
    };
    match (v.start(), md.display_unit_of(v)) {
        (Some(StartValue::Real(x)), Some(du)) if x != 0.0 => format!("{start} ({} {})", short(du.convert(x)), du.name),
        _ => start,
    }
}

/// The start value as the model description declares it (`1e-9`, `3`, `true`, `"text"`).
fn declared_start(v: &ScalarVariable) -> Option<String> {
    Some(match v.start()? {
        StartValue::Real(x) => number(x),
        StartValue::Integer(i) => i.to_string(),
        StartValue::Boolean(b) => b.to_string(),
        StartValue::String(s) => format!("{s:?}"),
    })
}

/// The unit, with the display unit a tool shows it in (`rad, shown in deg`).
pub fn unit_text(md: &ModelDescription, v: &ScalarVariable) -> String {
    unit_shown(md, v, |unit, display| format!("{unit}, shown in {display}"))
}

/// The variable's unit, `shown(unit, display unit)` when it names a display unit, and empty
/// when it has no unit.
fn unit_shown(md: &ModelDescription, v: &ScalarVariable, shown: impl Fn(&str, &str) -> String) -> String {
    match (md.unit_of(v), md.display_unit_of(v)) {
        (Some(unit), Some(du)) => shown(unit, &du.name),
        (Some(unit), None) => unit.to_string(),
        (None, _) => String::new(),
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

fn summary_table(ctx: &Page<'_>) -> String {
    let (md, version) = (ctx.md, ctx.version);
    let mut rows: Vec<(&str, String)> = vec![("FMI version", version.number().to_string())];
    if let Some(cs) = &md.co_simulation {
        rows.push(("Interface", format!("co-simulation, modelIdentifier {}", cs.model_identifier)));
        rows.push(("Capabilities", capabilities(cs, version).join(", ")));
    }
    if let Some(me) = &md.model_exchange {
        let vars = &md.model_variables.variables;
        let states: Vec<&str> = md.continuous_states().iter().map(|s| vars[s.state - 1].name.as_str()).collect();
        rows.push((
            "Interface",
            format!(
                "Model Exchange, modelIdentifier {}: continuous states {}; {} event indicator(s)",
                me.model_identifier,
                if states.is_empty() { "none".to_string() } else { states.join(", ") },
                md.number_of_event_indicators
            ),
        ));
        rows.push(("Model Exchange capabilities", model_exchange_capabilities(me, version).join(", ")));
    }
    rows.push((version.token(), md.guid.clone()));
    let tool = match version {
        FmiVersion::Fmi2 => md.generation_tool.clone(),
        FmiVersion::Fmi3 => Some(fmi3::GENERATION_TOOL.to_string()),
    };
    if let Some(tool) = tool {
        rows.push(("Generation tool", tool));
    }
    if let Some(d) = &md.default_experiment {
        let f = |x: Option<f64>| x.map(|v| v.to_string()).unwrap_or_else(|| "not given".into());
        rows.push(("Default experiment", format!("start {} s, stop {} s, step {} s", f(d.start_time), f(d.stop_time), f(d.step_size))));
    }
    let mut html = String::new();
    for (key, value) in rows {
        let _ = writeln!(html, "<tr><th scope=\"row\">{}</th><td>{}</td></tr>", escape(key), escape(&value));
    }
    let description = |c: &Category| {
        let d = c.description.as_deref().unwrap_or("");
        if version == FmiVersion::Fmi3 { fmi3::category_description(d) } else { d.to_string() }
    };
    let categories: Vec<String> = md
        .log_categories
        .iter()
        .flat_map(|l| &l.categories)
        .map(|c| format!("<code>{}</code>: {}", escape(&c.name), escape(&description(c))))
        .collect();
    if !categories.is_empty() {
        let _ = writeln!(html, "<tr><th scope=\"row\">Log categories</th><td>{}</td></tr>", categories.join("<br/>"));
    }
    format!("<table class=\"summary\">\n<tbody>\n{html}</tbody>\n</table>\n")
}

fn capabilities(cs: &CoSimulation, version: FmiVersion) -> Vec<&'static str> {
    let on = |flags: &[(&'static str, bool)]| flags.iter().filter(|f| f.1).map(|f| f.0).collect();
    match version {
        FmiVersion::Fmi2 => on(&cs.capability_flags()),
        FmiVersion::Fmi3 => on(&fmi3::capability_flags(cs)),
    }
}

fn model_exchange_capabilities(me: &ModelExchange, version: FmiVersion) -> Vec<&'static str> {
    let on = |flags: &[(&'static str, bool)]| flags.iter().filter(|f| f.1).map(|f| f.0).collect();
    match version {
        FmiVersion::Fmi2 => on(&me.capability_flags()),
        FmiVersion::Fmi3 => on(&fmi3::model_exchange_flags(me)),
    }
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
            .filter(|v| md.unit_of(v) == Some(unit.name.as_str()))
            .map(|v| format!("<code>{}</code>", escape(&v.name)))
            .collect();
        rows.push_str(&row(&[("unit", escape(&unit.name)), ("base", base), ("display", shown.join("<br/>")), ("users", users.join(", "))]));
    }
    table("units", &["Unit", "In SI base units", "Display units", "Variables"], &rows)
}
