//! Checks that a model agrees with its generated variable table, for each FMU crate's
//! unit tests: every variable readable, every parameter and input writable, and the Rust
//! defaults (used when the model runs without FMI) equal to the XML start values.

use crate::meta::{Causality, Kind};
use crate::Model;

fn settable(c: Causality) -> bool {
    matches!(c, Causality::Parameter | Causality::Input)
}

/// Every variable of the table can be read, and every parameter and input written with
/// its start value.
pub fn every_variable_is_handled<M: Model>() -> Result<(), String> {
    let mut m = M::new();
    for v in M::VARIABLES {
        let (read, wrote) = match v.kind {
            Kind::Real { start, .. } => (m.get_real(v.vr).is_some(), start.is_none_or(|x| m.set_real(v.vr, x))),
            Kind::Integer { start, .. } => (m.get_integer(v.vr).is_some(), start.is_none_or(|x| m.set_integer(v.vr, x))),
            Kind::Boolean { start } => (m.get_boolean(v.vr).is_some(), start.is_none_or(|x| m.set_boolean(v.vr, x))),
            Kind::String { start } => (m.get_string(v.vr).is_some(), start.is_none_or(|x| m.set_string(v.vr, x))),
        };
        if !read {
            return Err(format!("{}: \"{}\" cannot be read", M::MODEL_IDENTIFIER, v.name));
        }
        if settable(v.causality) && !wrote {
            return Err(format!("{}: \"{}\" cannot be written", M::MODEL_IDENTIFIER, v.name));
        }
    }
    Ok(())
}

/// `M::new()` holds the start value of every parameter and input.
pub fn defaults_equal_start_values<M: Model>() -> Result<(), String> {
    let mut m = M::new();
    for v in M::VARIABLES.iter().filter(|v| settable(v.causality)) {
        let same = match v.kind {
            Kind::Real { start, .. } => m.get_real(v.vr) == start,
            Kind::Integer { start, .. } => m.get_integer(v.vr) == start,
            Kind::Boolean { start } => m.get_boolean(v.vr) == start,
            Kind::String { start } => m.get_string(v.vr).as_deref() == start,
        };
        if !same {
            return Err(format!("{}: the Rust default of \"{}\" differs from its start value", M::MODEL_IDENTIFIER, v.name));
        }
    }
    Ok(())
}
