//! A co-simulation master for N FMUs.
//!
//! Units are FMU instances with names; connections join an output of one unit to an input of
//! another by name (`"ident.u" -> "plant.u"`); start values and parameters are set by name.
//! All names are resolved once, when the system is built; the stepping loop works on typed
//! value references and preallocated buffers only.
//!
//! # Calling sequence (what a loop that must reproduce these results has to do)
//!
//! 1. `fmi2Instantiate` every unit, in the order they were added;
//! 2. `fmi2SetupExperiment(tolerance, start, stop)` on every unit;
//! 3. on each FMI 3.0 unit with structural parameters among its start values:
//!    `fmi3EnterConfigurationMode`, `fmi3SetUInt64` of each in the order given,
//!    `fmi3ExitConfigurationMode`; then the other start values, in the order given;
//! 4. `fmi2EnterInitializationMode` on every unit, then `fmi2ExitInitializationMode` on every
//!    unit, each in file order; then, for each recorded FMI 3.0 array sized by structural
//!    parameters, `fmi3GetUInt64` of each (its columns follow the values read);
//! 5. at every communication point `t_k` (including `t_0` and the final one):
//!    propagate the connections in dependency order (get the output, set the input), then
//!    record; then, unless `t_k` is the stop time, `fmi2DoStep(t_k, h_k, fmi2True)` on every
//!    unit in the order they were added;
//! 6. `fmi2Terminate` on every unit, then free.
//!
//! Time grid of a fixed step `h`: `t_k = start + k * h` (computed from `k`, not accumulated),
//! except that a point at or past the stop time, or within `1e-9 h` of it, is the stop time
//! itself; `h_k = t_{k+1} - t_k`.
//!
//! Dependency order: a connection whose source output depends directly (ModelStructure
//! `Outputs` dependencies; none declared means all inputs) on an input that another connection
//! sets is propagated after that connection. For the servo loop this is `plant.x -> ident.x`
//! before `ident.u -> plant.u`: set x, read u, set the plant's u, then step both. A cycle of
//! direct dependencies is an algebraic loop and is refused. (That is the default,
//! [`Propagation::Sequential`]; the Jacobi modes reproduce SSP masters that read every output
//! before setting any input, see [`Propagation`].)
//!
//! This module builds a [`System`]; [`crate::run`] runs it, phase by phase.

use fmi_description::Causality;
use fmi_importer::*;

pub use crate::error::MasterError;
use crate::wiring::{Link, LinkKind, MAX_RECORDED_ELEMENTS, Probe, Probed, SizedArray, Start, StructuralStart, Unit};

/// How connection values reach the inputs at a communication point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Propagation {
    /// In dependency order (the module notes): an output is read after the inputs it depends
    /// on directly were set at the same point.
    #[default]
    Sequential,
    /// Every connected output is read right after the step to this point, before any input is
    /// set here ("Jacobi"), so an output with direct feedthrough passes on the value computed
    /// with the previous point's inputs: a one-step delay through that path. At the start time
    /// the connections are propagated sequentially (as an initialization that iterates them
    /// would). What ecos does.
    Jacobi,
    /// As `Jacobi`, but nothing is propagated at the start time: the inputs keep their start
    /// values for the first step. What fmpy's `simulate_ssp` does (its connector values start
    /// at 0).
    JacobiStartValues,
}

/// Units, connections, start values and recorded variables, ready to run.
#[derive(Default)]
pub struct System {
    pub(crate) units: Vec<Unit>,
    pub(crate) links: Vec<Link>,
    pub(crate) starts: Vec<Start>,
    /// Set in Configuration Mode, before the other start values.
    pub(crate) structural: Vec<StructuralStart>,
    pub(crate) probes: Vec<Probe>,
    pub(crate) names: Vec<String>,
    /// Recorded arrays whose sizes the units give after initialization.
    pub(crate) sized: Vec<SizedArray>,
    pub(crate) propagation: Propagation,
}

fn causality_name(c: Causality) -> String {
    format!("{c:?}").to_lowercase()
}

impl System {
    pub fn new() -> Self {
        Self::default()
    }

    /// Instantiates `fmu` as a unit named `name`.
    pub fn add_unit(&mut self, name: &str, fmu: &Fmu) -> Result<usize, MasterError> {
        self.add_unit_with(name, fmu, &InstanceOptions::default())
    }

    pub fn add_unit_with(&mut self, name: &str, fmu: &Fmu, opts: &InstanceOptions) -> Result<usize, MasterError> {
        if self.units.iter().any(|u| u.name == name) {
            return Err(MasterError::DuplicateUnit(name.into()));
        }
        let inst = fmu.instantiate_with(name, opts)?;
        self.units.push(Unit { name: name.to_string(), fmu: fmu.clone(), inst, me: None, terminated: None });
        Ok(self.units.len() - 1)
    }

    /// How connections are propagated at each communication point (default: sequentially).
    pub fn set_propagation(&mut self, propagation: Propagation) {
        self.propagation = propagation;
    }

    pub fn unit_names(&self) -> Vec<&str> {
        self.units.iter().map(|u| u.name.as_str()).collect()
    }

    /// The recorded columns (without `time`), in order. Before a run, an FMI 3.0 array sized
    /// by a structural parameter has none yet: its columns are known once the units are
    /// initialized, and [`RowHook::columns`](crate::RowHook::columns) gives them all.
    pub fn recorded_names(&self) -> &[String] {
        &self.names
    }

    /// Direct access to a unit's instance (for example to set something unusual).
    pub fn instance_mut(&mut self, unit: &str) -> Option<&mut Instance> {
        self.units.iter_mut().find(|u| u.name == unit).map(|u| &mut u.inst)
    }

    /// Resolves `unit.variable` into (unit index, variable index, handle).
    pub fn resolve(&self, port: &str) -> Result<(usize, usize, VarRef), MasterError> {
        let (u, index, var) = self.locate(port)?;
        Ok((u, index, self.units[u].fmu.var(var)?))
    }

    /// The unit index, the variable index and the variable's name of `unit.variable`.
    fn locate<'p>(&self, port: &'p str) -> Result<(usize, usize, &'p str), MasterError> {
        let (unit, var) = port.split_once('.').ok_or_else(|| MasterError::BadPort { port: port.into() })?;
        let u = self
            .units
            .iter()
            .position(|u| u.name == unit)
            .ok_or_else(|| MasterError::UnknownUnit { name: unit.into(), known: self.units.iter().map(|u| u.name.clone()).collect() })?;
        let (index, _) = self.units[u].fmu.variable(var).map_err(|e| match e {
            FmiError::UnknownVariable { name, suggestion, .. } => FmiError::UnknownVariable { fmu: unit.to_string(), name, suggestion },
            e => e,
        })?;
        Ok((u, index, var))
    }

    fn causality(&self, unit: usize, index: usize) -> Causality {
        self.units[unit].fmu.variables()[index].causality
    }

    /// Connects an output to an input: `connect("ident.u", "plant.u")`.
    pub fn connect(&mut self, from: &str, to: &str) -> Result<(), MasterError> {
        let (fu, fi, fv) = self.resolve(from)?;
        let (tu, ti, tv) = self.resolve(to)?;
        let fc = self.causality(fu, fi);
        if fc != Causality::Output {
            return Err(MasterError::WrongCausality { port: from.into(), expected: "output", found: causality_name(fc) });
        }
        let tc = self.causality(tu, ti);
        if tc != Causality::Input {
            return Err(MasterError::WrongCausality { port: to.into(), expected: "input", found: causality_name(tc) });
        }
        let kind = match (fv, tv) {
            (VarRef::Real(a), VarRef::Real(b)) => LinkKind::Real(a, b),
            (VarRef::Integer(a), VarRef::Integer(b)) => LinkKind::Integer(a, b),
            (VarRef::Boolean(a), VarRef::Boolean(b)) => LinkKind::Boolean(a, b),
            (VarRef::String(_), VarRef::String(_)) => return Err(MasterError::StringConnection(format!("{from} -> {to}"))),
            _ => {
                return Err(MasterError::TypeMismatch {
                    from: from.into(),
                    to: to.into(),
                    from_type: fv.type_name(),
                    to_type: tv.type_name(),
                });
            }
        };
        if let Some(other) = self.links.iter().find(|l| l.to_unit == tu && l.to_index == ti) {
            return Err(MasterError::InputConnectedTwice {
                input: to.into(),
                first: other.label.split(" -> ").next().unwrap_or("").into(),
                second: from.into(),
            });
        }
        self.links.push(Link { from_unit: fu, to_unit: tu, kind, from_index: fi, to_index: ti, label: format!("{from} -> {to}") });
        Ok(())
    }

    /// Sets a start value or parameter before initialization. An FMI 3.0 `UInt64`
    /// structural parameter (which sizes arrays) is set in Configuration Mode, entered and
    /// left before the other start values are set.
    pub fn set_start(&mut self, port: &str, value: Value) -> Result<(), MasterError> {
        let (u, i, name) = self.locate(port)?;
        let sv = &self.units[u].fmu.variables()[i];
        if sv.causality == Causality::StructuralParameter {
            return self.set_structural(port, u, name, value);
        }
        let var = self.units[u].fmu.var(name)?;
        let settable = matches!(sv.causality, Causality::Parameter | Causality::Input)
            || matches!(sv.effective_initial(), Some(fmi_description::Initial::Exact | fmi_description::Initial::Approx));
        if !settable || sv.variability == fmi_description::Variability::Constant {
            return Err(MasterError::NotSettable { port: port.into(), causality: causality_name(sv.causality) });
        }
        let bad = |expected| MasterError::BadValue { port: port.into(), value: value.to_string(), expected };
        let value = match (var, &value) {
            (VarRef::Real(_), Value::Real(x)) => Value::Real(*x),
            (VarRef::Real(_), Value::Integer(i)) => Value::Real(*i as f64),
            (VarRef::Integer(_), Value::Integer(i)) => Value::Integer(*i),
            (VarRef::Boolean(_), Value::Boolean(b)) => Value::Boolean(*b),
            (VarRef::String(_), Value::String(s)) => Value::String(s.clone()),
            (v, _) => return Err(bad(v.type_name())),
        };
        self.starts.push(Start { unit: u, var, value });
        Ok(())
    }

    /// A structural parameter's value: a `UInt64` (the type FMI 3.0 sizes arrays by; the
    /// master sets no other), from a whole number of at least 0.
    fn set_structural(&mut self, port: &str, u: usize, name: &str, value: Value) -> Result<(), MasterError> {
        let var = self.units[u].fmu.uint64(name).map_err(|_| MasterError::StructuralNotUInt64 {
            port: port.into(),
            found: self.units[u].fmu.variables().iter().find(|v| v.name == name).map(|v| v.type_text()).unwrap_or_default(),
        })?;
        // Integers beyond i32 reach here as Real (see the experiment reader); any whole
        // number up to 2^53 is exact in one.
        let whole = match value {
            Value::Integer(i) => u64::try_from(i).ok(),
            Value::Real(x) if x >= 0.0 && x.fract() == 0.0 && x <= 9_007_199_254_740_992.0 => Some(x as u64),
            _ => None,
        };
        let value = whole.ok_or_else(|| MasterError::BadValue {
            port: port.into(),
            value: value.to_string(),
            expected: "UInt64 (a whole number, 0 or more)",
        })?;
        self.structural.retain(|s| !(s.unit == u && s.var == var));
        self.structural.push(StructuralStart { unit: u, var, value });
        Ok(())
    }

    /// Records a variable (any causality) at every recorded communication point: a scalar
    /// as the column `port`, an FMI 3.0 `Float64` array as one column per element,
    /// `port[i]` (`port[i,j]` for two dimensions, ...; indices from 1, row-major). An array
    /// sized by structural parameters gets its columns once the units are initialized, from
    /// the sizes the unit then reports (see [`crate::RowHook::columns`]).
    pub fn record(&mut self, port: &str) -> Result<(), MasterError> {
        let (u, index, name) = self.locate(port)?;
        let fmu = &self.units[u].fmu;
        if fmu.variables()[index].is_array() {
            let shape = fmu.real_array_shape(name)?;
            let Some(dims) = shape.fixed_dims() else {
                let (probe, column) = (self.probes.len(), self.names.len());
                let len0 = RealArrayRef { vr: shape.vr, len: 0 };
                self.sized.push(SizedArray { unit: u, probe, column, port: port.into(), shape });
                self.probes.push(Probe { unit: u, var: Probed::RealArray(len0) });
                return Ok(());
            };
            let (array, _) = fmu.real_array(name)?;
            if array.len == 0 || array.len > MAX_RECORDED_ELEMENTS {
                return Err(MasterError::ArrayNotRecordable { port: port.into(), elements: array.len, sized_by: String::new() });
            }
            self.names.extend(element_names(port, &dims));
            self.probes.push(Probe { unit: u, var: Probed::RealArray(array) });
            return Ok(());
        }
        let var = fmu.var(name)?;
        if let VarRef::String(_) = var {
            return Err(MasterError::NotRecordable { port: port.into() });
        }
        self.probes.push(Probe { unit: u, var: Probed::Scalar(var) });
        self.names.push(port.to_string());
        Ok(())
    }

    /// Gives each array sized by structural parameters the sizes its (initialized) unit
    /// reports: its probe's length, and its columns among the names. Refuses a size of 0 or
    /// of more than [`MAX_RECORDED_ELEMENTS`] elements, naming the parameters' values.
    pub(crate) fn resolve_sizes(&mut self, act: &crate::Activity) -> Result<(), MasterError> {
        // Last first: splicing columns in leaves those of the arrays before in place.
        for s in std::mem::take(&mut self.sized).into_iter().rev() {
            act.calling(s.unit, crate::activity::Call::GetUInt64);
            let (array, dims) = self.units[s.unit].inst.real_array(&s.shape)?;
            if array.len == 0 || array.len > MAX_RECORDED_ELEMENTS {
                let unit = &self.units[s.unit].name;
                let mut values: Vec<String> = Vec::new();
                for (d, n) in s.shape.dims.iter().zip(&dims) {
                    if let ArrayDimension::Parameter { name, .. } = d {
                        let value = format!("{unit}.{name} = {n}");
                        if !values.contains(&value) {
                            values.push(value);
                        }
                    }
                }
                let sized_by = format!(" (its size: {} after initialization)", values.join(", "));
                return Err(MasterError::ArrayNotRecordable { port: s.port, elements: array.len, sized_by });
            }
            self.probes[s.probe].var = Probed::RealArray(array);
            self.names.splice(s.column..s.column, element_names(&s.port, &dims));
        }
        Ok(())
    }

    /// Records every output of a unit (`unit.*`).
    pub fn record_outputs(&mut self, unit: &str) -> Result<(), MasterError> {
        let u = self
            .units
            .iter()
            .position(|x| x.name == unit)
            .ok_or_else(|| MasterError::UnknownUnit { name: unit.into(), known: self.units.iter().map(|u| u.name.clone()).collect() })?;
        let names: Vec<String> = recordable_outputs(&self.units[u].fmu).map(|v| format!("{unit}.{v}")).collect();
        for n in names {
            self.record(&n)?;
        }
        Ok(())
    }

    /// The connections in the order they are propagated, as `from -> to` labels.
    pub fn propagation_order(&self) -> Result<Vec<String>, MasterError> {
        Ok(self.order()?.into_iter().map(|i| self.links[i].label.clone()).collect())
    }

    /// Topological order of the links: link `a` before link `b` when `b`'s source output
    /// depends directly on the input that `a` sets. Ties keep the order of declaration.
    pub(crate) fn order(&self) -> Result<Vec<usize>, MasterError> {
        let n = self.links.len();
        let mut preds: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (b, lb) in self.links.iter().enumerate() {
            let fmu = &self.units[lb.from_unit].fmu;
            for (a, la) in self.links.iter().enumerate() {
                if la.to_unit == lb.from_unit && fmu.depends_on(lb.from_index, la.to_index) {
                    preds[b].push(a);
                }
            }
        }
        let mut done = vec![false; n];
        let mut order = Vec::with_capacity(n);
        while order.len() < n {
            let next = (0..n).find(|&i| !done[i] && preds[i].iter().all(|&p| done[p]));
            match next {
                Some(i) => {
                    done[i] = true;
                    order.push(i);
                }
                None => {
                    // Walk predecessors among the remaining links until one repeats.
                    let mut path = vec![(0..n).find(|&i| !done[i]).expect("remaining")];
                    loop {
                        let last = *path.last().expect("non-empty");
                        let p = preds[last].iter().copied().find(|&p| !done[p]).expect("blocked link has a pending predecessor");
                        if let Some(pos) = path.iter().position(|&x| x == p) {
                            let mut cycle: Vec<String> = path[pos..].iter().rev().map(|&i| self.links[i].label.clone()).collect();
                            cycle.push(cycle[0].clone());
                            return Err(MasterError::AlgebraicLoop { cycle });
                        }
                        path.push(p);
                    }
                }
            }
        }
        Ok(order)
    }
}

/// The column names of an array's elements, row-major: `port[1]`, `port[2]`, ... for one
/// dimension, `port[1,1]`, `port[1,2]`, ... for two.
fn element_names(port: &str, dims: &[usize]) -> Vec<String> {
    let len: usize = dims.iter().product();
    (0..len)
        .map(|flat| {
            let mut rest = flat;
            let mut index: Vec<String> = dims
                .iter()
                .rev()
                .map(|&d| {
                    let i = rest % d;
                    rest /= d;
                    (i + 1).to_string()
                })
                .collect();
            index.reverse();
            format!("{port}[{}]", index.join(","))
        })
        .collect()
}

/// The outputs `unit.*` records: every scalar output but strings (FMI 3.0 arrays, whose
/// elements are scalars of their own in this project's FMUs, and FMI 3.0 types without an
/// FMI 2.0 counterpart are left out; [`System::record`] records an array named on its own).
pub(crate) fn recordable_outputs(fmu: &Fmu) -> impl Iterator<Item = &str> {
    fmu.variables()
        .iter()
        .filter(|v| v.causality == Causality::Output && v.var_type().is_some_and(|t| t != fmi_description::VarType::String))
        .filter(|v| v.not_scalar_fmi2().is_none())
        .map(|v| v.name.as_str())
}

#[cfg(test)]
mod tests {
    use super::element_names;

    #[test]
    fn element_names_count_from_one_in_row_major_order() {
        assert_eq!(element_names("u.a", &[3]), ["u.a[1]", "u.a[2]", "u.a[3]"]);
        assert_eq!(element_names("u.m", &[2, 3]), ["u.m[1,1]", "u.m[1,2]", "u.m[1,3]", "u.m[2,1]", "u.m[2,2]", "u.m[2,3]"]);
        assert_eq!(element_names("u.c", &[2, 1, 2]), ["u.c[1,1,1]", "u.c[1,1,2]", "u.c[2,1,1]", "u.c[2,1,2]"]);
        assert!(element_names("u.e", &[2, 0]).is_empty());
    }
}
