//! A position-aware pass over the document, run before the serde types see it: syntax errors
//! and malformed attributes are reported with the element and the line; validation errors are
//! given the line of the element they name.

use quick_xml::events::{BytesStart, Event};

use crate::validate::SchemaError;

/// Where the elements that validation errors refer to are.
#[derive(Debug, Default)]
pub(crate) struct Positions {
    pub root: usize,
    /// `(name, line)` of each ScalarVariable, in document order.
    pub variables: Vec<(String, usize)>,
    /// `(list, index, line)` of each ModelStructure Unknown.
    pub unknowns: Vec<(&'static str, usize, usize)>,
}

struct Lines(Vec<usize>);

impl Lines {
    fn new(text: &str) -> Self {
        Lines(text.bytes().enumerate().filter(|(_, b)| *b == b'\n').map(|(i, _)| i).collect())
    }
    /// 1-based line of a byte offset.
    fn line(&self, offset: usize) -> usize {
        self.0.partition_point(|&nl| nl < offset) + 1
    }
}

fn at(line: usize, element: &str, source: SchemaError) -> SchemaError {
    SchemaError::At { line, element: element.to_string(), source: Box::new(source) }
}

type Check = fn(&str) -> Result<(), &'static str>;

fn unsigned(v: &str) -> Result<(), &'static str> {
    v.trim().parse::<u32>().map(drop).map_err(|_| "not an unsigned 32-bit integer")
}
fn index(v: &str) -> Result<(), &'static str> {
    match v.trim().parse::<usize>() {
        Ok(0) => Err("indices start at 1"),
        Ok(_) => Ok(()),
        Err(_) => Err("not a positive integer"),
    }
}
fn integer(v: &str) -> Result<(), &'static str> {
    v.trim().parse::<i32>().map(drop).map_err(|_| "not a 32-bit integer")
}
fn real(v: &str) -> Result<(), &'static str> {
    v.trim().parse::<f64>().map(drop).map_err(|_| "not a number")
}
fn boolean(v: &str) -> Result<(), &'static str> {
    match v.trim() {
        "true" | "false" | "1" | "0" => Ok(()),
        _ => Err("not a boolean (true, false, 1 or 0)"),
    }
}
fn causality(v: &str) -> Result<(), &'static str> {
    match v {
        "parameter" | "calculatedParameter" | "input" | "output" | "local" | "independent" => Ok(()),
        _ => Err("not one of parameter, calculatedParameter, input, output, local, independent"),
    }
}
fn variability(v: &str) -> Result<(), &'static str> {
    match v {
        "constant" | "fixed" | "tunable" | "discrete" | "continuous" => Ok(()),
        _ => Err("not one of constant, fixed, tunable, discrete, continuous"),
    }
}
fn initial(v: &str) -> Result<(), &'static str> {
    match v {
        "exact" | "approx" | "calculated" => Ok(()),
        _ => Err("not one of exact, approx, calculated"),
    }
}
fn indices(v: &str) -> Result<(), &'static str> {
    v.split_whitespace().try_for_each(index)
}

/// Required attributes and attribute checks per element (by its parent where that matters).
fn rules(element: &str, parent: Option<&str>) -> (&'static [&'static str], &'static [(&'static str, Check)]) {
    const CS_BOOLS: &[(&str, Check)] = &[
        ("needsExecutionTool", boolean),
        ("canHandleVariableCommunicationStepSize", boolean),
        ("canInterpolateInputs", boolean),
        ("maxOutputDerivativeOrder", unsigned),
        ("canRunAsynchronuously", boolean),
        ("canBeInstantiatedOnlyOncePerProcess", boolean),
        ("canNotUseMemoryManagementFunctions", boolean),
        ("canGetAndSetFMUstate", boolean),
        ("canSerializeFMUstate", boolean),
        ("providesDirectionalDerivative", boolean),
    ];
    match (element, parent) {
        ("fmiModelDescription", _) => (&["fmiVersion", "modelName", "guid"], &[]),
        ("CoSimulation", Some("fmiModelDescription")) => (&["modelIdentifier"], CS_BOOLS),
        ("ModelExchange", Some("fmiModelDescription")) => (&["modelIdentifier"], &[]),
        ("DefaultExperiment", _) => (&[], &[("startTime", real), ("stopTime", real), ("tolerance", real), ("stepSize", real)]),
        ("ScalarVariable", _) => (
            &["name", "valueReference"],
            &[("valueReference", unsigned), ("causality", causality), ("variability", variability), ("initial", initial)],
        ),
        ("Real", Some("ScalarVariable")) => {
            (&[], &[("start", real), ("min", real), ("max", real), ("nominal", real), ("derivative", index)])
        }
        ("Integer" | "Enumeration", Some("ScalarVariable")) => (&[], &[("start", integer), ("min", integer), ("max", integer)]),
        ("Boolean", Some("ScalarVariable")) => (&[], &[("start", boolean)]),
        ("Unknown", Some("Outputs" | "Derivatives" | "InitialUnknowns")) => (&["index"], &[("index", index), ("dependencies", indices)]),
        ("Category", Some("LogCategories")) => (&["name"], &[]),
        _ => (&[], &[]),
    }
}

fn attr(e: &BytesStart<'_>, key: &str) -> Option<String> {
    e.attributes().flatten().find(|a| a.key.as_ref() == key.as_bytes()).and_then(|a| a.unescape_value().ok().map(|v| v.into_owned()))
}

fn check_element(e: &BytesStart<'_>, parent: Option<&str>, line: usize) -> Result<(), SchemaError> {
    let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
    let label = match attr(e, "name") {
        Some(n) if name == "ScalarVariable" => format!("ScalarVariable name=\"{n}\""),
        _ => name.clone(),
    };
    // quick-xml refuses malformed and duplicated attributes.
    for a in e.attributes() {
        a.map_err(|err| at(line, &label, SchemaError::Xml(err.to_string())))?;
    }
    let (required, checks) = rules(&name, parent);
    for r in required {
        if attr(e, r).is_none() {
            return Err(at(line, &label, SchemaError::MissingAttribute { attribute: r }));
        }
    }
    for (key, check) in checks {
        if let Some(v) = attr(e, key) {
            check(&v).map_err(|problem| at(line, &label, SchemaError::Attribute { attribute: key.to_string(), value: v.clone(), problem }))?;
        }
    }
    Ok(())
}

/// Checks syntax and attributes; returns the positions validation errors are mapped to.
pub(crate) fn scan(xml: &str) -> Result<Positions, SchemaError> {
    let lines = Lines::new(xml);
    let mut reader = quick_xml::Reader::from_str(xml);
    reader.config_mut().check_end_names = true;
    let mut stack: Vec<String> = Vec::new();
    let mut pos = Positions::default();
    let mut seen_root = false;
    loop {
        let start = reader.buffer_position() as usize;
        let ev = match reader.read_event() {
            Ok(ev) => ev,
            Err(e) => {
                let line = lines.line(reader.error_position() as usize);
                return Err(SchemaError::Syntax { line, message: e.to_string() });
            }
        };
        // The event starts at the first '<' at or after the previous position.
        let offset = xml[start..].find('<').map(|i| start + i).unwrap_or(start);
        let line = lines.line(offset);
        match &ev {
            Event::Start(e) | Event::Empty(e) => {
                let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                if stack.is_empty() {
                    if seen_root {
                        return Err(SchemaError::Syntax { line, message: "more than one root element".into() });
                    }
                    seen_root = true;
                    if name != "fmiModelDescription" {
                        return Err(at(line, &name, SchemaError::Xml("the root element must be fmiModelDescription".into())));
                    }
                    pos.root = line;
                }
                let parent = stack.last().map(String::as_str);
                check_element(e, parent, line)?;
                if name == "ScalarVariable" {
                    pos.variables.push((attr(e, "name").unwrap_or_default(), line));
                }
                if name == "Unknown" {
                    let list = match parent {
                        Some("Outputs") => Some("Outputs"),
                        Some("Derivatives") => Some("Derivatives"),
                        Some("InitialUnknowns") => Some("InitialUnknowns"),
                        _ => None,
                    };
                    if let (Some(list), Some(Ok(i))) = (list, attr(e, "index").map(|v| v.trim().parse::<usize>())) {
                        pos.unknowns.push((list, i, line));
                    }
                }
                if matches!(ev, Event::Start(_)) {
                    stack.push(name);
                }
            }
            Event::End(_) => {
                stack.pop();
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if !stack.is_empty() {
        return Err(SchemaError::Syntax { line: lines.line(xml.len()), message: format!("unclosed element <{}>", stack.join("> in <")) });
    }
    if !seen_root {
        return Err(SchemaError::Syntax { line: 1, message: "no root element".into() });
    }
    Ok(pos)
}

/// Gives a validation error the line of the element it is about.
pub(crate) fn place(err: SchemaError, pos: &Positions) -> SchemaError {
    let var_line = |name: &str, nth: usize| pos.variables.iter().filter(|(n, _)| n == name).nth(nth).map(|(_, l)| *l);
    let located = match &err {
        SchemaError::Version(_) => Some((pos.root, "fmiModelDescription".to_string())),
        SchemaError::Variable { name, .. } => var_line(name, 0).map(|l| (l, format!("ScalarVariable name=\"{name}\""))),
        SchemaError::DuplicateName(name) => var_line(name, 1).map(|l| (l, format!("ScalarVariable name=\"{name}\""))),
        SchemaError::DuplicateValueReference { second, .. } => {
            var_line(second, 0).map(|l| (l, format!("ScalarVariable name=\"{second}\"")))
        }
        SchemaError::Structure { list, index, .. } => pos
            .unknowns
            .iter()
            .find(|(l, i, _)| l == list && i == index)
            .map(|(_, _, line)| (*line, format!("{list}/Unknown"))),
        _ => None,
    };
    match located {
        Some((line, element)) => at(line, &element, err),
        None => err,
    }
}
