use std::collections::{HashMap, HashSet};

use crate::model::*;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SchemaError {
    #[error("modelDescription.xml is not valid UTF-8 (line {line}: first bad byte at offset {offset})")]
    NotUtf8 { line: usize, offset: usize },
    #[error("modelDescription.xml: {0}")]
    Xml(String),
    #[error("fmiModelDescription: attribute fmiVersion is \"{found}\", expected {expected}")]
    Version { found: String, expected: &'static str },
    #[error("ScalarVariable \"{name}\": {problem}")]
    Variable { name: String, problem: String },
    #[error("ModelVariables: duplicate variable name \"{0}\"")]
    DuplicateName(String),
    #[error("ModelVariables: value reference {vr} of type {ty} is used by both \"{first}\" and \"{second}\"")]
    DuplicateValueReference { vr: u32, ty: &'static str, first: String, second: String },
    /// FMI 3.0: a value reference names one variable, whatever the types.
    #[error("ModelVariables: value reference {vr} is used by both \"{first}\" and \"{second}\"")]
    SharedValueReference { vr: u32, first: String, second: String },
    #[error("UnitDefinitions: duplicate unit name \"{0}\"")]
    DuplicateUnit(String),
    #[error("UnitDefinitions: Unit \"{name}\": {problem}")]
    Unit { name: String, problem: String },
    #[error("ModelStructure/{list}: Unknown index=\"{index}\": {problem}")]
    Structure { list: &'static str, index: usize, problem: String },
    /// FMI 3.0: a ModelStructure entry (`Output`, `InitialUnknown`, ...), by its value reference.
    #[error("ModelStructure/{element} valueReference=\"{value_reference}\": {problem}")]
    Entry { element: &'static str, value_reference: u32, problem: String },
    #[error("line {line}: {message}")]
    Syntax { line: usize, message: String },
    #[error("attribute {attribute}=\"{value}\": {problem}")]
    Attribute { attribute: String, value: String, problem: &'static str },
    /// A structural problem of one element (a stray child, text, a missing required child).
    #[error("{0}")]
    Invalid(String),
    #[error("missing required attribute {attribute}")]
    MissingAttribute { attribute: &'static str },
    /// Another error, with the line and the element it was found at.
    #[error("line {line}, <{element}>: {source}")]
    At { line: usize, element: String, source: Box<SchemaError> },
}

impl SchemaError {
    /// The 1-based line of the document the error is at, when known.
    pub fn line(&self) -> Option<usize> {
        match self {
            SchemaError::Syntax { line, .. } | SchemaError::At { line, .. } | SchemaError::NotUtf8 { line, .. } => Some(*line),
            _ => None,
        }
    }
}

impl ModelDescription {
    pub fn validate(&self) -> Result<(), SchemaError> {
        if self.fmi_version.trim() != "2.0" {
            return Err(SchemaError::Version { found: self.fmi_version.clone(), expected: "\"2.0\"" });
        }
        self.validate_variables()?;
        self.validate_units()?;
        self.validate_display_units()?;
        self.validate_structure()?;
        self.validate_derivatives()?;
        self.validate_outputs_listed("ModelStructure/Outputs")
    }

    /// Every variable: a name of its own, one type element, no settable alias, and start and
    /// range that fit its type.
    fn validate_variables(&self) -> Result<(), SchemaError> {
        let vars = &self.model_variables.variables;
        let mut names = HashSet::new();
        let mut refs: HashMap<(u32, &'static str), &str> = HashMap::new();
        for v in vars {
            let bad = |problem: String| SchemaError::Variable { name: v.name.clone(), problem };
            if v.name.is_empty() {
                return Err(bad("empty name".into()));
            }
            if !names.insert(v.name.as_str()) {
                return Err(SchemaError::DuplicateName(v.name.clone()));
            }
            let types = [v.real.is_some(), v.integer.is_some(), v.boolean.is_some(), v.string.is_some(), v.enumeration.is_some()];
            match types.iter().filter(|t| **t).count() {
                1 => {}
                0 => return Err(bad("no type element (Real, Integer, Boolean, String or Enumeration)".into())),
                _ => return Err(bad("more than one type element".into())),
            }
            let ty = v.var_type().expect("one type element").name();
            // Aliases (same reference, same type) are legal in FMI 2.0 only between variables
            // that are not both inputs or parameters; this project's FMUs have none, and the
            // importer treats a shared reference of a settable variable as an error.
            if let Some(first) = refs.insert((v.value_reference, ty), &v.name) {
                let settable = |c: Causality| matches!(c, Causality::Input | Causality::Parameter);
                let other = vars.iter().find(|o| o.name == first).expect("seen");
                if settable(v.causality) || settable(other.causality) {
                    return Err(SchemaError::DuplicateValueReference {
                        vr: v.value_reference,
                        ty,
                        first: first.to_string(),
                        second: v.name.clone(),
                    });
                }
            }
            check_start_and_range(v)?;
        }
        Ok(())
    }

    /// Every index in ModelStructure names a variable (an output where the list is Outputs),
    /// and so does every dependency.
    fn validate_structure(&self) -> Result<(), SchemaError> {
        let vars = &self.model_variables.variables;
        let n = vars.len();
        let lists = [
            ("Outputs", &self.model_structure.outputs),
            ("Derivatives", &self.model_structure.derivatives),
            ("InitialUnknowns", &self.model_structure.initial_unknowns),
        ];
        for (list, unknowns) in lists {
            for u in unknowns.iter().flat_map(|l| &l.unknowns) {
                let bad = |problem: String| SchemaError::Structure { list, index: u.index, problem };
                if u.index == 0 || u.index > n {
                    return Err(bad(format!("index out of range 1..={n}")));
                }
                if list == "Outputs" && vars[u.index - 1].causality != Causality::Output {
                    return Err(bad(format!("\"{}\" is not an output", vars[u.index - 1].name)));
                }
                if let Some(deps) = u.dependency_indices() {
                    let deps = deps.map_err(|t| bad(format!("dependency \"{t}\" is not an index")))?;
                    if let Some(d) = deps.iter().find(|d| **d == 0 || **d > n) {
                        return Err(bad(format!("dependency {d} out of range 1..={n}")));
                    }
                }
            }
        }
        Ok(())
    }

    /// Every entry of `Derivatives` is a Real variable whose `derivative` attribute names a
    /// Real variable (its continuous state), and no state has two derivatives. For an FMI 3.0
    /// description this runs on the normalized form (its `ContinuousStateDerivative`s; an
    /// array state is the importer's to count, at run time).
    pub(crate) fn validate_derivatives(&self) -> Result<(), SchemaError> {
        let vars = &self.model_variables.variables;
        let Some(list) = &self.model_structure.derivatives else { return Ok(()) };
        let mut states = HashSet::new();
        for u in &list.unknowns {
            let Some(v) = u.index.checked_sub(1).and_then(|i| vars.get(i)) else { continue };
            let bad = |problem: String| match self.fmi3 {
                None => SchemaError::Structure { list: "Derivatives", index: u.index, problem },
                Some(_) => SchemaError::Entry { element: "ContinuousStateDerivative", value_reference: v.value_reference, problem },
            };
            if v.is_array() {
                continue;
            }
            let Some(state) = v.real.as_ref().and_then(|r| r.derivative) else {
                return Err(bad(format!("\"{}\" is not a Real variable with a derivative attribute", v.name)));
            };
            let Some(s) = (state as usize).checked_sub(1).and_then(|i| vars.get(i)).filter(|s| s.real.is_some()) else {
                return Err(bad(format!("\"{}\": its derivative attribute does not name a Real variable", v.name)));
            };
            if !states.insert(state) {
                return Err(bad(format!("a second derivative of the state \"{}\"", s.name)));
            }
        }
        Ok(())
    }

    /// Every output is listed in ModelStructure (`list` names it in the error). For an FMI
    /// 3.0 description this runs on the normalized form, whose `Outputs` hold its `Output`s.
    pub(crate) fn validate_outputs_listed(&self, list: &str) -> Result<(), SchemaError> {
        let Some(outputs) = &self.model_structure.outputs else { return Ok(()) };
        let listed: HashSet<usize> = outputs.unknowns.iter().map(|u| u.index).collect();
        for (i, v) in self.model_variables.variables.iter().enumerate() {
            if v.causality == Causality::Output && !listed.contains(&(i + 1)) {
                return Err(SchemaError::Variable { name: v.name.clone(), problem: format!("output missing from {list}") });
            }
        }
        Ok(())
    }

    /// The checks of units and display units, which FMI 2.0 and FMI 3.0 share.
    pub(crate) fn validate_units_and_display_units(&self) -> Result<(), SchemaError> {
        self.validate_units()?;
        self.validate_display_units()
    }
}

/// Start values where the causality and `initial` require one and none where it is
/// calculated; `min` not above `max` (FMI 2.0 and FMI 3.0 alike).
pub(crate) fn check_start_and_range(v: &ScalarVariable) -> Result<(), SchemaError> {
    let bad = |problem: String| SchemaError::Variable { name: v.name.clone(), problem };
    // FMI 3.0 clocks have no start value.
    let clock = v.fmi3.as_ref().is_some_and(|d| d.type_name == "Clock");
    let needs_start = !clock
        && (matches!(v.causality, Causality::Input | Causality::Parameter | Causality::StructuralParameter)
            || matches!(v.effective_initial(), Some(Initial::Exact | Initial::Approx)));
    let has_start = v.start().is_some() || v.fmi3.as_ref().is_some_and(|d| d.start.is_some());
    if needs_start && !has_start {
        return Err(bad(format!("causality {:?} with initial {:?} requires a start value", v.causality, v.effective_initial())));
    }
    if v.initial == Some(Initial::Calculated) && has_start {
        return Err(bad("initial=\"calculated\" must not have a start value".into()));
    }
    if let Some(r) = &v.real
        && let (Some(lo), Some(hi)) = (r.min, r.max)
        && lo > hi
    {
        return Err(bad(format!("min {lo} > max {hi}")));
    }
    Ok(())
}

/// A conversion factor must be usable both ways: finite and not zero.
fn check_factor(what: &str, factor: f64, offset: f64) -> Result<(), String> {
    if !factor.is_finite() || factor == 0.0 {
        return Err(format!("{what}: factor {factor} must be a finite number other than 0"));
    }
    if !offset.is_finite() {
        return Err(format!("{what}: offset {offset} must be finite"));
    }
    Ok(())
}

impl ModelDescription {
    /// Unit names are unique; so are the display unit names of each unit; every factor
    /// converts both ways.
    fn validate_units(&self) -> Result<(), SchemaError> {
        let units = self.unit_definitions.iter().flat_map(|d| &d.units);
        let mut names = HashSet::new();
        for unit in units.clone() {
            if !names.insert(unit.name.as_str()) {
                return Err(SchemaError::DuplicateUnit(unit.name.clone()));
            }
        }
        for unit in units {
            let bad = |problem: String| SchemaError::Unit { name: unit.name.clone(), problem };
            if let Some(base) = &unit.base_unit {
                check_factor("BaseUnit", base.factor, base.offset).map_err(bad)?;
            }
            let mut shown = HashSet::new();
            for du in &unit.display_units {
                if !shown.insert(du.name.as_str()) {
                    return Err(bad(format!("duplicate DisplayUnit name \"{}\"", du.name)));
                }
                check_factor(&format!("DisplayUnit \"{}\"", du.name), du.factor, du.offset).map_err(bad)?;
            }
        }
        Ok(())
    }

    /// A variable's `displayUnit` must be one of the display units of its `unit`.
    fn validate_display_units(&self) -> Result<(), SchemaError> {
        for v in &self.model_variables.variables {
            let Some(shown) = self.display_unit_name_of(v) else { continue };
            let bad = |problem: String| SchemaError::Variable { name: v.name.clone(), problem };
            let Some(unit) = self.unit_of(v) else {
                return Err(bad(format!("displayUnit \"{shown}\" without a unit (of its own or of its declaredType)")));
            };
            let Some(definition) = self.unit_definition(unit) else {
                return Err(bad(format!("displayUnit \"{shown}\": unit \"{unit}\" is not defined in UnitDefinitions")));
            };
            if !definition.display_units.iter().any(|d| d.name == shown) {
                let known: Vec<&str> = definition.display_units.iter().map(|d| d.name.as_str()).collect();
                let known = if known.is_empty() { "none".to_string() } else { known.join(", ") };
                return Err(bad(format!("displayUnit \"{shown}\" is not a DisplayUnit of unit \"{unit}\" (its display units: {known})")));
            }
        }
        Ok(())
    }
}
