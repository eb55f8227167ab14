//! The Model Exchange test FMUs: small models in C (`me/*.c`, each compiled with the FMI 2.0
//! and 3.0 plumbing `me/fmi_me.c`), their model descriptions written here from one table per
//! model, as FMI 2.0 and FMI 3.0 archives with a `ModelExchange` element only (the binaries
//! export no co-simulation function). Every variable is a Real/Float64.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// One variable of a test model.
#[derive(Debug, Clone, Copy)]
pub struct Var {
    pub name: &'static str,
    pub vr: u32,
    /// `parameter`, `input`, `output` or `local`.
    pub causality: &'static str,
    /// `fixed`, `continuous` or `discrete`.
    pub variability: &'static str,
    pub start: Option<f64>,
    /// For a derivative: the value reference of its state.
    pub derivative_of: Option<u32>,
}

const fn param(name: &'static str, vr: u32, start: f64) -> Var {
    Var { name, vr, causality: "parameter", variability: "fixed", start: Some(start), derivative_of: None }
}
const fn state(name: &'static str, vr: u32, start: f64) -> Var {
    Var { name, vr, causality: "output", variability: "continuous", start: Some(start), derivative_of: None }
}
const fn der(name: &'static str, vr: u32, of: u32) -> Var {
    Var { name, vr, causality: "local", variability: "continuous", start: None, derivative_of: Some(of) }
}
const fn discrete(name: &'static str, vr: u32, causality: &'static str) -> Var {
    Var { name, vr, causality, variability: "discrete", start: None, derivative_of: None }
}
const fn indicator(name: &'static str, vr: u32) -> Var {
    Var { name, vr, causality: "local", variability: "continuous", start: None, derivative_of: None }
}

/// A test model: its C file, variables, event indicators and default experiment.
#[derive(Debug, Clone, Copy)]
pub struct MeModel {
    pub name: &'static str,
    pub source: &'static str,
    pub vars: &'static [Var],
    /// The value references of the event indicators (FMI 3.0 declares them as variables).
    pub indicators: &'static [u32],
    pub stop: f64,
    pub tolerance: f64,
}

impl MeModel {
    pub fn guid(&self) -> String {
        format!("{{test-fmus-{}}}", self.name)
    }
}

pub const BOUNCING_BALL: MeModel = MeModel {
    name: "BouncingBall",
    source: "bouncing_ball.c",
    vars: &[
        state("h", 0, 1.0),
        der("der(h)", 1, 0),
        state("v", 2, 0.0),
        der("der(v)", 3, 2),
        param("g", 4, 9.81),
        param("e", 5, 0.7),
        param("v_min", 6, 0.1),
        indicator("z", 7),
        discrete("bounces", 8, "output"),
    ],
    indicators: &[7],
    stop: 3.0,
    tolerance: 1e-6,
};

pub const DAHLQUIST: MeModel = MeModel {
    name: "Dahlquist",
    source: "dahlquist.c",
    vars: &[
        state("x", 0, 1.0),
        der("der(x)", 1, 0),
        param("k", 2, 1.0),
        Var { name: "u", vr: 3, causality: "input", variability: "continuous", start: Some(0.0), derivative_of: None },
    ],
    indicators: &[],
    stop: 10.0,
    tolerance: 1e-6,
};

pub const STAIR: MeModel = MeModel {
    name: "Stair",
    source: "stair.c",
    vars: &[state("x", 0, 0.0), der("der(x)", 1, 0), discrete("y", 2, "output"), param("T", 3, 0.5)],
    indicators: &[],
    stop: 3.0,
    tolerance: 1e-6,
};

pub const STEP_EVENT: MeModel = MeModel {
    name: "StepEvent",
    source: "step_event.c",
    vars: &[state("x", 0, 0.0), der("der(x)", 1, 0), discrete("level", 2, "output"), param("spacing", 3, 0.3), discrete("y", 4, "output")],
    indicators: &[],
    stop: 2.0,
    tolerance: 1e-6,
};

pub const VAN_DER_POL: MeModel = MeModel {
    name: "VanDerPol",
    source: "van_der_pol.c",
    vars: &[state("x0", 0, 2.0), der("der(x0)", 1, 0), state("x1", 2, 0.0), der("der(x1)", 3, 2), param("mu", 4, 1.0)],
    indicators: &[],
    stop: 20.0,
    tolerance: 1e-6,
};

pub const FAULTY: MeModel = MeModel {
    name: "Faulty",
    source: "faulty.c",
    vars: &[state("x", 0, 1.0), der("der(x)", 1, 0), param("mode", 2, 0.0), param("t_fail", 3, 0.5), indicator("z", 4)],
    indicators: &[4],
    stop: 2.0,
    tolerance: 1e-6,
};

/// No continuous state: `y` counts the time events at `T`, `2 T`, ... (its state-vector
/// functions answer an error to any call).
pub const TICKER: MeModel = MeModel {
    name: "Ticker",
    source: "ticker.c",
    vars: &[discrete("y", 0, "output"), param("T", 1, 0.5)],
    indicators: &[],
    stop: 3.0,
    tolerance: 1e-6,
};

/// Every Model Exchange test model.
pub const MODELS: [MeModel; 7] = [BOUNCING_BALL, DAHLQUIST, STAIR, STEP_EVENT, VAN_DER_POL, FAULTY, TICKER];

/// The value reference of FMI 3.0's independent variable `time` (model.h's `VR_TIME`).
const VR_TIME: u32 = 15;

fn attr_start(v: &Var) -> String {
    v.start.map(|s| format!(" start=\"{s:?}\"")).unwrap_or_default()
}

/// `initial` of a variable, for FMI 2.0 and 3.0 alike: states and parameters exact,
/// derivatives and indicators calculated, discrete outputs calculated.
fn initial(v: &Var) -> &'static str {
    match (v.causality, v.start) {
        ("parameter" | "input", _) => "",
        (_, Some(_)) => " initial=\"exact\"",
        _ => " initial=\"calculated\"",
    }
}

/// The FMI 2.0 model description.
pub fn xml2(m: &MeModel) -> String {
    let index = |vr: u32| m.vars.iter().position(|v| v.vr == vr).expect("declared") + 1;
    let mut vars = String::new();
    for v in m.vars {
        let der = v.derivative_of.map(|s| format!(" derivative=\"{}\"", index(s))).unwrap_or_default();
        let _ = writeln!(
            vars,
            "    <ScalarVariable name=\"{}\" valueReference=\"{}\" causality=\"{}\" variability=\"{}\"{}><Real{}{der}/></ScalarVariable>",
            v.name,
            v.vr,
            v.causality,
            v.variability,
            initial(v),
            attr_start(v)
        );
    }
    let list = |f: &dyn Fn(&Var) -> bool, deps: &str| -> String {
        m.vars.iter().filter(|v| f(v)).map(|v| format!("      <Unknown index=\"{}\"{deps}/>\n", index(v.vr))).collect()
    };
    // Every output is a state or a discrete variable: none depends directly on an input.
    let outputs = list(&|v| v.causality == "output", " dependencies=\"\"");
    let derivatives = list(&|v| v.derivative_of.is_some(), "");
    let initial_unknowns = list(&|v| v.derivative_of.is_some() || (v.causality == "output" && v.start.is_none()), "");
    // The schema wants at least one Unknown in each list that is there: an empty one is left out.
    let section = |name: &str, unknowns: String| {
        if unknowns.is_empty() { String::new() } else { format!("    <{name}>\n{unknowns}    </{name}>\n") }
    };
    let structure = [("Outputs", outputs), ("Derivatives", derivatives), ("InitialUnknowns", initial_unknowns)]
        .into_iter()
        .map(|(name, unknowns)| section(name, unknowns))
        .collect::<String>();
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{guid}" generationTool="test-fmus" numberOfEventIndicators="{nz}">
  <ModelExchange modelIdentifier="{name}"/>
  <DefaultExperiment startTime="0" stopTime="{stop:?}" tolerance="{tol:?}"/>
  <ModelVariables>
{vars}  </ModelVariables>
  <ModelStructure>
{structure}  </ModelStructure>
</fmiModelDescription>
"#,
        name = m.name,
        guid = m.guid(),
        nz = m.indicators.len(),
        stop = m.stop,
        tol = m.tolerance,
    )
}

/// The FMI 3.0 model description.
pub fn xml3(m: &MeModel) -> String {
    let mut vars =
        format!("    <Float64 name=\"time\" valueReference=\"{VR_TIME}\" causality=\"independent\" variability=\"continuous\"/>\n");
    for v in m.vars {
        let der = v.derivative_of.map(|s| format!(" derivative=\"{s}\"")).unwrap_or_default();
        let _ = writeln!(
            vars,
            "    <Float64 name=\"{}\" valueReference=\"{}\" causality=\"{}\" variability=\"{}\"{}{}{der}/>",
            v.name,
            v.vr,
            v.causality,
            v.variability,
            initial(v),
            attr_start(v)
        );
    }
    let mut structure = String::new();
    for v in m.vars.iter().filter(|v| v.causality == "output") {
        let _ = writeln!(structure, "    <Output valueReference=\"{}\" dependencies=\"\"/>", v.vr);
    }
    for v in m.vars.iter().filter(|v| v.derivative_of.is_some()) {
        let _ = writeln!(structure, "    <ContinuousStateDerivative valueReference=\"{}\"/>", v.vr);
    }
    for v in m.vars.iter().filter(|v| v.derivative_of.is_some() || (v.causality == "output" && v.start.is_none())) {
        let _ = writeln!(structure, "    <InitialUnknown valueReference=\"{}\"/>", v.vr);
    }
    for vr in m.indicators {
        let _ = writeln!(structure, "    <EventIndicator valueReference=\"{vr}\"/>");
    }
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="{name}" instantiationToken="{guid}" generationTool="test-fmus">
  <ModelExchange modelIdentifier="{name}"/>
  <DefaultExperiment startTime="0" stopTime="{stop:?}" tolerance="{tol:?}"/>
  <ModelVariables>
{vars}  </ModelVariables>
  <ModelStructure>
{structure}  </ModelStructure>
</fmiModelDescription>
"#,
        name = m.name,
        guid = m.guid(),
        stop = m.stop,
        tol = m.tolerance,
    )
}

fn me_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("me")
}

/// Compiles a model with the plumbing into `<dir>/<name>.so`.
pub fn compile_me(dir: &Path, m: &MeModel) -> PathBuf {
    compile_me_with(dir, m, &[])
}

/// As [`compile_me`], with extra compiler flags (`-DOMIT_CS3`: no FMI 3.0 co-simulation
/// functions).
pub fn compile_me_with(dir: &Path, m: &MeModel, flags: &[&str]) -> PathBuf {
    let out = dir.join(format!("{}.so", m.name));
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let status = Command::new(&cc)
        .args(["-shared", "-fPIC", "-O1", "-fvisibility=hidden", "-o"])
        .arg(&out)
        .arg(me_dir().join("fmi_me.c"))
        .arg(me_dir().join(m.source))
        .args(flags)
        .arg("-lm")
        .status()
        .unwrap_or_else(|e| panic!("cannot run the C compiler {cc}: {e}"));
    assert!(status.success(), "compiling the test FMU {} failed", m.name);
    out
}

/// The model's binary, compiled once per test process.
fn me_so(m: &MeModel) -> PathBuf {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let dir = DIR.get_or_init(|| tempfile::tempdir().expect("tempdir"));
    let _guard = LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let so = dir.path().join(format!("{}.so", m.name));
    if so.is_file() { so } else { compile_me(dir.path(), m) }
}

/// Writes the model's FMI 2.0 (`fmi3 == false`) or FMI 3.0 Model Exchange archive at `path`.
pub fn me_fmu(path: &Path, m: &MeModel, fmi3: bool) {
    me_fmu_with(path, m, fmi3, &me_so(m), &xml2(m), &xml3(m));
}

/// A Model Exchange archive from the given binary and descriptions (the FMI 2.0 one used
/// unless `fmi3`).
pub fn me_fmu_with(path: &Path, m: &MeModel, fmi3: bool, so: &Path, xml2: &str, xml3: &str) {
    let lib = std::fs::read(so).unwrap();
    let (xml, binary) =
        if fmi3 { (xml3, format!("binaries/x86_64-linux/{}.so", m.name)) } else { (xml2, format!("binaries/linux64/{}.so", m.name)) };
    crate::write_zip(path, &[("modelDescription.xml", xml.as_bytes()), (binary.as_str(), &lib)]);
}
