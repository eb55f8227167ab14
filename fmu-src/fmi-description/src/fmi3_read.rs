//! Reading an FMI 3.0 `modelDescription.xml` (the other direction of [`crate::fmi3`]).
//!
//! The document goes through the same two passes as an FMI 2.0 one: the position-aware
//! scan of `locate` (syntax, required attributes, attribute values, element structure; every
//! error with its line and element), then serde types of the FMI 3.0 elements. It is then
//! checked (`check`: names, value references, dimensions, ModelStructure references) and
//! *normalized* into the FMI 2.0 structures the importer and the master use: `Float64`
//! becomes `Real`, `Int32` `Integer`, `Boolean`, `String` and `Enumeration` stay, the
//! instantiation token is kept as the `guid`, and the `ModelStructure`'s value references
//! become 1-based indices. What FMI 2.0 cannot say is kept beside it: every variable's
//! [`Fmi3Declaration`] (its FMI 3.0 type name and dimensions) and the description's
//! [`Fmi3Details`] (the FMI 3.0 capability flags). A variable of a type FMI 2.0 has no
//! equivalent of (`Float32`, `Int8` .. `UInt64`, `Binary`, `Clock`), or an array, is listed
//! with no FMI 2.0 type child; [`ScalarVariable::not_scalar_fmi2`] says why.
//!
//! The checks that do not depend on the version (start values where required, min/max,
//! units, display units, every output listed) are the FMI 2.0 reader's, run on the
//! normalized description.

use std::collections::{HashMap, HashSet};

use serde::Deserialize;

use crate::locate::{self, Check, Dialect, Rules};
use crate::model::*;
use crate::validate::{SchemaError, check_start_and_range};

// ---- the position-aware pass: FMI 3.0's rules ----

const TYPES: [&str; 15] = [
    "Float32",
    "Float64",
    "Int8",
    "UInt8",
    "Int16",
    "UInt16",
    "Int32",
    "UInt32",
    "Int64",
    "UInt64",
    "Boolean",
    "String",
    "Binary",
    "Enumeration",
    "Clock",
];

const STRUCTURE: [&str; 5] = ["Output", "ContinuousStateDerivative", "ClockedState", "InitialUnknown", "EventIndicator"];

macro_rules! integer_lists {
    ($($name:ident: $ty:ty, $what:literal;)*) => {
        $(fn $name(v: &str) -> Result<(), &'static str> {
            v.split_whitespace().try_for_each(|t| t.parse::<$ty>().map(drop).map_err(|_| concat!("not a list of ", $what)))
        })*
    };
}

integer_lists! {
    int8s: i8, "8-bit integers";
    uint8s: u8, "unsigned 8-bit integers";
    int16s: i16, "16-bit integers";
    uint16s: u16, "unsigned 16-bit integers";
    int32s: i32, "32-bit integers";
    uint32s: u32, "unsigned 32-bit integers";
    int64s: i64, "64-bit integers";
    uint64s: u64, "unsigned 64-bit integers";
}

fn reals(v: &str) -> Result<(), &'static str> {
    v.split_whitespace().try_for_each(|t| t.parse::<f64>().map(drop).map_err(|_| "not a list of numbers"))
}
fn booleans(v: &str) -> Result<(), &'static str> {
    v.split_whitespace().try_for_each(|t| locate::boolean(t).map_err(|_| "not a list of booleans (true, false, 1 or 0)"))
}
fn causality(v: &str) -> Result<(), &'static str> {
    match v {
        "parameter" | "calculatedParameter" | "structuralParameter" | "input" | "output" | "local" | "independent" => Ok(()),
        _ => Err("not one of parameter, calculatedParameter, structuralParameter, input, output, local, independent"),
    }
}
fn variability(v: &str) -> Result<(), &'static str> {
    match v {
        "constant" | "fixed" | "tunable" | "discrete" | "continuous" => Ok(()),
        _ => Err("not one of constant, fixed, tunable, discrete, continuous"),
    }
}
fn value_references(v: &str) -> Result<(), &'static str> {
    v.split_whitespace().try_for_each(|t| t.parse::<u32>().map(drop).map_err(|_| "not a list of value references"))
}

/// The attribute checks of a variable element, by its type.
fn variable_rules(element: &str) -> Rules {
    macro_rules! typed {
        ($list:ident) => {{
            const R: &[(&str, Check)] = &[
                ("valueReference", locate::unsigned),
                ("causality", causality),
                ("variability", variability),
                ("initial", locate::initial),
                ("start", $list),
                ("min", $list),
                ("max", $list),
            ];
            R
        }};
    }
    const FLOAT: &[(&str, Check)] = &[
        ("valueReference", locate::unsigned),
        ("causality", causality),
        ("variability", variability),
        ("initial", locate::initial),
        ("start", reals),
        ("min", reals),
        ("max", reals),
        ("nominal", reals),
        ("derivative", locate::unsigned),
    ];
    const OTHER: &[(&str, Check)] =
        &[("valueReference", locate::unsigned), ("causality", causality), ("variability", variability), ("initial", locate::initial)];
    const NAME_VR: &[&str] = &["name", "valueReference"];
    const ENUMERATION: &[&str] = &["name", "valueReference", "declaredType"];
    match element {
        "Float32" | "Float64" => (NAME_VR, FLOAT),
        "Int8" => (NAME_VR, typed!(int8s)),
        "UInt8" => (NAME_VR, typed!(uint8s)),
        "Int16" => (NAME_VR, typed!(int16s)),
        "UInt16" => (NAME_VR, typed!(uint16s)),
        "Int32" => (NAME_VR, typed!(int32s)),
        "UInt32" => (NAME_VR, typed!(uint32s)),
        "Int64" => (NAME_VR, typed!(int64s)),
        "UInt64" => (NAME_VR, typed!(uint64s)),
        "Enumeration" => (ENUMERATION, typed!(int64s)),
        "Boolean" => {
            const R: &[(&str, Check)] = &[
                ("valueReference", locate::unsigned),
                ("causality", causality),
                ("variability", variability),
                ("initial", locate::initial),
                ("start", booleans),
            ];
            (NAME_VR, R)
        }
        _ => (NAME_VR, OTHER),
    }
}

fn rules(element: &str, parent: Option<&str>) -> Rules {
    const CS: &[(&str, Check)] = &[
        ("needsExecutionTool", locate::boolean),
        ("canBeInstantiatedOnlyOncePerProcess", locate::boolean),
        ("canGetAndSetFMUState", locate::boolean),
        ("canSerializeFMUState", locate::boolean),
        ("providesDirectionalDerivatives", locate::boolean),
        ("providesAdjointDerivatives", locate::boolean),
        ("providesPerElementDependencies", locate::boolean),
        ("maxOutputDerivativeOrder", locate::unsigned),
        ("providesIntermediateUpdate", locate::boolean),
        ("mightReturnEarlyFromDoStep", locate::boolean),
        ("canReturnEarlyAfterIntermediateUpdate", locate::boolean),
        ("fixedInternalStepSize", locate::real),
        ("hasEventMode", locate::boolean),
        ("providesEvaluateDiscreteStates", locate::boolean),
        ("canHandleVariableCommunicationStepSize", locate::boolean),
    ];
    const ME: &[(&str, Check)] = &[
        ("needsExecutionTool", locate::boolean),
        ("canBeInstantiatedOnlyOncePerProcess", locate::boolean),
        ("canGetAndSetFMUState", locate::boolean),
        ("canSerializeFMUState", locate::boolean),
        ("providesDirectionalDerivatives", locate::boolean),
        ("providesAdjointDerivatives", locate::boolean),
        ("providesPerElementDependencies", locate::boolean),
        ("needsCompletedIntegratorStep", locate::boolean),
        ("providesEvaluateDiscreteStates", locate::boolean),
    ];
    match (element, parent) {
        ("fmiModelDescription", None) => (&["fmiVersion", "modelName", "instantiationToken"], &[]),
        ("CoSimulation", Some("fmiModelDescription")) => (&["modelIdentifier"], CS),
        ("ModelExchange", Some("fmiModelDescription")) => (&["modelIdentifier"], ME),
        ("ScheduledExecution", Some("fmiModelDescription")) => (&["modelIdentifier"], &[]),
        (e, Some("ModelVariables")) => variable_rules(e),
        ("Dimension", Some(p)) if TYPES.contains(&p) => (&[], &[("start", uint64s), ("valueReference", locate::unsigned)]),
        ("Start", Some("String" | "Binary")) => (&["value"], &[]),
        (e, Some("ModelStructure")) if STRUCTURE.contains(&e) => {
            (&["valueReference"], &[("valueReference", locate::unsigned), ("dependencies", value_references)])
        }
        _ => locate::common_rules(element, parent),
    }
}

fn single_children(parent: &str) -> &'static [&'static str] {
    match parent {
        "fmiModelDescription" => &[
            "ModelExchange",
            "CoSimulation",
            "ScheduledExecution",
            "UnitDefinitions",
            "TypeDefinitions",
            "LogCategories",
            "DefaultExperiment",
            "VendorAnnotations",
            "ModelVariables",
            "ModelStructure",
        ],
        p if TYPES.contains(&p) => &["Annotations"],
        p => locate::single_children(p),
    }
}

fn list_of(parent: &str) -> Option<&'static [&'static str]> {
    match parent {
        "ModelVariables" => Some(&TYPES),
        "ModelStructure" => Some(&STRUCTURE),
        p => locate::common_list_of(p),
    }
}

const FMI3: Dialect = Dialect {
    rules,
    single_children,
    list_of,
    is_variable: |_, parent| parent == Some("ModelVariables"),
    structure_entry: |name, parent| match parent {
        Some("ModelStructure") => STRUCTURE.iter().find(|s| **s == name).map(|s| (*s, "valueReference")),
        _ => None,
    },
};

// ---- serde types of the FMI 3.0 elements ----

#[derive(Debug, Deserialize)]
#[serde(rename = "fmiModelDescription")]
struct Document {
    #[serde(rename = "@fmiVersion")]
    fmi_version: String,
    #[serde(rename = "@modelName")]
    model_name: String,
    #[serde(rename = "@instantiationToken")]
    instantiation_token: String,
    #[serde(rename = "@description", default)]
    description: Option<String>,
    #[serde(rename = "@generationTool", default)]
    generation_tool: Option<String>,
    #[serde(rename = "@author", default)]
    author: Option<String>,
    #[serde(rename = "@version", default)]
    version: Option<String>,
    #[serde(rename = "@variableNamingConvention", default)]
    variable_naming_convention: Option<String>,
    #[serde(rename = "CoSimulation", default)]
    co_simulation: Option<CoSimulation3>,
    #[serde(rename = "ModelExchange", default)]
    model_exchange: Option<ModelExchange3>,
    #[serde(rename = "ScheduledExecution", default)]
    scheduled_execution: Option<ScheduledExecution3>,
    #[serde(rename = "UnitDefinitions", default)]
    unit_definitions: Option<UnitDefinitions>,
    #[serde(rename = "TypeDefinitions", default)]
    type_definitions: Option<TypeDefinitions3>,
    #[serde(rename = "LogCategories", default)]
    log_categories: Option<LogCategories>,
    #[serde(rename = "DefaultExperiment", default)]
    default_experiment: Option<DefaultExperiment>,
    #[serde(rename = "ModelVariables")]
    model_variables: Variables,
    #[serde(rename = "ModelStructure")]
    model_structure: Structure,
}

#[derive(Debug, Deserialize)]
struct CoSimulation3 {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: String,
    #[serde(rename = "@needsExecutionTool", default)]
    needs_execution_tool: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess", default)]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canGetAndSetFMUState", default)]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUState", default)]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivatives", default)]
    provides_directional_derivatives: bool,
    #[serde(rename = "@providesAdjointDerivatives", default)]
    provides_adjoint_derivatives: bool,
    #[serde(rename = "@providesPerElementDependencies", default)]
    provides_per_element_dependencies: bool,
    #[serde(rename = "@maxOutputDerivativeOrder", default)]
    max_output_derivative_order: u32,
    #[serde(rename = "@providesIntermediateUpdate", default)]
    provides_intermediate_update: bool,
    #[serde(rename = "@mightReturnEarlyFromDoStep", default)]
    might_return_early_from_do_step: bool,
    #[serde(rename = "@canReturnEarlyAfterIntermediateUpdate", default)]
    can_return_early_after_intermediate_update: bool,
    #[serde(rename = "@hasEventMode", default)]
    has_event_mode: bool,
    #[serde(rename = "@providesEvaluateDiscreteStates", default)]
    provides_evaluate_discrete_states: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize", default)]
    can_handle_variable_communication_step_size: bool,
}

#[derive(Debug, Deserialize)]
struct ModelExchange3 {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: String,
    #[serde(rename = "@needsExecutionTool", default)]
    needs_execution_tool: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess", default)]
    can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canGetAndSetFMUState", default)]
    can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUState", default)]
    can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivatives", default)]
    provides_directional_derivatives: bool,
    #[serde(rename = "@providesAdjointDerivatives", default)]
    provides_adjoint_derivatives: bool,
    #[serde(rename = "@providesPerElementDependencies", default)]
    provides_per_element_dependencies: bool,
    #[serde(rename = "@needsCompletedIntegratorStep", default)]
    needs_completed_integrator_step: bool,
    #[serde(rename = "@providesEvaluateDiscreteStates", default)]
    provides_evaluate_discrete_states: bool,
}

#[derive(Debug, Deserialize)]
struct ScheduledExecution3 {}

#[derive(Debug, Default, Deserialize)]
struct Variables {
    #[serde(rename = "$value", default)]
    variables: Vec<Typed>,
}

/// A variable element, by its element name (the FMI 3.0 type).
#[derive(Debug, Deserialize)]
enum Typed {
    Float32(Variable),
    Float64(Variable),
    Int8(Variable),
    UInt8(Variable),
    Int16(Variable),
    UInt16(Variable),
    Int32(Variable),
    UInt32(Variable),
    Int64(Variable),
    UInt64(Variable),
    Boolean(Variable),
    String(Variable),
    Binary(Variable),
    Enumeration(Variable),
    Clock(Variable),
}

impl Typed {
    fn split(&self) -> (&'static str, &Variable) {
        match self {
            Typed::Float32(v) => ("Float32", v),
            Typed::Float64(v) => ("Float64", v),
            Typed::Int8(v) => ("Int8", v),
            Typed::UInt8(v) => ("UInt8", v),
            Typed::Int16(v) => ("Int16", v),
            Typed::UInt16(v) => ("UInt16", v),
            Typed::Int32(v) => ("Int32", v),
            Typed::UInt32(v) => ("UInt32", v),
            Typed::Int64(v) => ("Int64", v),
            Typed::UInt64(v) => ("UInt64", v),
            Typed::Boolean(v) => ("Boolean", v),
            Typed::String(v) => ("String", v),
            Typed::Binary(v) => ("Binary", v),
            Typed::Enumeration(v) => ("Enumeration", v),
            Typed::Clock(v) => ("Clock", v),
        }
    }
}

/// The attributes of every variable type in one struct (each type uses some of them; the
/// scan checked their values by type). Numbers are kept as text until normalization, since
/// their type depends on the element.
/// FMI 3.0's `TypeDefinitions`: of its types only `Float64Type` has what [`RealType`] keeps.
#[derive(Debug, Default, Deserialize)]
struct TypeDefinitions3 {
    #[serde(rename = "Float64Type", default)]
    float64: Vec<Float64Type>,
}

#[derive(Debug, Deserialize)]
struct Float64Type {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@unit", default)]
    unit: Option<String>,
    #[serde(rename = "@displayUnit", default)]
    display_unit: Option<String>,
}

impl TypeDefinitions3 {
    fn into_types(self) -> TypeDefinitions {
        let simple_types = self
            .float64
            .into_iter()
            .map(|t| SimpleType { name: t.name, real: Some(RealType { unit: t.unit, display_unit: t.display_unit }) })
            .collect();
        TypeDefinitions { simple_types }
    }
}

#[derive(Debug, Deserialize)]
struct Variable {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "@description", default)]
    description: Option<String>,
    #[serde(rename = "@causality", default)]
    causality: Option<Causality>,
    #[serde(rename = "@variability", default)]
    variability: Option<Variability>,
    #[serde(rename = "@initial", default)]
    initial: Option<Initial>,
    #[serde(rename = "@declaredType", default)]
    declared_type: Option<String>,
    #[serde(rename = "@unit", default)]
    unit: Option<String>,
    #[serde(rename = "@displayUnit", default)]
    display_unit: Option<String>,
    #[serde(rename = "@start", default)]
    start: Option<String>,
    #[serde(rename = "@min", default)]
    min: Option<String>,
    #[serde(rename = "@max", default)]
    max: Option<String>,
    /// FMI 3.0: the value reference of the variable this one is the derivative of.
    #[serde(rename = "@derivative", default)]
    derivative: Option<u32>,
    #[serde(rename = "@nominal", default)]
    nominal: Option<String>,
    #[serde(rename = "Dimension", default)]
    dimensions: Vec<DimensionXml>,
    #[serde(rename = "Start", default)]
    starts: Vec<StartXml>,
}

#[derive(Debug, Deserialize)]
struct DimensionXml {
    #[serde(rename = "@start", default)]
    start: Option<u64>,
    #[serde(rename = "@valueReference", default)]
    value_reference: Option<u32>,
}

#[derive(Debug, Deserialize)]
struct StartXml {
    #[serde(rename = "@value")]
    value: String,
}

#[derive(Debug, Default, Deserialize)]
struct Structure {
    #[serde(rename = "$value", default)]
    entries: Vec<Entry>,
}

#[derive(Debug, Deserialize)]
enum Entry {
    Output(EntryXml),
    ContinuousStateDerivative(EntryXml),
    ClockedState(EntryXml),
    InitialUnknown(EntryXml),
    EventIndicator(EntryXml),
}

impl Entry {
    fn split(&self) -> (&'static str, &EntryXml) {
        match self {
            Entry::Output(e) => ("Output", e),
            Entry::ContinuousStateDerivative(e) => ("ContinuousStateDerivative", e),
            Entry::ClockedState(e) => ("ClockedState", e),
            Entry::InitialUnknown(e) => ("InitialUnknown", e),
            Entry::EventIndicator(e) => ("EventIndicator", e),
        }
    }
}

#[derive(Debug, Deserialize)]
struct EntryXml {
    #[serde(rename = "@valueReference")]
    value_reference: u32,
    #[serde(rename = "@dependencies", default)]
    dependencies: Option<String>,
    #[serde(rename = "@dependenciesKind", default)]
    dependencies_kind: Option<String>,
}

impl EntryXml {
    fn dependency_vrs(&self) -> Option<Vec<u32>> {
        // The scan checked every token.
        self.dependencies.as_ref().map(|d| d.split_whitespace().filter_map(|t| t.parse().ok()).collect())
    }
}

// ---- parsing, checks and normalization ----

/// Parses and checks an FMI 3.0 modelDescription document and normalizes it (see the module
/// documentation). Errors carry the line and the element, as the FMI 2.0 reader's do.
pub fn parse(xml: &str) -> Result<ModelDescription, SchemaError> {
    let positions = locate::scan(xml, &FMI3)?;
    let doc: Document = quick_xml::de::from_str(xml).map_err(|e| SchemaError::Xml(e.to_string()))?;
    let placed = |e: SchemaError| locate::place(e, &positions);
    check(&doc).map_err(placed)?;
    let md = normalize(doc).map_err(placed)?;
    for v in &md.model_variables.variables {
        check_start_and_range(v).map_err(placed)?;
    }
    md.validate_units_and_display_units().map_err(placed)?;
    md.validate_derivatives().map_err(placed)?;
    md.validate_outputs_listed("ModelStructure (no <Output> element for it)").map_err(placed)?;
    Ok(md)
}

/// The checks that need the FMI 3.0 form: the version, unique names and value references,
/// dimensions and start values of arrays, and the value references ModelStructure names.
fn check(doc: &Document) -> Result<(), SchemaError> {
    if doc.fmi_version.trim() != "3.0" {
        return Err(SchemaError::Version { found: doc.fmi_version.clone(), expected: "\"3.0\"" });
    }
    let mut names = HashSet::new();
    let mut by_vr: HashMap<u32, (&'static str, &Variable)> = HashMap::new();
    for (ty, v) in doc.model_variables.variables.iter().map(Typed::split) {
        if v.name.is_empty() {
            return Err(SchemaError::Variable { name: v.name.clone(), problem: "empty name".into() });
        }
        if !names.insert(v.name.as_str()) {
            return Err(SchemaError::DuplicateName(v.name.clone()));
        }
        if let Some((_, first)) = by_vr.insert(v.value_reference, (ty, v)) {
            return Err(SchemaError::SharedValueReference { vr: v.value_reference, first: first.name.clone(), second: v.name.clone() });
        }
    }
    for (_, v) in doc.model_variables.variables.iter().map(Typed::split) {
        check_dimensions(v, &by_vr)?;
        if let Some(vr) = v.derivative
            && !by_vr.get(&vr).is_some_and(|(ty, _)| ty.starts_with("Float"))
        {
            let problem = format!("derivative=\"{vr}\" is not the value reference of a Float variable");
            return Err(SchemaError::Variable { name: v.name.clone(), problem });
        }
    }
    for (element, e) in doc.model_structure.entries.iter().map(Entry::split) {
        let bad = |problem: String| SchemaError::Entry { element, value_reference: e.value_reference, problem };
        let Some((_, v)) = by_vr.get(&e.value_reference) else {
            return Err(bad("no variable has this value reference".into()));
        };
        if element == "Output" && v.causality != Some(Causality::Output) {
            return Err(bad(format!("\"{}\" is not an output", v.name)));
        }
        if let Some(d) = e.dependency_vrs().unwrap_or_default().into_iter().find(|d| !by_vr.contains_key(d)) {
            return Err(bad(format!("dependency {d} is not the value reference of a variable")));
        }
    }
    Ok(())
}

/// Each `<Dimension>` has a `start` or names an integer constant or structural parameter;
/// a scalar has at most one start value, an array of fixed size one per element.
fn check_dimensions(v: &Variable, by_vr: &HashMap<u32, (&'static str, &Variable)>) -> Result<(), SchemaError> {
    let bad = |problem: String| SchemaError::Variable { name: v.name.clone(), problem };
    let mut size: Option<u64> = Some(1);
    for d in &v.dimensions {
        match (d.start, d.value_reference) {
            (Some(n), None) => size = size.and_then(|s| s.checked_mul(n)),
            (None, Some(vr)) => {
                let Some((ty, sized_by)) = by_vr.get(&vr) else {
                    return Err(bad(format!("<Dimension valueReference=\"{vr}\">: no variable has this value reference")));
                };
                let fixed =
                    sized_by.causality == Some(Causality::StructuralParameter) || sized_by.variability == Some(Variability::Constant);
                if !(ty.contains("Int") && fixed && sized_by.dimensions.is_empty()) {
                    return Err(bad(format!(
                        "<Dimension valueReference=\"{vr}\">: \"{}\" is not a scalar integer constant or structural parameter",
                        sized_by.name
                    )));
                }
                size = None;
            }
            _ => return Err(bad("a <Dimension> needs exactly one of start and valueReference".into())),
        }
    }
    let starts = match &v.start {
        Some(s) => s.split_whitespace().count(),
        None => v.starts.len(),
    };
    let has_start = v.start.is_some() || !v.starts.is_empty();
    match size {
        Some(n) if has_start && starts as u64 != n => {
            let what = if v.dimensions.is_empty() { "a scalar".to_string() } else { format!("an array of {n} elements") };
            Err(bad(format!("{starts} start values for {what}")))
        }
        _ => Ok(()),
    }
}

fn normalize(doc: Document) -> Result<ModelDescription, SchemaError> {
    let index: HashMap<u32, usize> =
        doc.model_variables.variables.iter().enumerate().map(|(i, t)| (t.split().1.value_reference, i + 1)).collect();
    let variables = doc.model_variables.variables.iter().map(|t| variable(t, &index)).collect::<Result<_, _>>()?;
    let fmi3 = Fmi3Details {
        capability_flags: doc.co_simulation.as_ref().map(capability_flags).unwrap_or_default(),
        model_exchange_flags: doc.model_exchange.as_ref().map(model_exchange_flags).unwrap_or_default(),
        scheduled_execution: doc.scheduled_execution.is_some(),
    };
    let model_structure = structure(&doc.model_structure, &index);
    let number_of_event_indicators = event_indicator_count(&doc);
    Ok(ModelDescription {
        fmi_version: doc.fmi_version.trim().to_string(),
        model_name: doc.model_name,
        guid: doc.instantiation_token,
        description: doc.description,
        generation_tool: doc.generation_tool,
        author: doc.author,
        version: doc.version,
        variable_naming_convention: doc.variable_naming_convention,
        number_of_event_indicators,
        co_simulation: doc.co_simulation.map(co_simulation),
        model_exchange: doc.model_exchange.map(model_exchange),
        unit_definitions: doc.unit_definitions,
        type_definitions: doc.type_definitions.map(TypeDefinitions3::into_types),
        log_categories: doc.log_categories,
        default_experiment: doc.default_experiment,
        fmi3_arrays: Vec::new(),
        fmi3_event_indicators: Vec::new(),
        fmi3: Some(fmi3),
        model_variables: ModelVariables { variables },
        model_structure,
    })
}

/// The length of the event indicator vector: one per scalar `<EventIndicator>`, the number
/// of elements of an array of fixed size (an array sized by a structural parameter counts as
/// its start size; the unit tells its size at run time, `fmi3GetNumberOfEventIndicators`).
fn event_indicator_count(doc: &Document) -> u32 {
    let size_of = |vr: u32| {
        let (_, v) = doc.model_variables.variables.iter().map(Typed::split).find(|(_, v)| v.value_reference == vr)?;
        v.dimensions.iter().try_fold(1u64, |n, d| d.start.and_then(|s| n.checked_mul(s)))
    };
    let entries = doc.model_structure.entries.iter().map(Entry::split).filter(|(element, _)| *element == "EventIndicator");
    let total: u64 = entries.map(|(_, e)| size_of(e.value_reference).unwrap_or(1)).sum();
    u32::try_from(total).unwrap_or(u32::MAX)
}

/// FMI 3.0's Model Exchange flags under the FMI 2.0 names where both have them.
fn model_exchange(me: ModelExchange3) -> ModelExchange {
    ModelExchange {
        model_identifier: me.model_identifier,
        needs_execution_tool: me.needs_execution_tool,
        completed_integrator_step_not_needed: !me.needs_completed_integrator_step,
        can_be_instantiated_only_once_per_process: me.can_be_instantiated_only_once_per_process,
        can_not_use_memory_management_functions: false,
        can_get_and_set_fmu_state: me.can_get_and_set_fmu_state,
        can_serialize_fmu_state: me.can_serialize_fmu_state,
        provides_directional_derivative: me.provides_directional_derivatives,
    }
}

fn model_exchange_flags(me: &ModelExchange3) -> Vec<(&'static str, bool)> {
    vec![
        ("needsCompletedIntegratorStep", me.needs_completed_integrator_step),
        ("canGetAndSetFMUState", me.can_get_and_set_fmu_state),
        ("canSerializeFMUState", me.can_serialize_fmu_state),
        ("providesEvaluateDiscreteStates", me.provides_evaluate_discrete_states),
        ("providesDirectionalDerivatives", me.provides_directional_derivatives),
        ("providesAdjointDerivatives", me.provides_adjoint_derivatives),
        ("providesPerElementDependencies", me.provides_per_element_dependencies),
        ("canBeInstantiatedOnlyOncePerProcess", me.can_be_instantiated_only_once_per_process),
        ("needsExecutionTool", me.needs_execution_tool),
    ]
}

/// FMI 3.0's flags under the FMI 2.0 names where both have them; FMI 2.0's others are false
/// (FMI 3.0 dropped them: it has no memory callbacks, no `canInterpolateInputs`).
fn co_simulation(cs: CoSimulation3) -> CoSimulation {
    CoSimulation {
        model_identifier: cs.model_identifier,
        needs_execution_tool: cs.needs_execution_tool,
        can_handle_variable_communication_step_size: cs.can_handle_variable_communication_step_size,
        can_interpolate_inputs: false,
        max_output_derivative_order: cs.max_output_derivative_order,
        can_run_asynchronuously: false,
        can_be_instantiated_only_once_per_process: cs.can_be_instantiated_only_once_per_process,
        can_not_use_memory_management_functions: false,
        can_get_and_set_fmu_state: cs.can_get_and_set_fmu_state,
        can_serialize_fmu_state: cs.can_serialize_fmu_state,
        provides_directional_derivative: cs.provides_directional_derivatives,
    }
}

fn capability_flags(cs: &CoSimulation3) -> Vec<(&'static str, bool)> {
    vec![
        ("canHandleVariableCommunicationStepSize", cs.can_handle_variable_communication_step_size),
        ("canGetAndSetFMUState", cs.can_get_and_set_fmu_state),
        ("canSerializeFMUState", cs.can_serialize_fmu_state),
        ("hasEventMode", cs.has_event_mode),
        ("providesIntermediateUpdate", cs.provides_intermediate_update),
        ("mightReturnEarlyFromDoStep", cs.might_return_early_from_do_step),
        ("canReturnEarlyAfterIntermediateUpdate", cs.can_return_early_after_intermediate_update),
        ("providesEvaluateDiscreteStates", cs.provides_evaluate_discrete_states),
        ("providesDirectionalDerivatives", cs.provides_directional_derivatives),
        ("providesAdjointDerivatives", cs.provides_adjoint_derivatives),
        ("providesPerElementDependencies", cs.provides_per_element_dependencies),
        ("canBeInstantiatedOnlyOncePerProcess", cs.can_be_instantiated_only_once_per_process),
        ("needsExecutionTool", cs.needs_execution_tool),
    ]
}

/// A number the scan checked, parsed for the FMI 2.0 attributes; a value out of the FMI 2.0
/// type's range (an Enumeration beyond 32 bits) is an error naming the variable.
fn number<T: std::str::FromStr>(v: &Variable, attribute: &str, text: &Option<String>) -> Result<Option<T>, SchemaError> {
    text.as_deref()
        .map(|t| {
            t.trim().parse::<T>().map_err(|_| SchemaError::Variable {
                name: v.name.clone(),
                problem: format!("{attribute}=\"{t}\" does not fit the importer's type for it"),
            })
        })
        .transpose()
}

fn variable(t: &Typed, index: &HashMap<u32, usize>) -> Result<ScalarVariable, SchemaError> {
    let (type_name, v) = t.split();
    let start_text =
        v.start.clone().or_else(|| (!v.starts.is_empty()).then(|| v.starts.iter().map(|s| s.value.as_str()).collect::<Vec<_>>().join(" ")));
    let dimensions =
        v.dimensions.iter().map(|d| d.start.map(Dimension::Fixed).unwrap_or(Dimension::Variable(d.value_reference.unwrap_or(0)))).collect();
    let mut sv = ScalarVariable {
        name: v.name.clone(),
        value_reference: v.value_reference,
        description: v.description.clone(),
        causality: v.causality.unwrap_or(Causality::Local),
        // FMI 3.0: continuous is the default of Float32 and Float64 only.
        variability: v.variability.unwrap_or(if type_name.starts_with("Float") { Variability::Continuous } else { Variability::Discrete }),
        initial: v.initial,
        real: None,
        integer: None,
        boolean: None,
        string: None,
        enumeration: None,
        fmi3: Some(Fmi3Declaration { type_name, dimensions, start: start_text }),
    };
    if !v.dimensions.is_empty() {
        return Ok(sv);
    }
    match type_name {
        "Float64" => {
            sv.real = Some(RealAttributes {
                declared_type: v.declared_type.clone(),
                unit: v.unit.clone(),
                display_unit: v.display_unit.clone(),
                min: number(v, "min", &v.min)?,
                max: number(v, "max", &v.max)?,
                start: number(v, "start", &v.start)?,
                derivative: v.derivative.and_then(|vr| index.get(&vr)).map(|&i| i as u32),
                nominal: number(v, "nominal", &v.nominal)?,
            })
        }
        "Int32" | "Enumeration" => {
            let attributes = IntegerAttributes {
                declared_type: v.declared_type.clone(),
                min: number(v, "min", &v.min)?,
                max: number(v, "max", &v.max)?,
                start: number(v, "start", &v.start)?,
            };
            if type_name == "Int32" {
                sv.integer = Some(attributes);
            } else {
                sv.enumeration = Some(attributes);
            }
        }
        "Boolean" => sv.boolean = Some(BooleanAttributes { start: v.start.as_deref().map(|s| matches!(s.trim(), "true" | "1")) }),
        "String" => sv.string = Some(StringAttributes { start: v.starts.first().map(|s| s.value.clone()) }),
        _ => {}
    }
    Ok(sv)
}

/// ModelStructure with 1-based indices, as FMI 2.0 has it (`check` made sure every value
/// reference names a variable).
fn structure(s: &Structure, index: &HashMap<u32, usize>) -> ModelStructure {
    let mut out = ModelStructure::default();
    for (element, e) in s.entries.iter().map(Entry::split) {
        let dependencies =
            e.dependency_vrs().map(|d| d.iter().filter_map(|vr| index.get(vr)).map(usize::to_string).collect::<Vec<_>>().join(" "));
        let unknown = Unknown { index: index[&e.value_reference], dependencies, dependencies_kind: e.dependencies_kind.clone() };
        let list = match element {
            "Output" => &mut out.outputs,
            "ContinuousStateDerivative" => &mut out.derivatives,
            "InitialUnknown" => &mut out.initial_unknowns,
            "EventIndicator" => {
                out.event_indicators.push(unknown);
                continue;
            }
            _ => continue,
        };
        list.get_or_insert_with(UnknownList::default).unknowns.push(unknown);
    }
    out
}
