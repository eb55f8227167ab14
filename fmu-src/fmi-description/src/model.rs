use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(rename = "fmiModelDescription")]
pub struct ModelDescription {
    #[serde(rename = "@fmiVersion")]
    pub fmi_version: String,
    #[serde(rename = "@modelName")]
    pub model_name: String,
    #[serde(rename = "@guid")]
    pub guid: String,
    #[serde(rename = "@description", default)]
    pub description: Option<String>,
    #[serde(rename = "@generationTool", default)]
    pub generation_tool: Option<String>,
    #[serde(rename = "@author", default)]
    pub author: Option<String>,
    #[serde(rename = "@version", default)]
    pub version: Option<String>,
    #[serde(rename = "@variableNamingConvention", default)]
    pub variable_naming_convention: Option<String>,
    /// FMI 2.0's attribute; for FMI 3.0 the number of `<EventIndicator>` elements (their
    /// array sizes counted where fixed). Model Exchange only.
    #[serde(rename = "@numberOfEventIndicators", default)]
    pub number_of_event_indicators: u32,
    #[serde(rename = "CoSimulation", default)]
    pub co_simulation: Option<CoSimulation>,
    #[serde(rename = "ModelExchange", default)]
    pub model_exchange: Option<ModelExchange>,
    #[serde(rename = "UnitDefinitions", default)]
    pub unit_definitions: Option<UnitDefinitions>,
    /// The declared types of Real variables (FMI 3.0: `Float64Type`), for the unit a variable
    /// takes from its `declaredType`.
    #[serde(rename = "TypeDefinitions", default)]
    pub type_definitions: Option<TypeDefinitions>,
    #[serde(rename = "LogCategories", default)]
    pub log_categories: Option<LogCategories>,
    #[serde(rename = "DefaultExperiment", default)]
    pub default_experiment: Option<DefaultExperiment>,
    /// Read apart from serde, from the `VendorAnnotations` (see [`Fmi3Array`]).
    #[serde(skip)]
    pub fmi3_arrays: Vec<Fmi3Array>,
    /// The names of the variables FMI 3.0's `EventIndicator` elements are to name, read apart
    /// from serde from the `VendorAnnotations` (see `crate::fmi3::event_indicators`).
    #[serde(skip)]
    pub fmi3_event_indicators: Vec<String>,
    /// What only an FMI 3.0 description declares; `None` for FMI 2.0 (see [`crate::fmi3_read`]).
    #[serde(skip)]
    pub fmi3: Option<Fmi3Details>,
    #[serde(rename = "ModelVariables")]
    pub model_variables: ModelVariables,
    #[serde(rename = "ModelStructure")]
    pub model_structure: ModelStructure,
}

#[derive(Debug, Clone, Deserialize)]
pub struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(rename = "@needsExecutionTool", default)]
    pub needs_execution_tool: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize", default)]
    pub can_handle_variable_communication_step_size: bool,
    #[serde(rename = "@canInterpolateInputs", default)]
    pub can_interpolate_inputs: bool,
    #[serde(rename = "@maxOutputDerivativeOrder", default)]
    pub max_output_derivative_order: u32,
    #[serde(rename = "@canRunAsynchronuously", default)]
    pub can_run_asynchronuously: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess", default)]
    pub can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions", default)]
    pub can_not_use_memory_management_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate", default)]
    pub can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUstate", default)]
    pub can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivative", default)]
    pub provides_directional_derivative: bool,
}

impl CoSimulation {
    /// Every boolean capability flag by its attribute name, in the order `info` and the
    /// documentation page list them.
    pub fn capability_flags(&self) -> [(&'static str, bool); 9] {
        [
            ("canHandleVariableCommunicationStepSize", self.can_handle_variable_communication_step_size),
            ("canGetAndSetFMUstate", self.can_get_and_set_fmu_state),
            ("canSerializeFMUstate", self.can_serialize_fmu_state),
            ("canInterpolateInputs", self.can_interpolate_inputs),
            ("providesDirectionalDerivative", self.provides_directional_derivative),
            ("canRunAsynchronuously", self.can_run_asynchronuously),
            ("canBeInstantiatedOnlyOncePerProcess", self.can_be_instantiated_only_once_per_process),
            ("canNotUseMemoryManagementFunctions", self.can_not_use_memory_management_functions),
            ("needsExecutionTool", self.needs_execution_tool),
        ]
    }
}

/// The `ModelExchange` element: the unit can be integrated by the importer, which calls its
/// derivatives, event indicators and event updates. FMI 3.0's flags are kept under the FMI 2.0
/// names where both have them (`needsCompletedIntegratorStep` as its negation).
#[derive(Debug, Clone, Deserialize)]
pub struct ModelExchange {
    #[serde(rename = "@modelIdentifier")]
    pub model_identifier: String,
    #[serde(rename = "@needsExecutionTool", default)]
    pub needs_execution_tool: bool,
    /// FMI 2.0: `fmi2CompletedIntegratorStep` need not be called (FMI 3.0:
    /// `needsCompletedIntegratorStep="false"`).
    #[serde(rename = "@completedIntegratorStepNotNeeded", default)]
    pub completed_integrator_step_not_needed: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess", default)]
    pub can_be_instantiated_only_once_per_process: bool,
    #[serde(rename = "@canNotUseMemoryManagementFunctions", default)]
    pub can_not_use_memory_management_functions: bool,
    #[serde(rename = "@canGetAndSetFMUstate", default)]
    pub can_get_and_set_fmu_state: bool,
    #[serde(rename = "@canSerializeFMUstate", default)]
    pub can_serialize_fmu_state: bool,
    #[serde(rename = "@providesDirectionalDerivative", default)]
    pub provides_directional_derivative: bool,
}

impl ModelExchange {
    /// Every boolean capability flag by its FMI 2.0 attribute name, in the order `info` and
    /// the documentation page list them.
    pub fn capability_flags(&self) -> [(&'static str, bool); 7] {
        [
            ("completedIntegratorStepNotNeeded", self.completed_integrator_step_not_needed),
            ("canGetAndSetFMUstate", self.can_get_and_set_fmu_state),
            ("canSerializeFMUstate", self.can_serialize_fmu_state),
            ("providesDirectionalDerivative", self.provides_directional_derivative),
            ("canBeInstantiatedOnlyOncePerProcess", self.can_be_instantiated_only_once_per_process),
            ("canNotUseMemoryManagementFunctions", self.can_not_use_memory_management_functions),
            ("needsExecutionTool", self.needs_execution_tool),
        ]
    }
}

/// `TypeDefinitions`: the types variables declare with `declaredType`. Only what a Real
/// variable inherits from its type and this crate uses is kept: the unit and the display unit.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct TypeDefinitions {
    #[serde(rename = "SimpleType", default)]
    pub simple_types: Vec<SimpleType>,
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct SimpleType {
    #[serde(rename = "@name")]
    pub name: String,
    /// `None` for the other kinds of type (Integer, Boolean, String, Enumeration).
    #[serde(rename = "Real", default)]
    pub real: Option<RealType>,
}

/// A Real type's `unit` and `displayUnit`, which its variables take when they give none.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct RealType {
    #[serde(rename = "@unit", default)]
    pub unit: Option<String>,
    #[serde(rename = "@displayUnit", default)]
    pub display_unit: Option<String>,
}

/// `UnitDefinitions`: the units variables refer to by name, each with its SI base-unit
/// exponents and the display units a tool may show values in.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct UnitDefinitions {
    #[serde(rename = "Unit", default)]
    pub units: Vec<Unit>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct Unit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "BaseUnit", default)]
    pub base_unit: Option<BaseUnit>,
    #[serde(rename = "DisplayUnit", default)]
    pub display_units: Vec<DisplayUnit>,
}

/// `value in SI base units = factor * value + offset`, the base unit being
/// `kg^kg m^m s^s A^A K^K mol^mol cd^cd rad^rad`.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct BaseUnit {
    #[serde(rename = "@kg", default)]
    pub kg: i32,
    #[serde(rename = "@m", default)]
    pub m: i32,
    #[serde(rename = "@s", default)]
    pub s: i32,
    #[serde(rename = "@A", default)]
    pub a: i32,
    #[serde(rename = "@K", default)]
    pub k: i32,
    #[serde(rename = "@mol", default)]
    pub mol: i32,
    #[serde(rename = "@cd", default)]
    pub cd: i32,
    #[serde(rename = "@rad", default)]
    pub rad: i32,
    #[serde(rename = "@factor", default = "one")]
    pub factor: f64,
    #[serde(rename = "@offset", default)]
    pub offset: f64,
}

impl BaseUnit {
    /// The exponents with their symbols, in the standard's order.
    pub fn exponents(&self) -> [(&'static str, i32); 8] {
        [("kg", self.kg), ("m", self.m), ("s", self.s), ("A", self.a), ("K", self.k), ("mol", self.mol), ("cd", self.cd), ("rad", self.rad)]
    }
}

/// `kg m2 s-3 A-1`, the notation of unit names such as `rad/s2`; a factor and an offset
/// other than 1 and 0 are written around it (`1000 m`, `K + 273.15`).
impl std::fmt::Display for BaseUnit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let terms: Vec<String> = self
            .exponents()
            .iter()
            .filter(|(_, e)| *e != 0)
            .map(|(sym, e)| if *e == 1 { sym.to_string() } else { format!("{sym}{e}") })
            .collect();
        if self.factor != 1.0 {
            write!(f, "{} ", self.factor)?;
        }
        f.write_str(&if terms.is_empty() { "1".to_string() } else { terms.join(" ") })?;
        if self.offset != 0.0 {
            write!(f, " + {}", self.offset)?;
        }
        Ok(())
    }
}

/// `value in the display unit = factor * value in the unit + offset`.
#[derive(Debug, Clone, Deserialize)]
pub struct DisplayUnit {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@factor", default = "one")]
    pub factor: f64,
    #[serde(rename = "@offset", default)]
    pub offset: f64,
}

impl DisplayUnit {
    /// A value in the unit, converted to this display unit.
    pub fn convert(&self, value: f64) -> f64 {
        self.factor * value + self.offset
    }

    /// How this display unit relates to its unit, in words: `1 rad = 57.29577951308232 deg`
    /// (or, with an offset, `deg = 57.3 * rad + 10`).
    pub fn relation(&self, unit: &str) -> String {
        if self.offset == 0.0 {
            format!("1 {unit} = {} {}", self.factor, self.name)
        } else {
            format!("{} = {} * {unit} + {}", self.name, self.factor, self.offset)
        }
    }
}

fn one() -> f64 {
    1.0
}

/// An FMI 3.0 array variable made of scalar variables of the FMI 2.0 description, in order,
/// as this project's tool declares it in `VendorAnnotations` (`<Tool name="servo-id-fmu">
/// <Fmi3Arrays><Array name=".." valueReference=".." elements=".." description=".."/>`).
/// The attributes are kept as written (missing ones empty): annotations are the tools' own
/// business and never make a document invalid; `crate::fmi3::arrays` checks them when the
/// FMI 3.0 description is derived.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Fmi3Array {
    pub name: String,
    pub value_reference: String,
    pub description: Option<String>,
    /// Whitespace-separated names of the elements.
    pub elements: String,
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct LogCategories {
    #[serde(rename = "Category", default)]
    pub categories: Vec<Category>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct Category {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@description", default)]
    pub description: Option<String>,
}

#[derive(Debug, Clone, Copy, Default, Deserialize)]
pub struct DefaultExperiment {
    #[serde(rename = "@startTime", default)]
    pub start_time: Option<f64>,
    #[serde(rename = "@stopTime", default)]
    pub stop_time: Option<f64>,
    #[serde(rename = "@tolerance", default)]
    pub tolerance: Option<f64>,
    #[serde(rename = "@stepSize", default)]
    pub step_size: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct ModelVariables {
    #[serde(rename = "ScalarVariable", default)]
    pub variables: Vec<ScalarVariable>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    /// FMI 3.0 only: a parameter set in Configuration Mode that may change the structure.
    StructuralParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

impl Causality {
    /// The attribute value, as the model description spells it.
    pub fn name(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::StructuralParameter => "structuralParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
}

impl Variability {
    /// The attribute value, as the model description spells it.
    pub fn name(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(rename_all = "camelCase")]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

impl Initial {
    /// The attribute value, as the model description spells it.
    pub fn name(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// The FMI 2.0 base types of a scalar variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl VarType {
    pub fn name(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
            VarType::Enumeration => "Enumeration",
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
pub struct ScalarVariable {
    #[serde(rename = "@name")]
    pub name: String,
    #[serde(rename = "@valueReference")]
    pub value_reference: u32,
    #[serde(rename = "@description", default)]
    pub description: Option<String>,
    #[serde(rename = "@causality", default = "default_causality")]
    pub causality: Causality,
    #[serde(rename = "@variability", default = "default_variability")]
    pub variability: Variability,
    #[serde(rename = "@initial", default)]
    pub initial: Option<Initial>,
    #[serde(rename = "Real", default)]
    pub real: Option<RealAttributes>,
    #[serde(rename = "Integer", default)]
    pub integer: Option<IntegerAttributes>,
    #[serde(rename = "Boolean", default)]
    pub boolean: Option<BooleanAttributes>,
    #[serde(rename = "String", default)]
    pub string: Option<StringAttributes>,
    #[serde(rename = "Enumeration", default)]
    pub enumeration: Option<IntegerAttributes>,
    /// How an FMI 3.0 description declares the variable; `None` for FMI 2.0. A variable of an
    /// FMI 3.0 type that FMI 2.0 has no equivalent of, or an array, has none of the FMI 2.0
    /// type children above (see [`ScalarVariable::not_scalar_fmi2`]).
    #[serde(skip)]
    pub fmi3: Option<Fmi3Declaration>,
}

fn default_causality() -> Causality {
    Causality::Local
}
fn default_variability() -> Variability {
    Variability::Continuous
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct RealAttributes {
    #[serde(rename = "@declaredType", default)]
    pub declared_type: Option<String>,
    #[serde(rename = "@unit", default)]
    pub unit: Option<String>,
    /// The unit a tool should show the value in by default; a `DisplayUnit` of `unit`.
    #[serde(rename = "@displayUnit", default)]
    pub display_unit: Option<String>,
    #[serde(rename = "@min", default)]
    pub min: Option<f64>,
    #[serde(rename = "@max", default)]
    pub max: Option<f64>,
    #[serde(rename = "@start", default)]
    pub start: Option<f64>,
    /// The 1-based index of the variable this one is the derivative of (FMI 3.0's value
    /// reference, normalized).
    #[serde(rename = "@derivative", default)]
    pub derivative: Option<u32>,
    /// The magnitude of the value, for error control of a continuous state (default 1).
    #[serde(rename = "@nominal", default)]
    pub nominal: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct IntegerAttributes {
    #[serde(rename = "@declaredType", default)]
    pub declared_type: Option<String>,
    #[serde(rename = "@min", default)]
    pub min: Option<i32>,
    #[serde(rename = "@max", default)]
    pub max: Option<i32>,
    #[serde(rename = "@start", default)]
    pub start: Option<i32>,
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct BooleanAttributes {
    #[serde(rename = "@start", default)]
    pub start: Option<bool>,
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct StringAttributes {
    #[serde(rename = "@start", default)]
    pub start: Option<String>,
}

/// A start value, typed.
#[derive(Debug, Clone, PartialEq)]
pub enum StartValue {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl ScalarVariable {
    /// The variable's type; `None` when the element has no type child (refused by `validate`).
    pub fn var_type(&self) -> Option<VarType> {
        if self.real.is_some() {
            Some(VarType::Real)
        } else if self.integer.is_some() {
            Some(VarType::Integer)
        } else if self.boolean.is_some() {
            Some(VarType::Boolean)
        } else if self.string.is_some() {
            Some(VarType::String)
        } else if self.enumeration.is_some() {
            Some(VarType::Enumeration)
        } else {
            None
        }
    }

    pub fn start(&self) -> Option<StartValue> {
        if let Some(r) = &self.real {
            return r.start.map(StartValue::Real);
        }
        if let Some(i) = &self.integer {
            return i.start.map(StartValue::Integer);
        }
        if let Some(e) = &self.enumeration {
            return e.start.map(StartValue::Integer);
        }
        if let Some(b) = &self.boolean {
            return b.start.map(StartValue::Boolean);
        }
        self.string.as_ref().and_then(|s| s.start.clone().map(StartValue::String))
    }

    /// The `initial` attribute, or its default for the causality and variability
    /// (FMI 2.0 standard, section 2.2.7, table of combinations).
    pub fn effective_initial(&self) -> Option<Initial> {
        if self.initial.is_some() {
            return self.initial;
        }
        use Causality as C;
        use Variability as V;
        match (self.causality, self.variability) {
            (_, V::Constant) => Some(Initial::Exact),
            (C::Parameter | C::StructuralParameter, _) => Some(Initial::Exact),
            (C::CalculatedParameter, _) => Some(Initial::Calculated),
            (C::Output | C::Local, _) => Some(Initial::Calculated),
            (C::Input | C::Independent, _) => None,
        }
    }

    /// Why the variable cannot be read or set as one of the FMI 2.0 base types, when it
    /// cannot: an FMI 3.0 array (`Float64[4]`), or an FMI 3.0 type with no FMI 2.0
    /// counterpart (`Float32`, `UInt8`, `Binary`, `Clock`, ...).
    pub fn not_scalar_fmi2(&self) -> Option<String> {
        let d = self.fmi3.as_ref()?;
        if self.is_array() {
            Some(format!("an FMI 3.0 array ({}), and only scalars are connected or set", d.type_text()))
        } else if self.var_type().is_none() {
            Some(format!("of the FMI 3.0 type {}, which this importer does not read or set", d.type_name))
        } else {
            None
        }
    }

    /// Whether it is an FMI 3.0 array (it has dimensions).
    pub fn is_array(&self) -> bool {
        self.fmi3.as_ref().is_some_and(|d| !d.dimensions.is_empty())
    }

    /// The type as the description declares it: `Real`, or for FMI 3.0 `Float64`, `Float64[4]`.
    pub fn type_text(&self) -> String {
        match (&self.fmi3, self.var_type()) {
            (Some(d), _) => d.type_text(),
            (None, Some(t)) => t.name().to_string(),
            (None, None) => "?".to_string(),
        }
    }

    pub fn min_real(&self) -> Option<f64> {
        self.real.as_ref().and_then(|r| r.min)
    }
    pub fn max_real(&self) -> Option<f64> {
        self.real.as_ref().and_then(|r| r.max)
    }
    /// The variable's own `unit` attribute; [`ModelDescription::unit_of`] also looks at its
    /// `declaredType`.
    pub fn unit(&self) -> Option<&str> {
        self.real.as_ref().and_then(|r| r.unit.as_deref())
    }
    /// The `displayUnit` attribute (Real variables only).
    pub fn display_unit(&self) -> Option<&str> {
        self.real.as_ref().and_then(|r| r.display_unit.as_deref())
    }
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct ModelStructure {
    #[serde(rename = "Outputs", default)]
    pub outputs: Option<UnknownList>,
    /// The derivatives of the continuous states, in the order of the state vector.
    #[serde(rename = "Derivatives", default)]
    pub derivatives: Option<UnknownList>,
    #[serde(rename = "InitialUnknowns", default)]
    pub initial_unknowns: Option<UnknownList>,
    /// FMI 3.0's `<EventIndicator>` elements, in the order of the indicator vector (FMI 2.0
    /// only counts them, in `numberOfEventIndicators`).
    #[serde(skip)]
    pub event_indicators: Vec<Unknown>,
}

/// One continuous state of a Model Exchange unit, as 1-based indices into ModelVariables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContinuousState {
    /// The state variable.
    pub state: usize,
    /// Its derivative (the `Derivatives` entry).
    pub derivative: usize,
}

impl ModelDescription {
    /// The continuous states, in the order of the state vector that `getContinuousStates`
    /// fills (the order of `Derivatives`, FMI 3.0's `ContinuousStateDerivative`s). Array
    /// states of FMI 3.0 are left out: their size is the unit's to tell at run time.
    pub fn continuous_states(&self) -> Vec<ContinuousState> {
        let vars = &self.model_variables.variables;
        let entries = self.model_structure.derivatives.iter().flat_map(|l| &l.unknowns);
        entries
            .filter_map(|u| {
                let derivative = vars.get(u.index.checked_sub(1)?)?;
                let state = derivative.real.as_ref()?.derivative? as usize;
                Some(ContinuousState { state, derivative: u.index })
            })
            .collect()
    }

    /// Whether the unit offers Model Exchange, co-simulation, or both.
    pub fn interfaces(&self) -> Interfaces {
        Interfaces { co_simulation: self.co_simulation.is_some(), model_exchange: self.model_exchange.is_some() }
    }
}

/// Which interfaces a description declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Interfaces {
    pub co_simulation: bool,
    pub model_exchange: bool,
}

#[derive(Debug, Clone, Default, Deserialize)]
pub struct UnknownList {
    #[serde(rename = "Unknown", default)]
    pub unknowns: Vec<Unknown>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct Unknown {
    /// 1-based index into ModelVariables.
    #[serde(rename = "@index")]
    pub index: usize,
    /// Whitespace-separated 1-based indices; absent means "depends on all knowns".
    #[serde(rename = "@dependencies", default)]
    pub dependencies: Option<String>,
    #[serde(rename = "@dependenciesKind", default)]
    pub dependencies_kind: Option<String>,
}

impl Unknown {
    /// The parsed dependency indices; `None` when the attribute is absent.
    pub fn dependency_indices(&self) -> Option<Result<Vec<usize>, String>> {
        self.dependencies.as_ref().map(|d| d.split_whitespace().map(|t| t.parse::<usize>().map_err(|_| t.to_string())).collect())
    }
}

// ---- what only FMI 3.0 says (filled by `fmi3_read`) ----

/// What an FMI 3.0 description declares about a variable beyond the FMI 2.0 structures.
#[derive(Debug, Clone, PartialEq)]
pub struct Fmi3Declaration {
    /// The element name: `Float64`, `Int32`, `UInt8`, `Binary`, `Clock`, ...
    pub type_name: &'static str,
    /// Empty for a scalar.
    pub dimensions: Vec<Dimension>,
    /// The start value(s) as written (space-separated for arrays; `Start` elements joined).
    pub start: Option<String>,
}

impl Fmi3Declaration {
    /// `Float64`, or `Float64[4]`, `Float64[n]` (`n` the structural parameter's value reference).
    pub fn type_text(&self) -> String {
        let dims: Vec<String> = self
            .dimensions
            .iter()
            .map(|d| match d {
                Dimension::Fixed(n) => n.to_string(),
                Dimension::Variable(vr) => format!("vr {vr}"),
            })
            .collect();
        if dims.is_empty() { self.type_name.to_string() } else { format!("{}[{}]", self.type_name, dims.join(", ")) }
    }
}

/// One `<Dimension>` of an FMI 3.0 array.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    /// `start="4"`.
    Fixed(u64),
    /// `valueReference="7"`: the size is the value of that (structural parameter) variable.
    Variable(u32),
}

/// What only an FMI 3.0 description says about the whole unit.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Fmi3Details {
    /// The `CoSimulation` flags with their FMI 3.0 names, in the standard's order.
    pub capability_flags: Vec<(&'static str, bool)>,
    /// The `ModelExchange` flags with their FMI 3.0 names, in the standard's order.
    pub model_exchange_flags: Vec<(&'static str, bool)>,
    /// Whether it also declares `ScheduledExecution` (which this project never imports).
    pub scheduled_execution: bool,
}
