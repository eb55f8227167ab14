//! SSP 1.0 archives (System Structure and Parameterization, `.ssp`): the harness writes one per
//! experiment, and `run` accepts one in place of an experiment file.
//!
//! # What an archive written here holds
//! - `SystemStructure.ssd`: one system named after the experiment, a `Component` per FMU of the
//!   experiment (`source="resources/<archive>.fmu"`), its `Connectors`, one `ParameterBinding`
//!   per component that has start values, the experiment's `Connections` in file order, and a
//!   `DefaultExperiment` with the start and stop time. SSP 1.0 has no step size; it is in an
//!   annotation of the `DefaultExperiment` (type [`ANNOTATION_TYPE`]:
//!   `<h:Experiment stepSize="0.001" recordEvery="1"/>`), which other tools ignore.
//! - An OpenModelica annotation on the system (type [`OMS_ANNOTATION_TYPE`]): OMSimulator takes
//!   a system's type from it and refuses a system without one ("Unable to add System"), so the
//!   archive declares a weakly coupled system with a fixed-step master at the experiment's step,
//!   in the form OMSimulator itself writes:
//!   `<oms:Annotations><oms:SimulationInformation><oms:FixedStepMaster description="oms-ma"
//!   stepSize="0.001" .../></oms:SimulationInformation></oms:Annotations>`. SSP allows such
//!   vendor annotations, and other tools ignore them.
//! - `resources/<archive>.fmu`: the FMUs, byte for byte.
//! - `resources/<component>.ssv`: the component's start values as an SSP parameter set named
//!   after the experiment (ecos merges the sets of one name over all components and applies
//!   them when initialized with that name).
//!
//! Connectors are declared for every connected variable, every recorded one (so the tools that
//! only record connectors record the same columns) and every parameter given a value. A start
//! value of an *input* that nothing drives (the disturbance `d`) is bound by the parameter set
//! but not declared as a connector: fmpy's `simulate_ssp` sets every input connector from its
//! connection at each step, and an input connector without a connection breaks its connection
//! lookup.
//!
//! # How SSP masters step such a system (measured; see docs/interoperability.md)
//! SSP describes structure, not the master algorithm. fmpy's `simulate_ssp` and ecos both read
//! all outputs right after the step and set all inputs before the next one (Jacobi), so the
//! identifier's `u`, which depends directly on `x`, reaches the plant one step late: it is read
//! before the new `x` is set. The harness reproduces both with
//! [`Propagation`](crate::master::Propagation) (`run --propagation`).
//!
//! The ServoIdentifier's default `u_delay = 1` makes its `u` at `t_k` the command of `t_{k-1}`,
//! which no longer depends on the `x` of the same instant, with its model side delayed alike;
//! sequential and Jacobi masters then run the same loop, so the archives need not set it (and
//! fmpy's `simulate_ssp`, which applies no parameter set unless asked, gets the same run).
//!
//! # Reading
//! The `.ssd` is parsed with quick-xml and serde (namespace prefixes are not checked, element
//! names are). The step size comes from `--step`, else the harness's own annotation, else the
//! fixed-step master of an OpenModelica annotation on the system (as OMSimulator writes it,
//! with or without the enclosing `oms:Annotations`). Supported: one flat system of FMU components whose `source` is a file inside the
//! archive, connections between component connectors without transformations, parameter
//! bindings inline or from `.ssv` files inside the archive (no prefix, no parameter mapping).
//! Anything else is refused with a message that names it. The archive is extracted with the
//! FMU importer's checks (no `..`, absolute paths, links, duplicates, size bombs).

use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use fmi2_schema::{Causality, VarType};
use serde::Deserialize;

use crate::experiment::{Experiment, FmuCache, FmuEntry};
use crate::import::{Fmu, Limits};
use crate::master::StepPlan;

pub const SSD_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub const SSC_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
pub const SSV_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
/// The annotation of the `DefaultExperiment` that carries the step size.
pub const ANNOTATION_TYPE: &str = "org.servo-harness.experiment";
const ANNOTATION_NS: &str = "urn:servo-harness:experiment";
/// OMSimulator's annotation type, and the namespace its `oms.xsd` declares (the one its own
/// archives bind the `oms` prefix to; it matches elements by that prefix).
pub const OMS_ANNOTATION_TYPE: &str = "org.openmodelica";
pub const OMS_NS: &str = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd";

#[derive(Debug, thiserror::Error)]
pub enum SspError {
    #[error("{}: {message}", file.display())]
    Invalid { file: PathBuf, message: String },
    #[error(transparent)]
    Import(#[from] crate::import::ImportError),
    #[error(transparent)]
    Experiment(#[from] crate::experiment::ExperimentError),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn invalid(file: &Path, message: impl Into<String>) -> SspError {
    SspError::Invalid { file: file.to_path_buf(), message: message.into() }
}

/// Escapes text for an XML attribute value.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            '\n' => o.push_str("&#10;"),
            '\r' => o.push_str("&#13;"),
            '\t' => o.push_str("&#9;"),
            c => o.push(c),
        }
    }
    o
}

/// An `xs:double` that reads back to the same `f64`.
fn double(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x.is_infinite() {
        if x > 0.0 { "INF".into() } else { "-INF".into() }
    } else {
        format!("{x:?}")
    }
}

/// A typed parameter value of a parameter set.
#[derive(Debug, Clone, PartialEq)]
pub enum SsvValue {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl SsvValue {
    fn element(&self) -> String {
        match self {
            SsvValue::Real(x) => format!(r#"<ssv:Real value="{}"/>"#, double(*x)),
            SsvValue::Integer(i) => format!(r#"<ssv:Integer value="{i}"/>"#),
            SsvValue::Boolean(b) => format!(r#"<ssv:Boolean value="{b}"/>"#),
            SsvValue::String(s) => format!(r#"<ssv:String value="{}"/>"#, esc(s)),
        }
    }

    fn to_toml(&self) -> toml::Value {
        match self {
            SsvValue::Real(x) => toml::Value::Float(*x),
            SsvValue::Integer(i) => toml::Value::Integer(*i as i64),
            SsvValue::Boolean(b) => toml::Value::Boolean(*b),
            SsvValue::String(s) => toml::Value::String(s.clone()),
        }
    }
}

/// The text of one `.ssv` file.
pub fn ssv_text(set_name: &str, params: &[(String, SsvValue)]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(s, r#"<ssv:ParameterSet xmlns:ssv="{SSV_NS}" version="1.0" name="{}">"#, esc(set_name));
    let _ = writeln!(s, "  <ssv:Parameters>");
    for (name, v) in params {
        let _ = writeln!(s, r#"    <ssv:Parameter name="{}">{}</ssv:Parameter>"#, esc(name), v.element());
    }
    let _ = writeln!(s, "  </ssv:Parameters>");
    let _ = writeln!(s, "</ssv:ParameterSet>");
    s
}

fn kind_of(c: Causality) -> Option<&'static str> {
    match c {
        Causality::Input => Some("input"),
        Causality::Output => Some("output"),
        Causality::Parameter => Some("parameter"),
        Causality::CalculatedParameter => Some("calculatedParameter"),
        _ => None,
    }
}

fn type_element(t: VarType) -> &'static str {
    match t {
        VarType::Real => "<ssc:Real/>",
        VarType::Integer => "<ssc:Integer/>",
        VarType::Boolean => "<ssc:Boolean/>",
        VarType::String => "<ssc:String/>",
        // An enumeration needs an Enumerations section; the harness does not connect them.
        VarType::Enumeration => "<ssc:Integer/>",
    }
}

/// Converts a start value of the experiment to the variable's type.
fn typed(exp: &Experiment, port: &str, t: VarType, v: &toml::Value, line: Option<usize>) -> Result<SsvValue, SspError> {
    let bad = || {
        SspError::Experiment(crate::experiment::ExperimentError {
            file: exp.file.clone(),
            line,
            message: format!("{port}: {v} is not a valid {} value", t.name()),
        })
    };
    Ok(match (t, v) {
        (VarType::Real, toml::Value::Float(x)) => SsvValue::Real(*x),
        (VarType::Real, toml::Value::Integer(i)) => SsvValue::Real(*i as f64),
        (VarType::Integer | VarType::Enumeration, toml::Value::Integer(i)) => SsvValue::Integer(i32::try_from(*i).map_err(|_| bad())?),
        (VarType::Boolean, toml::Value::Boolean(b)) => SsvValue::Boolean(*b),
        (VarType::String, toml::Value::String(s)) => SsvValue::String(s.clone()),
        _ => return Err(bad()),
    })
}

/// The files of an SSP archive for `exp`: `(name in the archive, bytes)`, the `.ssd` first.
pub fn ssp_entries(exp: &Experiment, fmus: &[Fmu]) -> Result<Vec<(String, Vec<u8>)>, SspError> {
    let h = match &exp.step {
        StepPlan::Fixed(h) => *h,
        _ => return Err(invalid(&exp.file, "an SSP archive can carry a fixed step size only")),
    };
    // Archive names of the FMUs (one entry per distinct archive).
    let mut resources: Vec<(String, PathBuf)> = Vec::new();
    let mut source_of = Vec::new();
    for f in &exp.fmus {
        let canon = std::fs::canonicalize(&f.path).unwrap_or_else(|_| f.path.clone());
        if let Some((name, _)) = resources.iter().find(|(_, p)| *p == canon) {
            source_of.push(name.clone());
            continue;
        }
        let file = f.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| format!("{}.fmu", f.name));
        let mut name = format!("resources/{file}");
        if resources.iter().any(|(n, _)| *n == name) {
            name = format!("resources/{}_{file}", f.name);
        }
        resources.push((name.clone(), canon));
        source_of.push(name);
    }

    // Connectors per component: (variable, kind, type), first mention first.
    let mut connectors: Vec<Vec<(String, &'static str, VarType)>> = vec![Vec::new(); exp.fmus.len()];
    let unit_of = |port: &str| -> Result<(usize, String), SspError> {
        let (u, v) = port.split_once('.').ok_or_else(|| invalid(&exp.file, format!("{port:?} is not of the form unit.variable")))?;
        let i = exp.fmus.iter().position(|f| f.name == u).ok_or_else(|| invalid(&exp.file, format!("no fmu named {u:?}")))?;
        Ok((i, v.to_string()))
    };
    let declare = |conn: &mut Vec<Vec<(String, &'static str, VarType)>>, i: usize, var: &str| -> Result<(), SspError> {
        let (_, sv) = fmus[i].variable(var).map_err(|e| invalid(&exp.file, format!("{}: {e}", exp.fmus[i].name)))?;
        let (Some(kind), Some(t)) = (kind_of(sv.causality), sv.var_type()) else {
            return Ok(());
        };
        if !conn[i].iter().any(|c| c.0 == var) {
            conn[i].push((var.to_string(), kind, t));
        }
        Ok(())
    };
    for (a, b, _) in &exp.connections {
        let (ia, va) = unit_of(a)?;
        let (ib, vb) = unit_of(b)?;
        declare(&mut connectors, ia, &va)?;
        declare(&mut connectors, ib, &vb)?;
    }
    for (r, _) in &exp.record {
        match r.strip_suffix(".*") {
            Some(unit) => {
                let (i, _) = unit_of(&format!("{unit}.*"))?;
                let outs: Vec<String> = fmus[i]
                    .variables()
                    .iter()
                    .filter(|v| v.causality == Causality::Output && v.var_type() != Some(VarType::String))
                    .map(|v| v.name.clone())
                    .collect();
                for o in outs {
                    declare(&mut connectors, i, &o)?;
                }
            }
            None => {
                let (i, v) = unit_of(r)?;
                declare(&mut connectors, i, &v)?;
            }
        }
    }
    // Parameter sets, and connectors for the parameters among them.
    let mut sets: Vec<Vec<(String, SsvValue)>> = vec![Vec::new(); exp.fmus.len()];
    for (i, f) in exp.fmus.iter().enumerate() {
        for (var, value, line) in &f.starts {
            let port = format!("{}.{var}", f.name);
            let (_, sv) = fmus[i].variable(var).map_err(|e| invalid(&exp.file, format!("{}: {e}", f.name)))?;
            let t = sv.var_type().ok_or_else(|| invalid(&exp.file, format!("{port}: no type")))?;
            sets[i].push((var.clone(), typed(exp, &port, t, value, *line)?));
            if matches!(sv.causality, Causality::Parameter | Causality::CalculatedParameter) {
                declare(&mut connectors, i, var)?;
            }
        }
    }

    let mut ssd = String::new();
    let w = &mut ssd;
    let _ = writeln!(w, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let desc = exp.description.as_deref().map(|d| format!(r#" description="{}""#, esc(d))).unwrap_or_default();
    let _ = writeln!(
        w,
        r#"<ssd:SystemStructureDescription xmlns:ssd="{SSD_NS}" xmlns:ssc="{SSC_NS}" xmlns:oms="{OMS_NS}" version="1.0" name="{}"{desc} generationTool="servo-harness {}">"#,
        esc(&exp.name),
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(w, r#"  <ssd:System name="{}">"#, esc(&exp.name));
    let _ = writeln!(w, "    <ssd:Elements>");
    let mut ssv_files = Vec::new();
    for (i, f) in exp.fmus.iter().enumerate() {
        let _ = writeln!(
            w,
            r#"      <ssd:Component name="{}" type="application/x-fmu-sharedlibrary" source="{}" implementation="CoSimulation">"#,
            esc(&f.name),
            esc(&source_of[i])
        );
        if !connectors[i].is_empty() {
            let _ = writeln!(w, "        <ssd:Connectors>");
            for (name, kind, t) in &connectors[i] {
                let _ = writeln!(w, r#"          <ssd:Connector name="{}" kind="{kind}">{}</ssd:Connector>"#, esc(name), type_element(*t));
            }
            let _ = writeln!(w, "        </ssd:Connectors>");
        }
        if !sets[i].is_empty() {
            let ssv = format!("resources/{}.ssv", f.name);
            let _ = writeln!(w, "        <ssd:ParameterBindings>");
            let _ = writeln!(w, r#"          <ssd:ParameterBinding type="application/x-ssp-parameter-set" source="{}"/>"#, esc(&ssv));
            let _ = writeln!(w, "        </ssd:ParameterBindings>");
            ssv_files.push((ssv, ssv_text(&exp.name, &sets[i]).into_bytes()));
        }
        let _ = writeln!(w, "      </ssd:Component>");
    }
    let _ = writeln!(w, "    </ssd:Elements>");
    if !exp.connections.is_empty() {
        let _ = writeln!(w, "    <ssd:Connections>");
        for (a, b, _) in &exp.connections {
            let (ua, va) = a.split_once('.').expect("checked above");
            let (ub, vb) = b.split_once('.').expect("checked above");
            let _ = writeln!(
                w,
                r#"      <ssd:Connection startElement="{}" startConnector="{}" endElement="{}" endConnector="{}"/>"#,
                esc(ua),
                esc(va),
                esc(ub),
                esc(vb)
            );
        }
        let _ = writeln!(w, "    </ssd:Connections>");
    }
    w.push_str(&oms_system_annotation(h));
    let _ = writeln!(w, "  </ssd:System>");
    let _ = writeln!(w, r#"  <ssd:DefaultExperiment startTime="{}" stopTime="{}">"#, double(exp.start), double(exp.stop));
    let _ = writeln!(w, "    <ssd:Annotations>");
    let _ = writeln!(w, r#"      <ssc:Annotation type="{ANNOTATION_TYPE}">"#);
    let _ = writeln!(w, r#"        <h:Experiment xmlns:h="{ANNOTATION_NS}" stepSize="{}" recordEvery="{}"/>"#, double(h), exp.record_every);
    let _ = writeln!(w, "      </ssc:Annotation>");
    let _ = writeln!(w, "    </ssd:Annotations>");
    let _ = writeln!(w, "  </ssd:DefaultExperiment>");
    let _ = writeln!(w, "</ssd:SystemStructureDescription>");

    let mut entries = vec![("SystemStructure.ssd".to_string(), ssd.into_bytes())];
    for (name, path) in &resources {
        let bytes = std::fs::read(path).map_err(|source| SspError::Io { path: path.clone(), source })?;
        entries.push((name.clone(), bytes));
    }
    entries.extend(ssv_files);
    Ok(entries)
}

/// The system's OpenModelica annotation: a weakly coupled system stepped by OMSimulator's
/// fixed-step master at `h` (the tolerances are OMSimulator's defaults; the master ignores
/// them for co-simulation FMUs).
fn oms_system_annotation(h: f64) -> String {
    format!(
        r#"    <ssd:Annotations>
      <ssc:Annotation type="{OMS_ANNOTATION_TYPE}">
        <oms:Annotations>
          <oms:SimulationInformation>
            <oms:FixedStepMaster description="oms-ma" stepSize="{}" absoluteTolerance="0.0001" relativeTolerance="0.0001"/>
          </oms:SimulationInformation>
        </oms:Annotations>
      </ssc:Annotation>
    </ssd:Annotations>
"#,
        double(h)
    )
}

/// Writes `exp` as an SSP archive at `out` (atomically).
pub fn write_ssp(exp: &Experiment, fmus: &[Fmu], out: &Path) -> Result<(), SspError> {
    let entries = ssp_entries(exp, fmus)?;
    let zip_io = |e: zip::result::ZipError| std::io::Error::other(e.to_string());
    crate::fsutil::atomic_write(out, |file| -> std::io::Result<()> {
        let mut zip = zip::ZipWriter::new(file);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(0o644);
        zip.add_directory("resources/", opts.unix_permissions(0o755)).map_err(zip_io)?;
        for (name, bytes) in &entries {
            zip.start_file(name.as_str(), opts).map_err(zip_io)?;
            zip.write_all(bytes)?;
        }
        zip.finish().map_err(zip_io)?.sync_all()
    })
    .map_err(|e| match e {
        crate::fsutil::AtomicError::Io(source) | crate::fsutil::AtomicError::Inner(source) => {
            SspError::Io { path: out.to_path_buf(), source }
        }
    })
}

/// The experiments `ssp` writes by default: the paper's identification and disturbance runs.
pub const DEFAULT_EXPERIMENTS: [(&str, &str); 2] = [
    ("identify", include_str!("../experiments/identify.toml")),
    ("disturbance", include_str!("../experiments/disturbance.toml")),
];

/// `servo-harness ssp`: writes `<out>/<experiment>.ssp` for each experiment file given (the
/// default two when none), with `NAME=PATH` FMU overrides. Returns the paths written.
pub fn write_experiments(files: &[PathBuf], out: &Path, fmu_overrides: &[(String, PathBuf)]) -> Result<Vec<PathBuf>, SspError> {
    let mut exps = Vec::new();
    if files.is_empty() {
        let dir = crate::package::workspace_root().join("harness").join("experiments");
        for (name, text) in DEFAULT_EXPERIMENTS {
            exps.push(Experiment::parse(text, &dir.join(format!("{name}.toml")))?);
        }
    } else {
        for f in files {
            exps.push(Experiment::from_file(f)?);
        }
    }
    std::fs::create_dir_all(out).map_err(|source| SspError::Io { path: out.to_path_buf(), source })?;
    let mut cache = FmuCache::new();
    let mut written = Vec::new();
    for mut exp in exps {
        for (name, path) in fmu_overrides {
            if exp.fmus.iter().any(|f| f.name == *name) {
                exp.set_fmu_path(name, path.clone())?;
            }
        }
        let fmus = exp.load_fmus(&mut cache)?;
        let path = out.join(format!("{}.ssp", exp.name));
        write_ssp(&exp, &fmus, &path)?;
        written.push(path);
    }
    Ok(written)
}

// ---------------------------------------------------------------------------------------
// Reading

#[derive(Debug, Deserialize)]
struct SsdDoc {
    #[serde(rename = "@version")]
    version: String,
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@description", default)]
    description: Option<String>,
    #[serde(rename = "System")]
    system: SsdSystem,
    #[serde(rename = "DefaultExperiment", default)]
    default_experiment: Option<SsdDefaultExperiment>,
}

#[derive(Debug, Deserialize)]
struct SsdSystem {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "Connectors", default)]
    connectors: Option<SsdConnectors>,
    #[serde(rename = "ParameterBindings", default)]
    parameter_bindings: Option<SsdParameterBindings>,
    #[serde(rename = "Elements", default)]
    elements: Option<SsdElements>,
    #[serde(rename = "Connections", default)]
    connections: Option<SsdConnections>,
    #[serde(rename = "Annotations", default)]
    annotations: Option<SsdAnnotations>,
}

#[derive(Debug, Deserialize)]
struct SsdElements {
    #[serde(rename = "$value", default)]
    items: Vec<SsdElement>,
}

#[derive(Debug, Deserialize)]
enum SsdElement {
    Component(SsdComponent),
    System(serde::de::IgnoredAny),
    SignalDictionaryReference(serde::de::IgnoredAny),
}

#[derive(Debug, Deserialize)]
struct SsdComponent {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@source")]
    source: String,
    #[serde(rename = "@type", default)]
    kind: Option<String>,
    #[serde(rename = "@implementation", default)]
    implementation: Option<String>,
    #[serde(rename = "Connectors", default)]
    connectors: Option<SsdConnectors>,
    #[serde(rename = "ParameterBindings", default)]
    parameter_bindings: Option<SsdParameterBindings>,
}

#[derive(Debug, Deserialize)]
struct SsdConnectors {
    #[serde(rename = "Connector", default)]
    connector: Vec<SsdConnector>,
}

#[derive(Debug, Deserialize)]
struct SsdConnector {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@kind")]
    kind: String,
}

#[derive(Debug, Deserialize)]
struct SsdParameterBindings {
    #[serde(rename = "ParameterBinding", default)]
    binding: Vec<SsdParameterBinding>,
}

#[derive(Debug, Deserialize)]
struct SsdParameterBinding {
    #[serde(rename = "@source", default)]
    source: Option<String>,
    #[serde(rename = "@type", default)]
    kind: Option<String>,
    #[serde(rename = "@prefix", default)]
    prefix: Option<String>,
    #[serde(rename = "@sourceBase", default)]
    source_base: Option<String>,
    #[serde(rename = "ParameterValues", default)]
    values: Option<SsdParameterValues>,
    #[serde(rename = "ParameterMapping", default)]
    mapping: Option<serde::de::IgnoredAny>,
}

#[derive(Debug, Deserialize)]
struct SsdParameterValues {
    #[serde(rename = "ParameterSet", default)]
    set: Option<SsvParameterSet>,
}

#[derive(Debug, Deserialize)]
struct SsvParameterSet {
    #[serde(rename = "@version", default)]
    version: Option<String>,
    #[serde(rename = "Parameters", default)]
    parameters: Option<SsvParameters>,
}

#[derive(Debug, Deserialize)]
struct SsvParameters {
    #[serde(rename = "Parameter", default)]
    parameter: Vec<SsvParameter>,
}

#[derive(Debug, Deserialize)]
struct SsvParameter {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "Real", default)]
    real: Option<SsvScalar>,
    #[serde(rename = "Integer", default)]
    integer: Option<SsvScalar>,
    #[serde(rename = "Boolean", default)]
    boolean: Option<SsvScalar>,
    #[serde(rename = "String", default)]
    string: Option<SsvScalar>,
    #[serde(rename = "Enumeration", default)]
    enumeration: Option<serde::de::IgnoredAny>,
    #[serde(rename = "Binary", default)]
    binary: Option<serde::de::IgnoredAny>,
}

#[derive(Debug, Deserialize)]
struct SsvScalar {
    #[serde(rename = "@value")]
    value: String,
}

#[derive(Debug, Deserialize)]
struct SsdConnections {
    #[serde(rename = "Connection", default)]
    connection: Vec<SsdConnection>,
}

#[derive(Debug, Deserialize)]
struct SsdConnection {
    #[serde(rename = "@startElement", default)]
    start_element: Option<String>,
    #[serde(rename = "@startConnector")]
    start_connector: String,
    #[serde(rename = "@endElement", default)]
    end_element: Option<String>,
    #[serde(rename = "@endConnector")]
    end_connector: String,
    #[serde(rename = "LinearTransformation", default)]
    linear: Option<serde::de::IgnoredAny>,
    #[serde(rename = "BooleanMappingTransformation", default)]
    boolean_mapping: Option<serde::de::IgnoredAny>,
    #[serde(rename = "IntegerMappingTransformation", default)]
    integer_mapping: Option<serde::de::IgnoredAny>,
    #[serde(rename = "EnumerationMappingTransformation", default)]
    enumeration_mapping: Option<serde::de::IgnoredAny>,
}

#[derive(Debug, Deserialize)]
struct SsdDefaultExperiment {
    #[serde(rename = "@startTime", default)]
    start_time: Option<f64>,
    #[serde(rename = "@stopTime", default)]
    stop_time: Option<f64>,
    #[serde(rename = "Annotations", default)]
    annotations: Option<SsdAnnotations>,
}

#[derive(Debug, Deserialize)]
struct SsdAnnotations {
    #[serde(rename = "Annotation", default)]
    annotation: Vec<SsdAnnotation>,
}

#[derive(Debug, Deserialize)]
struct SsdAnnotation {
    #[serde(rename = "@type")]
    kind: String,
    #[serde(rename = "Experiment", default)]
    experiment: Option<HarnessAnnotation>,
    /// OMSimulator 2.1 and later wrap its content in `oms:Annotations`; earlier versions did not.
    #[serde(rename = "Annotations", default)]
    oms: Option<OmsAnnotations>,
    #[serde(rename = "SimulationInformation", default)]
    simulation_information: Option<OmsSimulationInformation>,
}

#[derive(Debug, Deserialize)]
struct OmsAnnotations {
    #[serde(rename = "SimulationInformation", default)]
    simulation_information: Option<OmsSimulationInformation>,
}

#[derive(Debug, Deserialize)]
struct OmsSimulationInformation {
    #[serde(rename = "FixedStepMaster", default)]
    fixed_step_master: Option<OmsFixedStepMaster>,
}

#[derive(Debug, Deserialize)]
struct OmsFixedStepMaster {
    #[serde(rename = "@stepSize", default)]
    step_size: Option<f64>,
}

impl SsdAnnotations {
    /// The step of an OpenModelica fixed-step master among these annotations.
    fn oms_fixed_step(&self) -> Option<f64> {
        self.annotation.iter().filter(|a| a.kind == OMS_ANNOTATION_TYPE).find_map(|a| {
            let info = a.oms.as_ref().and_then(|o| o.simulation_information.as_ref()).or(a.simulation_information.as_ref());
            info.and_then(|i| i.fixed_step_master.as_ref()).and_then(|m| m.step_size)
        })
    }
}

#[derive(Debug, Deserialize)]
struct HarnessAnnotation {
    #[serde(rename = "@stepSize", default)]
    step_size: Option<f64>,
    #[serde(rename = "@recordEvery", default)]
    record_every: Option<u64>,
}

/// A parsed parameter set: `(name, value)` in file order.
fn parameter_set(file: &Path, where_: &str, set: &SsvParameterSet) -> Result<Vec<(String, SsvValue)>, SspError> {
    if let Some(v) = &set.version
        && v != "1.0"
    {
        return Err(invalid(file, format!("{where_}: parameter set version {v:?}, only 1.0 is supported")));
    }
    let mut out = Vec::new();
    for p in set.parameters.iter().flat_map(|p| &p.parameter) {
        let bad = |what: &str| invalid(file, format!("{where_}: parameter {:?}: {what}", p.name));
        let value = match (&p.real, &p.integer, &p.boolean, &p.string) {
            (Some(r), None, None, None) => {
                let t = r.value.trim();
                let x = match t {
                    "INF" => f64::INFINITY,
                    "-INF" => f64::NEG_INFINITY,
                    "NaN" => f64::NAN,
                    _ => t.parse::<f64>().map_err(|_| bad(&format!("{:?} is not a Real", r.value)))?,
                };
                SsvValue::Real(x)
            }
            (None, Some(i), None, None) => {
                SsvValue::Integer(i.value.trim().parse::<i32>().map_err(|_| bad(&format!("{:?} is not an Integer", i.value)))?)
            }
            (None, None, Some(b), None) => SsvValue::Boolean(match b.value.trim() {
                "true" | "1" => true,
                "false" | "0" => false,
                other => return Err(bad(&format!("{other:?} is not a Boolean"))),
            }),
            (None, None, None, Some(s)) => SsvValue::String(s.value.clone()),
            _ if p.enumeration.is_some() || p.binary.is_some() => return Err(bad("Enumeration and Binary values are not supported")),
            _ => return Err(bad("needs exactly one of Real, Integer, Boolean, String")),
        };
        out.push((p.name.clone(), value));
    }
    Ok(out)
}

/// An experiment read from an SSP archive; the FMUs live in `dir` as long as this does.
pub struct SspExperiment {
    pub experiment: Experiment,
    pub dir: tempfile::TempDir,
    /// Whether the archive carries a step size (the harness's annotation or an OpenModelica
    /// fixed-step master); else it must be given.
    pub has_step: bool,
}

/// Reads an `.ssp` archive into an [`Experiment`]: its FMUs (extracted safely), connections,
/// parameter values and default experiment. `step` overrides or supplies the step size.
pub fn read_ssp(path: &Path, step: Option<f64>) -> Result<SspExperiment, SspError> {
    let ex = crate::import::archive::extract_with_main(path, None, &Limits::default(), "SystemStructure.ssd").map_err(|e| match e {
        crate::import::ImportError::MissingModelDescription { .. } => invalid(path, "no SystemStructure.ssd at the root of the archive"),
        e => SspError::Import(e),
    })?;
    let text = std::str::from_utf8(&ex.model_description).map_err(|_| invalid(path, "SystemStructure.ssd is not UTF-8"))?;
    let ssd_file = path.join("SystemStructure.ssd");
    let doc: SsdDoc = quick_xml::de::from_str(text).map_err(|e| invalid(&ssd_file, format!("not a system structure description: {e}")))?;
    let root_name = text.trim_start_matches('\u{feff}');
    let root_ok = {
        // The root element (after the declaration and comments) must be SystemStructureDescription.
        let mut reader = quick_xml::Reader::from_str(root_name);
        loop {
            match reader.read_event() {
                Ok(quick_xml::events::Event::Start(e)) | Ok(quick_xml::events::Event::Empty(e)) => {
                    break e.local_name().as_ref() == b"SystemStructureDescription";
                }
                Ok(quick_xml::events::Event::Eof) | Err(_) => break false,
                _ => {}
            }
        }
    };
    if !root_ok {
        return Err(invalid(&ssd_file, "the root element is not SystemStructureDescription"));
    }
    if doc.version != "1.0" {
        return Err(invalid(&ssd_file, format!("SSP version {:?}; only 1.0 is supported", doc.version)));
    }
    let sys = &doc.system;
    if sys.connectors.as_ref().is_some_and(|c| !c.connector.is_empty()) {
        return Err(invalid(&ssd_file, format!("system {:?}: connectors of the system itself are not supported (only components at the top level)", sys.name)));
    }
    let files: std::collections::HashSet<&str> = ex.files.iter().map(String::as_str).collect();
    let inside = |what: &str, source: &str| -> Result<PathBuf, SspError> {
        let rel = crate::import::archive::check_entry_name(source)
            .map_err(|reason| invalid(&ssd_file, format!("{what}: source {source:?} refused: {reason}")))?;
        if !files.contains(rel.as_str()) {
            return Err(invalid(&ssd_file, format!("{what}: source {source:?} is not a file in the archive")));
        }
        Ok(ex.dir.path().join(rel))
    };
    let read_bindings = |what: &str, b: &SsdParameterBindings| -> Result<Vec<(String, SsvValue)>, SspError> {
        let mut out = Vec::new();
        for pb in &b.binding {
            if pb.kind.as_deref().is_some_and(|t| t != "application/x-ssp-parameter-set") {
                return Err(invalid(&ssd_file, format!("{what}: parameter binding of type {:?} is not supported", pb.kind)));
            }
            if pb.prefix.as_deref().is_some_and(|p| !p.is_empty()) {
                return Err(invalid(&ssd_file, format!("{what}: parameter binding prefixes are not supported")));
            }
            if pb.mapping.is_some() {
                return Err(invalid(&ssd_file, format!("{what}: parameter mappings are not supported")));
            }
            if pb.source_base.as_deref().is_some_and(|s| s != "SSD") {
                return Err(invalid(&ssd_file, format!("{what}: sourceBase {:?} is not supported", pb.source_base)));
            }
            match (&pb.source, &pb.values) {
                (Some(src), None) => {
                    let p = inside(what, src)?;
                    let bytes = std::fs::read(&p).map_err(|source| SspError::Io { path: p.clone(), source })?;
                    let t = String::from_utf8(bytes).map_err(|_| invalid(&ssd_file, format!("{what}: {src} is not UTF-8")))?;
                    let set: SsvParameterSet = quick_xml::de::from_str(&t)
                        .map_err(|e| invalid(&path.join(src), format!("not a parameter set: {e}")))?;
                    out.extend(parameter_set(&path.join(src), what, &set)?);
                }
                (None, Some(v)) => {
                    let set = v.set.as_ref().ok_or_else(|| invalid(&ssd_file, format!("{what}: ParameterValues without a ParameterSet")))?;
                    out.extend(parameter_set(&ssd_file, what, set)?);
                }
                (Some(_), Some(_)) => return Err(invalid(&ssd_file, format!("{what}: a parameter binding has both a source and inline values"))),
                (None, None) => {}
            }
        }
        Ok(out)
    };
    // System-level bindings name `component.variable`.
    let mut system_params: Vec<(String, SsvValue)> = match &sys.parameter_bindings {
        Some(b) => read_bindings(&format!("system {:?}", sys.name), b)?,
        None => Vec::new(),
    };

    let mut fmus = Vec::new();
    let mut record = Vec::new();
    let mut names: HashMap<String, ()> = HashMap::new();
    for item in sys.elements.iter().flat_map(|e| &e.items) {
        let c = match item {
            SsdElement::Component(c) => c,
            SsdElement::System(_) => return Err(invalid(&ssd_file, "nested systems are not supported")),
            SsdElement::SignalDictionaryReference(_) => return Err(invalid(&ssd_file, "signal dictionaries are not supported")),
        };
        let what = format!("component {:?}", c.name);
        if c.name.is_empty() || c.name.contains('.') {
            return Err(invalid(&ssd_file, format!("{what}: a name must be non-empty and contain no '.'")));
        }
        if names.insert(c.name.clone(), ()).is_some() {
            return Err(invalid(&ssd_file, format!("{what} appears twice")));
        }
        if c.kind.as_deref().is_some_and(|t| t != "application/x-fmu-sharedlibrary") {
            return Err(invalid(&ssd_file, format!("{what}: type {:?} is not an FMU", c.kind)));
        }
        if c.implementation.as_deref().is_some_and(|i| i == "ModelExchange") {
            return Err(invalid(&ssd_file, format!("{what}: ModelExchange is not supported (co-simulation only)")));
        }
        let fmu_path = inside(&what, &c.source)?;
        let mut starts: Vec<(String, toml::Value, Option<usize>)> = Vec::new();
        let mut put = |name: &str, v: &SsvValue| {
            starts.retain(|s| s.0 != name);
            starts.push((name.to_string(), v.to_toml(), None));
        };
        // Component bindings, then system bindings for this component (the outer one wins).
        if let Some(b) = &c.parameter_bindings {
            for (n, v) in read_bindings(&what, b)? {
                put(&n, &v);
            }
        }
        let prefix = format!("{}.", c.name);
        system_params.retain(|(n, v)| match n.strip_prefix(&prefix) {
            Some(var) => {
                put(var, v);
                false
            }
            None => true,
        });
        for k in c.connectors.iter().flat_map(|k| &k.connector) {
            if k.kind == "output" {
                record.push((format!("{}.{}", c.name, k.name), None));
            }
        }
        fmus.push(FmuEntry { name: c.name.clone(), path: fmu_path, starts, line: None });
    }
    if let Some((n, _)) = system_params.first() {
        return Err(invalid(&ssd_file, format!("system parameter {n:?} names no component")));
    }
    if fmus.is_empty() {
        return Err(invalid(&ssd_file, "the system has no components"));
    }
    if record.is_empty() {
        record = fmus.iter().map(|f| (format!("{}.*", f.name), None)).collect();
    }
    let mut connections = Vec::new();
    for c in sys.connections.iter().flat_map(|c| &c.connection) {
        let label = format!(
            "{}.{} -> {}.{}",
            c.start_element.as_deref().unwrap_or(""),
            c.start_connector,
            c.end_element.as_deref().unwrap_or(""),
            c.end_connector
        );
        let (Some(a), Some(b)) = (&c.start_element, &c.end_element) else {
            return Err(invalid(&ssd_file, format!("connection {label}: connections to the system's own connectors are not supported")));
        };
        if c.linear.is_some() || c.boolean_mapping.is_some() || c.integer_mapping.is_some() || c.enumeration_mapping.is_some() {
            return Err(invalid(&ssd_file, format!("connection {label}: transformations are not supported")));
        }
        connections.push((format!("{a}.{}", c.start_connector), format!("{b}.{}", c.end_connector), None));
    }
    let de = doc.default_experiment.as_ref();
    let annotation = de
        .and_then(|d| d.annotations.as_ref())
        .and_then(|a| a.annotation.iter().find(|a| a.kind == ANNOTATION_TYPE))
        .and_then(|a| a.experiment.as_ref());
    let start = de.and_then(|d| d.start_time).unwrap_or(0.0);
    let stop = de
        .and_then(|d| d.stop_time)
        .ok_or_else(|| invalid(&ssd_file, "no DefaultExperiment stopTime"))?;
    let archive_step = annotation.and_then(|a| a.step_size).or_else(|| sys.annotations.as_ref().and_then(SsdAnnotations::oms_fixed_step));
    let has_step = archive_step.is_some();
    let h = step.or(archive_step).ok_or_else(|| {
        invalid(
            &ssd_file,
            format!("no step size: neither a {ANNOTATION_TYPE} annotation, nor a fixed-step master in a {OMS_ANNOTATION_TYPE} annotation of the system, nor --step"),
        )
    })?;
    if !(start.is_finite() && stop.is_finite() && stop > start) {
        return Err(invalid(&ssd_file, format!("DefaultExperiment: stop ({stop}) must be after start ({start})")));
    }
    if !(h.is_finite() && h > 0.0) {
        return Err(invalid(&ssd_file, format!("step size {h}: must be positive and finite")));
    }
    let experiment = Experiment {
        file: path.to_path_buf(),
        name: if doc.name.is_empty() { sys.name.clone() } else { doc.name.clone() },
        description: doc.description.clone(),
        start,
        stop,
        step: StepPlan::Fixed(h),
        tolerance: None,
        record_every: annotation.and_then(|a| a.record_every).unwrap_or(1).max(1),
        step_time_limit: None,
        fmus,
        connections,
        record,
    };
    Ok(SspExperiment { experiment, dir: ex.dir, has_step })
}

/// Whether `path` looks like an SSP archive (by its extension).
pub fn is_ssp(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("ssp"))
}
