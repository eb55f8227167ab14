//! The variable table of a model, generated from its modelDescription.xml (see
//! `fmi2_schema::rust_source`). The layer checks every get and set against it.

/// The value reference of FMI 3.0's independent variable `time`, which the FMI 3.0
/// adapter answers from the clock (FMI 2.0 has no such variable). The same number as
/// `fmi2_schema::fmi3::TIME_VALUE_REFERENCE`, which writes it into the FMI 3.0
/// modelDescription.xml; the ABI tests check that the two agree.
pub const TIME_VALUE_REFERENCE: u32 = 999;

/// An FMI 3.0 array variable: a view of scalar variables of the table, in order (the
/// estimate vectors). FMI 2.0 does not see it; `fmi3GetFloat64` of its value reference
/// gives the elements' values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Array {
    pub name: &'static str,
    pub vr: u32,
    pub elements: &'static [u32],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
    Independent,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    Real { start: Option<f64>, min: Option<f64>, max: Option<f64> },
    Integer { start: Option<i32>, min: Option<i32>, max: Option<i32> },
    Boolean { start: Option<bool> },
    String { start: Option<&'static str> },
}

/// Which `fmi2Get*`/`fmi2Set*` family a variable belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BaseType {
    Real,
    Integer,
    Boolean,
    String,
}

impl BaseType {
    pub fn name(self) -> &'static str {
        match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
            BaseType::String => "String",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    pub name: &'static str,
    pub vr: u32,
    pub causality: Causality,
    pub variability: Variability,
    pub kind: Kind,
}

impl Variable {
    pub fn base_type(&self) -> BaseType {
        match self.kind {
            Kind::Real { .. } => BaseType::Real,
            Kind::Integer { .. } => BaseType::Integer,
            Kind::Boolean { .. } => BaseType::Boolean,
            Kind::String { .. } => BaseType::String,
        }
    }

    pub fn has_start(&self) -> bool {
        match self.kind {
            Kind::Real { start, .. } => start.is_some(),
            Kind::Integer { start, .. } => start.is_some(),
            Kind::Boolean { start } => start.is_some(),
            Kind::String { start } => start.is_some(),
        }
    }
}

/// Maps (type, value reference) to the variable's index in the table, built once per
/// instance so that no call searches the table or compares strings.
#[derive(Debug, Clone)]
pub struct VarIndex {
    by_type: [Vec<u16>; 4],
}

const NONE: u16 = u16::MAX;

impl VarIndex {
    pub fn new(vars: &[Variable]) -> Self {
        let mut by_type: [Vec<u16>; 4] = Default::default();
        for (i, v) in vars.iter().enumerate() {
            let slot = &mut by_type[v.base_type() as usize];
            let vr = v.vr as usize;
            if slot.len() <= vr {
                slot.resize(vr + 1, NONE);
            }
            slot[vr] = i as u16;
        }
        VarIndex { by_type }
    }

    pub fn find(&self, ty: BaseType, vr: u32) -> Option<usize> {
        match self.by_type[ty as usize].get(vr as usize) {
            Some(&i) if i != NONE => Some(i as usize),
            _ => None,
        }
    }
}
