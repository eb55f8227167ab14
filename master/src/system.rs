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
//! 3. the start values, in the order given;
//! 4. `fmi2EnterInitializationMode`, then `fmi2ExitInitializationMode`, unit by unit;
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

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use fmi2_schema::Causality;

use fmi_importer::*;

#[derive(Debug, thiserror::Error)]
pub enum MasterError {
    #[error("{0}")]
    Fmi(#[from] FmiError),
    #[error("no unit named {name:?} (units: {})", known.join(", "))]
    UnknownUnit { name: String, known: Vec<String> },
    #[error("{port:?} is not of the form unit.variable")]
    BadPort { port: String },
    #[error("a unit named {0:?} already exists")]
    DuplicateUnit(String),
    #[error("{port}: causality is {found}, a connection needs {expected} here")]
    WrongCausality { port: String, expected: &'static str, found: String },
    #[error("{from} -> {to}: cannot connect {from_type} to {to_type}")]
    TypeMismatch { from: String, to: String, from_type: &'static str, to_type: &'static str },
    #[error("{0}: String connections are not supported")]
    StringConnection(String),
    #[error("{input} is set by two connections (from {first} and from {second})")]
    InputConnectedTwice { input: String, first: String, second: String },
    #[error("{port}: cannot set a variable of causality {causality} (only parameters, inputs and variables with initial exact or approx)")]
    NotSettable { port: String, causality: String },
    #[error("{port}: {value} is not a valid {expected} value")]
    BadValue { port: String, value: String, expected: &'static str },
    #[error("{port}: a String variable cannot be recorded (only Real, Integer and Boolean)")]
    NotRecordable { port: String },
    #[error("algebraic loop of direct feedthrough: {}", cycle.join(" -> "))]
    AlgebraicLoop { cycle: Vec<String> },
    #[error("{unit}: variable communication step sizes are needed, but the FMU does not declare canHandleVariableCommunicationStepSize")]
    VariableStepUnsupported { unit: String },
    #[error("invalid time grid: {0}")]
    BadTimes(String),
    #[error("{source} ({rows} rows were recorded before the failure)")]
    Failed {
        #[source]
        source: FmiError,
        rows: usize,
        partial: Box<Recording>,
    },
    #[error("{unit}: fmi2DoStep discarded the step from t = {time} by {h}{} ({rows} rows were recorded before)", last_successful.map(|t| format!("; last successful time {t}")).unwrap_or_default())]
    Discarded { unit: String, time: f64, h: f64, last_successful: Option<f64>, rows: usize, partial: Box<Recording> },
}

/// How communication points are spaced.
#[derive(Debug, Clone, PartialEq)]
pub enum StepPlan {
    /// `t_k = start + k h`; the last step is shortened to end at the stop time.
    Fixed(f64),
    /// Piecewise-constant step size: `(from_time, h)` pairs, sorted by time.
    Schedule(Vec<(f64, f64)>),
    /// Each step drawn uniformly from `h (1 ± rel)` with a seeded generator (splitmix64).
    Jitter { h: f64, rel: f64, seed: u64 },
}

impl StepPlan {
    pub fn is_variable(&self) -> bool {
        !matches!(self, StepPlan::Fixed(_))
    }

    /// Refuses non-positive or non-finite steps, an empty or unordered schedule, a jitter
    /// outside `[0, 1)`.
    pub fn validate(&self) -> Result<(), MasterError> {
        let bad = |m: String| Err(MasterError::BadTimes(m));
        match self {
            StepPlan::Fixed(h) if !(h.is_finite() && *h > 0.0) => bad(format!("step {h} must be positive")),
            StepPlan::Schedule(s) if s.is_empty() => bad("empty step schedule".into()),
            StepPlan::Schedule(s) => {
                for w in s.windows(2) {
                    if w[1].0 <= w[0].0 {
                        return bad("step schedule times must increase".into());
                    }
                }
                match s.iter().find(|(_, h)| !(h.is_finite() && *h > 0.0)) {
                    Some((_, h)) => bad(format!("step {h} must be positive")),
                    None => Ok(()),
                }
            }
            StepPlan::Jitter { h, rel, .. } if !(h.is_finite() && *h > 0.0 && (0.0..1.0).contains(rel)) => {
                bad(format!("jitter needs h > 0 and 0 <= rel < 1 (h = {h}, rel = {rel})"))
            }
            _ => Ok(()),
        }
    }
}

struct Stepper {
    plan: StepPlan,
    start: f64,
    stop: f64,
    rng: u64,
}

impl Stepper {
    /// The communication point after `t_k` (the k-th), clamped to the stop time.
    fn next(&mut self, k: u64, t: f64) -> f64 {
        let next = match &self.plan {
            StepPlan::Fixed(h) => self.start + (k + 1) as f64 * h,
            StepPlan::Schedule(s) => {
                let h = s.iter().rev().find(|(from, _)| *from <= t).unwrap_or(&s[0]).1;
                t + h
            }
            StepPlan::Jitter { h, rel, .. } => {
                self.rng = self.rng.wrapping_add(0x9E37_79B9_7F4A_7C15);
                let mut z = self.rng;
                z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                z ^= z >> 31;
                let u = (z >> 11) as f64 / (1u64 << 53) as f64; // [0, 1)
                t + h * (1.0 + rel * (2.0 * u - 1.0))
            }
        };
        let h_nominal = (next - t).abs().max(f64::MIN_POSITIVE);
        // Do not leave a sliver of a step before the stop time.
        if next >= self.stop || self.stop - next < 1e-9 * h_nominal { self.stop } else { next }
    }
}

/// What was recorded: one row per recorded communication point, `time` first.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Column names without `time`, as given (`unit.variable`).
    pub names: Vec<String>,
    /// Row-major: `[t, v_1, ..., v_n]` per row.
    pub data: Vec<f64>,
}

impl Recording {
    pub fn width(&self) -> usize {
        self.names.len() + 1
    }

    pub fn rows(&self) -> usize {
        self.data.len() / self.width()
    }

    pub fn row(&self, i: usize) -> &[f64] {
        let w = self.width();
        &self.data[i * w..(i + 1) * w]
    }

    pub fn time(&self) -> Vec<f64> {
        self.data.chunks_exact(self.width()).map(|r| r[0]).collect()
    }

    pub fn index(&self, name: &str) -> Option<usize> {
        if name == "time" {
            return Some(0);
        }
        self.names.iter().position(|n| n == name).map(|i| i + 1)
    }

    /// A copy of one column (`time` or a recorded name).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.index(name)?;
        Some(self.data.chunks_exact(self.width()).map(|r| r[i]).collect())
    }

    /// Writes `time,<names...>` and one line per row, each number in its shortest form that
    /// reads back to the same f64 (`NaN`, `inf`, `-inf` for the non-finite). Atomic: a reader never sees a half-written file.
    pub fn write_csv(&self, path: &std::path::Path) -> std::io::Result<()> {
        use std::io::Write;
        let header = std::iter::once("time").chain(self.names.iter().map(String::as_str));
        crate::table::write_csv(path, header, |w| {
            let mut buf = ryu::Buffer::new();
            let mut line = Vec::with_capacity(32 * self.width());
            for row in self.data.chunks_exact(self.width()) {
                line.clear();
                crate::table::push_numbers(&mut line, &mut buf, row);
                w.write_all(&line)?;
            }
            Ok(())
        })
    }
}

enum LinkKind {
    Real(RealRef, RealRef),
    Integer(IntegerRef, IntegerRef),
    Boolean(BooleanRef, BooleanRef),
}

impl LinkKind {
    fn get_call(&self) -> Call {
        match self {
            LinkKind::Real(..) => Call::GetReal,
            LinkKind::Integer(..) => Call::GetInteger,
            LinkKind::Boolean(..) => Call::GetBoolean,
        }
    }
    fn set_call(&self) -> Call {
        match self {
            LinkKind::Real(..) => Call::SetReal,
            LinkKind::Integer(..) => Call::SetInteger,
            LinkKind::Boolean(..) => Call::SetBoolean,
        }
    }
}

struct Link {
    from_unit: usize,
    to_unit: usize,
    kind: LinkKind,
    from_index: usize,
    to_index: usize,
    label: String,
}

struct Unit {
    name: String,
    fmu: Fmu,
    inst: Instance,
}

struct Start {
    unit: usize,
    var: VarRef,
    value: Value,
}

struct Probe {
    unit: usize,
    var: VarRef,
}

/// Details of a step that did not return within the time limit.
#[derive(Debug, Clone)]
pub struct HangReport {
    pub unit: String,
    pub time: f64,
    pub limit: Duration,
    /// The FMI function that was called last (`fmi2DoStep` unless the exchange hangs).
    pub function: &'static str,
}

/// Which FMI function the master is calling (see [`Activity`]).
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Call {
    None = 0,
    SetupExperiment,
    SetReal,
    SetInteger,
    SetBoolean,
    SetString,
    EnterInitializationMode,
    ExitInitializationMode,
    GetReal,
    GetInteger,
    GetBoolean,
    DoStep,
    Terminate,
    FreeInstance,
}

impl Call {
    const ALL: [Call; 14] = [
        Call::None,
        Call::SetupExperiment,
        Call::SetReal,
        Call::SetInteger,
        Call::SetBoolean,
        Call::SetString,
        Call::EnterInitializationMode,
        Call::ExitInitializationMode,
        Call::GetReal,
        Call::GetInteger,
        Call::GetBoolean,
        Call::DoStep,
        Call::Terminate,
        Call::FreeInstance,
    ];

    pub fn from_code(code: u32) -> Option<Call> {
        Self::ALL.get(code as usize).copied()
    }

    /// The FMI function's name (`""` for `None`).
    pub fn function(self) -> &'static str {
        match self {
            Call::None => "",
            Call::SetupExperiment => "fmi2SetupExperiment",
            Call::SetReal => "fmi2SetReal",
            Call::SetInteger => "fmi2SetInteger",
            Call::SetBoolean => "fmi2SetBoolean",
            Call::SetString => "fmi2SetString",
            Call::EnterInitializationMode => "fmi2EnterInitializationMode",
            Call::ExitInitializationMode => "fmi2ExitInitializationMode",
            Call::GetReal => "fmi2GetReal",
            Call::GetInteger => "fmi2GetInteger",
            Call::GetBoolean => "fmi2GetBoolean",
            Call::DoStep => "fmi2DoStep",
            Call::Terminate => "fmi2Terminate",
            Call::FreeInstance => "fmi2FreeInstance",
        }
    }
}

/// What the running master is calling: which unit, which function, at which communication
/// point, and how many `fmi2DoStep` calls have returned. Written by the master with relaxed
/// stores before each FMU call (the step counter with a release store after each step; no
/// read-modify-write, no clock), read by the step time limit's watchdog thread, or by a
/// supervising process when it lives in shared memory (`crate::supervise`), to say where an
/// FMU hung or crashed. `#[repr(C)]` and atomics only, so it can live in such memory.
#[repr(C)]
#[derive(Debug, Default)]
pub struct Activity {
    /// Index of the unit being called, in the order the units were added.
    pub unit: AtomicU32,
    /// A [`Call`] code.
    pub call: AtomicU32,
    /// The communication point, as `f64` bits.
    pub time_bits: AtomicU64,
    /// `fmi2DoStep` calls that have returned.
    pub steps: AtomicU64,
}

impl Activity {
    #[inline(always)]
    fn calling(&self, unit: usize, call: Call) {
        self.unit.store(unit as u32, Ordering::Relaxed);
        self.call.store(call as u32, Ordering::Relaxed);
    }

    /// `(unit index, call, time)` as last published.
    pub fn snapshot(&self) -> (usize, Call, f64) {
        (
            self.unit.load(Ordering::Relaxed) as usize,
            Call::from_code(self.call.load(Ordering::Relaxed)).unwrap_or(Call::None),
            f64::from_bits(self.time_bits.load(Ordering::Relaxed)),
        )
    }
}

pub type HangHandler = Arc<dyn Fn(&HangReport) + Send + Sync>;

/// How to run a built [`System`].
pub struct RunConfig<'a> {
    pub start: f64,
    pub stop: f64,
    pub step: StepPlan,
    pub tolerance: Option<f64>,
    /// Record every N-th communication point (1 = all); the last point is always recorded.
    pub record_every: u64,
    /// A single `fmi2DoStep` that takes longer than this is a hang (see [`HangHandler`]).
    pub step_time_limit: Option<Duration>,
    /// Called from a watchdog thread when a step exceeds the limit; the stuck call cannot be
    /// interrupted, so the default handler reports the unit and time and exits the process
    /// with status 124. Result files already written are complete (they are written
    /// atomically).
    pub on_hang: Option<HangHandler>,
    /// Called with the fraction done, about every 1 % of the run.
    pub progress: Option<Box<dyn FnMut(f64) + Send + 'a>>,
    /// Where to publish what is being called (default: a private one, read only by the
    /// watchdog of `step_time_limit`).
    pub activity: Option<&'a Activity>,
    /// Called with each recorded row (`[t, v_1, ..., v_n]`) as soon as it is recorded, so a
    /// supervisor has every row even if the process dies before the run returns.
    pub on_row: Option<RowHook<'a>>,
}

/// See [`RunConfig::on_row`].
pub type RowHook<'a> = Box<dyn FnMut(&[f64]) + Send + 'a>;

impl Default for RunConfig<'_> {
    fn default() -> Self {
        RunConfig {
            start: 0.0,
            stop: 1.0,
            step: StepPlan::Fixed(1e-3),
            tolerance: None,
            record_every: 1,
            step_time_limit: None,
            on_hang: None,
            progress: None,
            activity: None,
            on_row: None,
        }
    }
}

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
    units: Vec<Unit>,
    links: Vec<Link>,
    starts: Vec<Start>,
    probes: Vec<Probe>,
    names: Vec<String>,
    propagation: Propagation,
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
        self.units.push(Unit { name: name.to_string(), fmu: fmu.clone(), inst });
        Ok(self.units.len() - 1)
    }

    /// How connections are propagated at each communication point (default: sequentially).
    pub fn set_propagation(&mut self, propagation: Propagation) {
        self.propagation = propagation;
    }

    pub fn unit_names(&self) -> Vec<&str> {
        self.units.iter().map(|u| u.name.as_str()).collect()
    }

    /// The recorded columns (without `time`), in order.
    pub fn recorded_names(&self) -> &[String] {
        &self.names
    }

    /// Direct access to a unit's instance (for example to set something unusual).
    pub fn instance_mut(&mut self, unit: &str) -> Option<&mut Instance> {
        self.units.iter_mut().find(|u| u.name == unit).map(|u| &mut u.inst)
    }

    /// Resolves `unit.variable` into (unit index, variable index, handle).
    pub fn resolve(&self, port: &str) -> Result<(usize, usize, VarRef), MasterError> {
        let (unit, var) = port.split_once('.').ok_or_else(|| MasterError::BadPort { port: port.into() })?;
        let u = self.units.iter().position(|u| u.name == unit).ok_or_else(|| MasterError::UnknownUnit {
            name: unit.into(),
            known: self.units.iter().map(|u| u.name.clone()).collect(),
        })?;
        let fmu = &self.units[u].fmu;
        let (index, _) = fmu.variable(var).map_err(|e| match e {
            FmiError::UnknownVariable { name, suggestion, .. } => {
                FmiError::UnknownVariable { fmu: unit.to_string(), name, suggestion }
            }
            e => e,
        })?;
        Ok((u, index, fmu.var(var)?))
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

    /// Sets a start value or parameter before initialization.
    pub fn set_start(&mut self, port: &str, value: Value) -> Result<(), MasterError> {
        let (u, i, var) = self.resolve(port)?;
        let sv = &self.units[u].fmu.variables()[i];
        let settable = matches!(sv.causality, Causality::Parameter | Causality::Input)
            || matches!(sv.effective_initial(), Some(fmi2_schema::Initial::Exact | fmi2_schema::Initial::Approx));
        if !settable || sv.variability == fmi2_schema::Variability::Constant {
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

    /// Records a variable (any causality) at every recorded communication point.
    pub fn record(&mut self, port: &str) -> Result<(), MasterError> {
        let (u, _, var) = self.resolve(port)?;
        if let VarRef::String(_) = var {
            return Err(MasterError::NotRecordable { port: port.into() });
        }
        self.probes.push(Probe { unit: u, var });
        self.names.push(port.to_string());
        Ok(())
    }

    /// Records every output of a unit (`unit.*`).
    pub fn record_outputs(&mut self, unit: &str) -> Result<(), MasterError> {
        let u = self.units.iter().position(|x| x.name == unit).ok_or_else(|| MasterError::UnknownUnit {
            name: unit.into(),
            known: self.units.iter().map(|u| u.name.clone()).collect(),
        })?;
        let names: Vec<String> = self.units[u]
            .fmu
            .variables()
            .iter()
            .filter(|v| v.causality == Causality::Output && v.var_type() != Some(fmi2_schema::VarType::String))
            .map(|v| format!("{unit}.{}", v.name))
            .collect();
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
    fn order(&self) -> Result<Vec<usize>, MasterError> {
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

    /// Runs from `cfg.start` to `cfg.stop` and returns what was recorded.
    pub fn run(mut self, mut cfg: RunConfig<'_>) -> Result<Recording, MasterError> {
        if !(cfg.start.is_finite() && cfg.stop.is_finite() && cfg.stop > cfg.start) {
            return Err(MasterError::BadTimes(format!("start {} and stop {}", cfg.start, cfg.stop)));
        }
        cfg.step.validate()?;
        if cfg.step.is_variable()
            && let Some(u) = self.units.iter().find(|u| !u.fmu.co_simulation().can_handle_variable_communication_step_size)
        {
            return Err(MasterError::VariableStepUnsupported { unit: u.name.clone() });
        }
        let order = self.order()?;
        let links: Vec<Link> = {
            let mut slots: Vec<Option<Link>> = std::mem::take(&mut self.links).into_iter().map(Some).collect();
            order.iter().map(|&i| slots[i].take().expect("each once")).collect()
        };

        let own_activity = Activity::default();
        let act: &Activity = cfg.activity.unwrap_or(&own_activity);
        act.time_bits.store(cfg.start.to_bits(), Ordering::Relaxed);
        for (i, u) in self.units.iter_mut().enumerate() {
            act.calling(i, Call::SetupExperiment);
            u.inst.setup_experiment(cfg.tolerance, cfg.start, Some(cfg.stop))?;
        }
        for s in std::mem::take(&mut self.starts) {
            let inst = &mut self.units[s.unit].inst;
            match (s.var, s.value) {
                (VarRef::Real(r), Value::Real(x)) => {
                    act.calling(s.unit, Call::SetReal);
                    inst.set_real(r, x)?
                }
                (VarRef::Integer(r), Value::Integer(i)) => {
                    act.calling(s.unit, Call::SetInteger);
                    inst.set_integer(r, i)?
                }
                (VarRef::Boolean(r), Value::Boolean(b)) => {
                    act.calling(s.unit, Call::SetBoolean);
                    inst.set_boolean(r, b)?
                }
                (VarRef::String(r), Value::String(v)) => {
                    act.calling(s.unit, Call::SetString);
                    inst.set_string(r, &v)?
                }
                _ => unreachable!("checked in set_start"),
            }
        }
        for (i, u) in self.units.iter_mut().enumerate() {
            act.calling(i, Call::EnterInitializationMode);
            u.inst.enter_initialization_mode()?;
        }
        for (i, u) in self.units.iter_mut().enumerate() {
            act.calling(i, Call::ExitInitializationMode);
            u.inst.exit_initialization_mode()?;
        }

        // Recording plan: per unit, one batched call per type; values scattered into the row.
        struct Batch<R> {
            refs: Vec<R>,
            cols: Vec<usize>,
        }
        struct Plan {
            reals: Batch<RealRef>,
            ints: Batch<IntegerRef>,
            bools: Batch<BooleanRef>,
        }
        let mut plans: Vec<Plan> = (0..self.units.len())
            .map(|_| Plan {
                reals: Batch { refs: vec![], cols: vec![] },
                ints: Batch { refs: vec![], cols: vec![] },
                bools: Batch { refs: vec![], cols: vec![] },
            })
            .collect();
        for (c, p) in self.probes.iter().enumerate() {
            let plan = &mut plans[p.unit];
            match p.var {
                VarRef::Real(r) => {
                    plan.reals.refs.push(r);
                    plan.reals.cols.push(c + 1);
                }
                VarRef::Integer(r) => {
                    plan.ints.refs.push(r);
                    plan.ints.cols.push(c + 1);
                }
                VarRef::Boolean(r) => {
                    plan.bools.refs.push(r);
                    plan.bools.cols.push(c + 1);
                }
                VarRef::String(_) => unreachable!("refused in record"),
            }
        }
        let most = plans.iter().map(|p| p.reals.refs.len().max(p.ints.refs.len()).max(p.bools.refs.len())).max().unwrap_or(0);
        let mut rbuf = vec![0.0f64; most];
        let mut ibuf = vec![0i32; most];
        let mut bbuf = vec![false; most];
        let width = self.probes.len() + 1;
        let mut row = vec![0.0f64; width];

        let span = cfg.stop - cfg.start;
        let nominal = match &cfg.step {
            StepPlan::Fixed(h) | StepPlan::Jitter { h, .. } => *h,
            StepPlan::Schedule(s) => s.iter().map(|x| x.1).fold(f64::INFINITY, f64::min),
        };
        let est_steps = (span / nominal).ceil() as u64 + 1;
        let every = cfg.record_every.max(1);
        let est_rows = (est_steps / every + 2) as usize;
        let mut rec = Recording { names: std::mem::take(&mut self.names), data: Vec::with_capacity(est_rows.saturating_mul(width).min(1 << 28)) };

        let mut stepper = Stepper {
            plan: cfg.step.clone(),
            start: cfg.start,
            stop: cfg.stop,
            rng: match cfg.step {
                StepPlan::Jitter { seed, .. } => seed,
                _ => 0,
            },
        };
        let progress_every = (est_steps / 100).max(1);
        let mut progress = cfg.progress.take();

        let mut on_row = cfg.on_row.take();
        // Set when the run is over, so the watchdog stops.
        let finished = (Mutex::new(false), Condvar::new());
        let hang_handler = cfg.on_hang.clone().unwrap_or_else(|| {
            Arc::new(|r: &HangReport| {
                eprintln!(
                    "error: {}: {} from t = {} has not returned after {:?}, the step time limit; stopping",
                    r.unit, r.function, r.time, r.limit
                );
                std::process::exit(124);
            })
        });
        let names: Vec<String> = self.units.iter().map(|u| u.name.clone()).collect();

        let propagation = self.propagation;
        enum Held {
            Real(f64),
            Integer(i32),
            Boolean(bool),
        }
        let mut held: Vec<Held> = Vec::with_capacity(links.len());
        let units = &mut self.units;
        #[allow(clippy::result_large_err)]
        let result = std::thread::scope(|scope| {
            let watchdog = cfg.step_time_limit.map(|limit| {
                let (names, handler, finished) = (&names, hang_handler.clone(), &finished);
                scope.spawn(move || watch(act, finished, limit, names, handler))
            });
            // The error carries the discarding unit, step and last successful time for a discard.
            #[allow(clippy::type_complexity, clippy::result_large_err)]
            let result = (|| -> Result<(), (FmiError, Option<(usize, f64, f64)>)> {
                let mut t = cfg.start;
                let mut k: u64 = 0;
                loop {
                    act.time_bits.store(t.to_bits(), Ordering::Relaxed);
                    let (skip, jacobi) = match (propagation, k) {
                        (Propagation::Sequential, _) | (Propagation::Jacobi, 0) => (false, false),
                        (Propagation::JacobiStartValues, 0) => (true, false),
                        _ => (false, true),
                    };
                    if jacobi {
                        held.clear();
                        for l in &links {
                            let inst = &mut units[l.from_unit].inst;
                            act.calling(l.from_unit, l.kind.get_call());
                            held.push(match l.kind {
                                LinkKind::Real(a, _) => Held::Real(inst.get_real(a).map_err(|e| (e, None))?),
                                LinkKind::Integer(a, _) => Held::Integer(inst.get_integer(a).map_err(|e| (e, None))?),
                                LinkKind::Boolean(a, _) => Held::Boolean(inst.get_boolean(a).map_err(|e| (e, None))?),
                            });
                        }
                        for (l, v) in links.iter().zip(&held) {
                            let inst = &mut units[l.to_unit].inst;
                            act.calling(l.to_unit, l.kind.set_call());
                            match (&l.kind, v) {
                                (LinkKind::Real(_, b), Held::Real(v)) => inst.set_real(*b, *v),
                                (LinkKind::Integer(_, b), Held::Integer(v)) => inst.set_integer(*b, *v),
                                (LinkKind::Boolean(_, b), Held::Boolean(v)) => inst.set_boolean(*b, *v),
                                _ => unreachable!("held in link order"),
                            }
                            .map_err(|e| (e, None))?;
                        }
                    }
                    for l in links.iter().filter(|_| !(skip || jacobi)) {
                        match l.kind {
                            LinkKind::Real(a, b) => {
                                act.calling(l.from_unit, Call::GetReal);
                                let v = units[l.from_unit].inst.get_real(a).map_err(|e| (e, None))?;
                                act.calling(l.to_unit, Call::SetReal);
                                units[l.to_unit].inst.set_real(b, v).map_err(|e| (e, None))?;
                            }
                            LinkKind::Integer(a, b) => {
                                act.calling(l.from_unit, Call::GetInteger);
                                let v = units[l.from_unit].inst.get_integer(a).map_err(|e| (e, None))?;
                                act.calling(l.to_unit, Call::SetInteger);
                                units[l.to_unit].inst.set_integer(b, v).map_err(|e| (e, None))?;
                            }
                            LinkKind::Boolean(a, b) => {
                                act.calling(l.from_unit, Call::GetBoolean);
                                let v = units[l.from_unit].inst.get_boolean(a).map_err(|e| (e, None))?;
                                act.calling(l.to_unit, Call::SetBoolean);
                                units[l.to_unit].inst.set_boolean(b, v).map_err(|e| (e, None))?;
                            }
                        }
                    }
                    let last = t >= cfg.stop;
                    if k.is_multiple_of(every) || last {
                        row[0] = t;
                        for (u, plan) in plans.iter().enumerate() {
                            let inst = &mut units[u].inst;
                            let n = plan.reals.refs.len();
                            if n > 0 {
                                act.calling(u, Call::GetReal);
                                inst.get_reals(&plan.reals.refs, &mut rbuf[..n]).map_err(|e| (e, None))?;
                                for (c, v) in plan.reals.cols.iter().zip(&rbuf[..n]) {
                                    row[*c] = *v;
                                }
                            }
                            let n = plan.ints.refs.len();
                            if n > 0 {
                                act.calling(u, Call::GetInteger);
                                inst.get_integers(&plan.ints.refs, &mut ibuf[..n]).map_err(|e| (e, None))?;
                                for (c, v) in plan.ints.cols.iter().zip(&ibuf[..n]) {
                                    row[*c] = *v as f64;
                                }
                            }
                            let n = plan.bools.refs.len();
                            if n > 0 {
                                act.calling(u, Call::GetBoolean);
                                inst.get_booleans(&plan.bools.refs, &mut bbuf[..n]).map_err(|e| (e, None))?;
                                for (c, v) in plan.bools.cols.iter().zip(&bbuf[..n]) {
                                    row[*c] = if *v { 1.0 } else { 0.0 };
                                }
                            }
                        }
                        rec.data.extend_from_slice(&row);
                        if let Some(f) = on_row.as_mut() {
                            f(&row);
                        }
                    }
                    if last {
                        return Ok(());
                    }
                    let next = stepper.next(k, t);
                    let h = next - t;
                    for (i, u) in units.iter_mut().enumerate() {
                        act.calling(i, Call::DoStep);
                        let s = u.inst.do_step(t, h, true).map_err(|e| (e, None))?;
                        // One writer: a load and a store, not a locked increment.
                        act.steps.store(act.steps.load(Ordering::Relaxed) + 1, Ordering::Release);
                        if s == StepStatus::Discard {
                            let last_ok = u.inst.last_successful_time().ok();
                            return Err((
                                FmiError::Status {
                                    instance: u.name.clone(),
                                    function: "fmi2DoStep",
                                    status: ReturnedStatus::Known(fmi2_types::fmi2Status::fmi2Discard),
                                    time: Some(t),
                                    messages: u.inst.recent_messages(),
                                },
                                Some((i, h, last_ok.unwrap_or(f64::NAN))),
                            ));
                        }
                    }
                    t = next;
                    k += 1;
                    if let Some(p) = progress.as_mut()
                        && k.is_multiple_of(progress_every)
                    {
                        p(((t - cfg.start) / span).min(1.0));
                    }
                }
            })();

            *finished.0.lock().unwrap_or_else(|p| p.into_inner()) = true;
            finished.1.notify_all();
            if let Some(w) = watchdog {
                let _ = w.join();
            }
            result
        });
        match result {
            Ok(()) => {
                for (i, u) in units.iter_mut().enumerate() {
                    act.calling(i, Call::Terminate);
                    u.inst.terminate()?;
                }
                // Freed here, one by one, so a crash in fmi2FreeInstance is attributed.
                for (i, u) in std::mem::take(units).into_iter().enumerate() {
                    act.calling(i, Call::FreeInstance);
                    drop(u);
                }
                if let Some(p) = progress.as_mut() {
                    p(1.0);
                }
                Ok(rec)
            }
            Err((source, discard)) => {
                let rows = rec.rows();
                let err = match discard {
                    Some((i, h, last)) => MasterError::Discarded {
                        unit: units[i].name.clone(),
                        time: units[i].inst.time(),
                        h,
                        last_successful: if last.is_nan() { None } else { Some(last) },
                        rows,
                        partial: Box::new(rec),
                    },
                    None => MasterError::Failed { source, rows, partial: Box::new(rec) },
                };
                for (i, u) in std::mem::take(units).into_iter().enumerate() {
                    act.calling(i, Call::FreeInstance);
                    drop(u);
                }
                Err(err)
            }
        }
    }
}

fn watch(act: &Activity, finished: &(Mutex<bool>, Condvar), limit: Duration, names: &[String], handler: HangHandler) {
    let tick = (limit / 4).max(Duration::from_millis(1));
    let mut seen = act.steps.load(Ordering::Acquire);
    let mut since = Instant::now();
    let (lock, cv) = finished;
    let mut done = lock.lock().unwrap_or_else(|p| p.into_inner());
    loop {
        if *done {
            return;
        }
        let (d, _) = cv.wait_timeout(done, tick).unwrap_or_else(|p| p.into_inner());
        done = d;
        if *done {
            return;
        }
        let now = act.steps.load(Ordering::Acquire);
        if now != seen {
            seen = now;
            since = Instant::now();
        } else if since.elapsed() > limit {
            let (unit, call, time) = act.snapshot();
            let unit = names.get(unit).cloned().unwrap_or_default();
            handler(&HangReport { unit, time, limit, function: call.function() });
            return;
        }
    }
}
