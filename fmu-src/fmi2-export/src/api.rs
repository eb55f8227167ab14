//! The generic bodies of the exported functions. Each checks its pointers and the state
//! machine, runs inside `catch_unwind`, and reports every refusal through the logger.
//!
//! Every `pub unsafe fn` here is the body of the FMI 2.0 function of the same name, and its
//! safety contract is that function's in the standard: `c` is an instance returned by this
//! library's `fmi2Instantiate`, and every array pointer is valid for the length passed with
//! it. What can be checked (null pointers, foreign instances) is.
#![allow(clippy::missing_safety_doc)]

use std::ffi::{CStr, CString, c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::slice;

use fmi2_types::fmi2Status::*;
use fmi2_types::*;

use crate::Model;
use crate::instance::{CallResult, Fail, Instance, State, allowed, magic_for, refuse};
use crate::logger::Logger;
use crate::meta::BaseType;
use crate::snapshot::Snapshot;

fn status(s: fmi2Status) -> c_int {
    s as c_int
}

/// How every logged panic begins after the function's name: `"{function}: internal error (panic: {message})..."`.
/// Tests search the log for it to see a panic that the boundary turned into `fmi2Error`.
pub const PANIC_MARK: &str = "internal error (panic: ";

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// Resolves `c` to one of our instances of `M`, or `None` for a null or foreign pointer.
///
/// SAFETY: `c` is null or a pointer the importer received from `fmi2Instantiate` of this
/// library (anything else is undefined behaviour in FMI; the magic check catches the
/// common mistakes, such as passing another FMU's instance).
unsafe fn instance<'a, M: Model>(c: fmi2Component) -> Option<&'a mut Instance<M>> {
    if c.is_null() || !(c as usize).is_multiple_of(std::mem::align_of::<Instance<M>>()) {
        return None;
    }
    let instance = unsafe { &mut *(c as *mut Instance<M>) };
    (instance.magic == magic_for(M::GUID)).then_some(instance)
}

/// The frame of every call on an instance.
unsafe fn call<M: Model>(c: fmi2Component, function: &'static str, states: u8, body: impl FnOnce(&mut Instance<M>) -> CallResult) -> c_int {
    let Some(instance) = (unsafe { instance::<M>(c) }) else {
        return status(fmi2Error);
    };
    instance.logger.call(function);
    if states & instance.clock.state.bit() == 0 {
        instance.logger.error(&format!("{function}: not allowed in state {}", instance.clock.state.name()));
        return status(fmi2Error);
    }
    let outcome = catch_unwind(AssertUnwindSafe(|| body(&mut *instance)));
    match outcome {
        Ok(Ok(s)) => status(s),
        Ok(Err(Fail::Refused(message))) => {
            instance.logger.error(&format!("{function}: {message}"));
            status(fmi2Error)
        }
        Ok(Err(Fail::Failed(message))) => {
            instance.logger.error(&format!("{function}: {message}; the instance is now in the error state"));
            instance.clock.state = State::Error;
            status(fmi2Error)
        }
        Err(payload) => {
            instance
                .logger
                .error(&format!("{function}: {PANIC_MARK}{}); the instance is now in the error state", panic_message(payload.as_ref())));
            instance.clock.state = State::Error;
            status(fmi2Error)
        }
    }
}

/// Borrows `n` elements from a C array, refusing null unless `n == 0`.
unsafe fn array<'a, T>(ptr: *const T, n: usize, what: &str) -> Result<&'a [T], Fail> {
    if n == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return refuse(format!("{what} is NULL but {n} elements were announced"));
    }
    Ok(unsafe { slice::from_raw_parts(ptr, n) })
}

unsafe fn array_mut<'a, T>(ptr: *mut T, n: usize, what: &str) -> Result<&'a mut [T], Fail> {
    if n == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return refuse(format!("{what} is NULL but {n} elements were announced"));
    }
    Ok(unsafe { slice::from_raw_parts_mut(ptr, n) })
}

unsafe fn out<'a, T>(ptr: *mut T, what: &str) -> Result<&'a mut T, Fail> {
    if ptr.is_null() {
        return refuse(format!("{what} is NULL"));
    }
    Ok(unsafe { &mut *ptr })
}

unsafe fn c_str<'a>(ptr: fmi2String) -> Option<&'a str> {
    if ptr.is_null() { None } else { unsafe { CStr::from_ptr(ptr) }.to_str().ok() }
}

fn internal(function: &str, name: &str) -> Fail {
    Fail::Failed(format!("internal error: the model does not handle \"{name}\" in {function}"))
}

pub fn get_types_platform() -> *const c_char {
    TYPES_PLATFORM.as_ptr() as *const c_char
}

pub fn get_version() -> *const c_char {
    VERSION.as_ptr() as *const c_char
}

pub unsafe fn set_debug_logging<M: Model>(c: fmi2Component, on: fmi2Boolean, n: usize, categories: *const fmi2String) -> c_int {
    unsafe {
        call::<M>(c, "fmi2SetDebugLogging", allowed::ANY, |inst| {
            let raw = array(categories, n, "categories")?;
            let mut names = Vec::with_capacity(n);
            for (i, &p) in raw.iter().enumerate() {
                match c_str(p) {
                    Some(s) => names.push(s),
                    None => return refuse(format!("category {i} is NULL or not UTF-8")),
                }
            }
            inst.logger.set_debug_logging(on != fmi2False, &names).map_err(Fail::Refused)?;
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn instantiate<M: Model>(
    name: fmi2String,
    kind: fmi2Type,
    guid: fmi2String,
    resources: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    let functions = unsafe { *functions };
    let name_c = if name.is_null() { c"?" } else { unsafe { CStr::from_ptr(name) } };
    let logger = Logger::new(functions.logger, functions.componentEnvironment, name_c, M::LOG_CATEGORIES, logging_on != fmi2False);
    let result = catch_unwind(AssertUnwindSafe(|| -> Result<Box<Instance<M>>, String> {
        if name.is_null() || name_c.to_bytes().is_empty() {
            return Err("fmi2Instantiate: instanceName is NULL or empty".into());
        }
        if kind != fmi2CoSimulation {
            return Err(format!("fmi2Instantiate: {} supports only fmi2CoSimulation (fmuType {kind} requested)", M::MODEL_IDENTIFIER));
        }
        let guid = unsafe { c_str(guid) };
        if guid != Some(M::GUID) {
            return Err(format!(
                "fmi2Instantiate: GUID mismatch: this binary is {} but {} was given (a modelDescription.xml of another build?)",
                M::GUID,
                guid.map_or("NULL".to_string(), |g| format!("\"{g}\""))
            ));
        }
        let instance = Instance::<M>::new(logger.clone())?;
        match unsafe { c_str(resources) } {
            Some(uri) if uri.starts_with("file:") => {}
            Some(uri) => instance.logger.warning(&format!(
                "fmi2Instantiate: fmuResourceLocation \"{uri}\" is not a file URI; this FMU needs no resources, so it is ignored"
            )),
            None => {}
        }
        instance.logger.call("fmi2Instantiate");
        Ok(Box::new(instance))
    }));
    match result {
        Ok(Ok(instance)) => Box::into_raw(instance) as fmi2Component,
        Ok(Err(message)) => {
            logger.error(&message);
            std::ptr::null_mut()
        }
        Err(payload) => {
            logger.error(&format!("fmi2Instantiate: {PANIC_MARK}{})", panic_message(payload.as_ref())));
            std::ptr::null_mut()
        }
    }
}

pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    let Some(instance) = (unsafe { instance::<M>(c) }) else { return };
    instance.logger.call("fmi2FreeInstance");
    // SAFETY: the pointer came from Box::into_raw in instantiate; Drop clears the magic
    // first thing after this, so a double free of a still-mapped block is caught.
    let boxed = unsafe { Box::from_raw(instance as *mut Instance<M>) };
    let _ = catch_unwind(AssertUnwindSafe(move || drop(boxed)));
}

pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    _tolerance_defined: fmi2Boolean,
    _tolerance: fmi2Real,
    start: fmi2Real,
    stop_defined: fmi2Boolean,
    stop: fmi2Real,
) -> c_int {
    unsafe {
        call::<M>(c, "fmi2SetupExperiment", allowed::INSTANTIATED, |inst| {
            if !start.is_finite() {
                return refuse(format!("startTime {start} is not finite"));
            }
            let stop_time = if stop_defined != fmi2False {
                if !stop.is_finite() || stop < start {
                    return refuse(format!("stopTime {stop} is not finite or before startTime {start}"));
                }
                Some(stop)
            } else {
                None
            };
            inst.clock.start_time = start;
            inst.clock.time = start;
            inst.clock.stop_time = stop_time;
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn enter_initialization_mode<M: Model>(c: fmi2Component) -> c_int {
    unsafe {
        call::<M>(c, "fmi2EnterInitializationMode", allowed::INSTANTIATED, |inst| {
            let start = inst.clock.start_time;
            inst.model.enter_initialization(start, &inst.logger).map_err(Fail::Refused)?;
            inst.clock.state = State::InitializationMode;
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn exit_initialization_mode<M: Model>(c: fmi2Component) -> c_int {
    unsafe {
        call::<M>(c, "fmi2ExitInitializationMode", allowed::INIT, |inst| {
            inst.model.exit_initialization(&inst.logger).map_err(Fail::Refused)?;
            inst.clock.state = State::StepComplete;
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn terminate<M: Model>(c: fmi2Component) -> c_int {
    unsafe {
        call::<M>(c, "fmi2Terminate", allowed::TERMINATE, |inst| {
            inst.clock.state = State::Terminated;
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn reset<M: Model>(c: fmi2Component) -> c_int {
    unsafe {
        call::<M>(c, "fmi2Reset", allowed::ANY, |inst| {
            inst.reset().map_err(Fail::Failed)?;
            Ok(fmi2OK)
        })
    }
}

/// The shared body of the four getters.
unsafe fn get<M: Model, T>(
    c: fmi2Component,
    function: &'static str,
    ty: BaseType,
    vr: *const fmi2ValueReference,
    n: usize,
    values: *mut T,
    mut read: impl FnMut(&mut Instance<M>, u32) -> Option<T>,
) -> c_int {
    unsafe {
        call::<M>(c, function, allowed::GET, |inst| {
            let refs = array(vr, n, "vr")?;
            let values = array_mut(values, n, "value")?;
            for (&r, slot) in refs.iter().zip(values.iter_mut()) {
                let v = inst.variable(ty, r)?;
                *slot = read(inst, r).ok_or_else(|| internal(function, v.name))?;
            }
            Ok(fmi2OK)
        })
    }
}

/// As [`get`], but every value reference is checked first and the model answers the batch
/// ([`Model::get_reals`]): the call a master makes at every step.
pub unsafe fn get_real<M: Model>(c: fmi2Component, vr: *const u32, n: usize, v: *mut f64) -> c_int {
    unsafe {
        call::<M>(c, "fmi2GetReal", allowed::GET, |inst| {
            let refs = array(vr, n, "vr")?;
            let values = array_mut(v, n, "value")?;
            for &r in refs {
                inst.variable(BaseType::Real, r)?;
            }
            inst.model.get_reals(refs, values).map_err(|i| match inst.variable(BaseType::Real, refs[i]) {
                Ok(var) => internal("fmi2GetReal", var.name),
                Err(e) => e,
            })?;
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn get_integer<M: Model>(c: fmi2Component, vr: *const u32, n: usize, v: *mut i32) -> c_int {
    unsafe { get::<M, i32>(c, "fmi2GetInteger", BaseType::Integer, vr, n, v, |i, r| i.model.get_integer(r)) }
}

pub unsafe fn get_boolean<M: Model>(c: fmi2Component, vr: *const u32, n: usize, v: *mut fmi2Boolean) -> c_int {
    unsafe {
        get::<M, fmi2Boolean>(c, "fmi2GetBoolean", BaseType::Boolean, vr, n, v, |i, r| {
            i.model.get_boolean(r).map(|b| if b { fmi2True } else { fmi2False })
        })
    }
}

pub unsafe fn get_string<M: Model>(c: fmi2Component, vr: *const u32, n: usize, v: *mut fmi2String) -> c_int {
    unsafe {
        call::<M>(c, "fmi2GetString", allowed::GET, |inst| {
            let refs = array(vr, n, "vr")?;
            let values = array_mut(v, n, "value")?;
            let mut strings = Vec::with_capacity(n);
            for &r in refs {
                let var = inst.variable(BaseType::String, r)?;
                let s = inst.model.get_string(r).ok_or_else(|| internal("fmi2GetString", var.name))?;
                strings.push(CString::new(s.replace('\0', " ")).expect("no NUL"));
            }
            // The pointers stay valid until the next fmi2GetString on this instance.
            for (slot, s) in values.iter_mut().zip(&strings) {
                *slot = s.as_ptr();
            }
            inst.strings = strings;
            Ok(fmi2OK)
        })
    }
}

/// The shared body of the setters: every value is checked before any is applied, so a
/// refused call changes nothing. The arguments are the C call's, plus the per-type check and
/// write.
#[allow(clippy::too_many_arguments)]
unsafe fn set<M: Model, T: Copy>(
    c: fmi2Component,
    function: &'static str,
    ty: BaseType,
    vr: *const fmi2ValueReference,
    n: usize,
    values: *const T,
    check: impl Fn(&Instance<M>, &crate::meta::Variable, T) -> Result<(), Fail>,
    write: impl Fn(&mut M, u32, T) -> bool,
) -> c_int {
    unsafe {
        call::<M>(c, function, allowed::SET, |inst| {
            let refs = array(vr, n, "vr")?;
            let values = array(values, n, "value")?;
            for (&r, &x) in refs.iter().zip(values) {
                let v = inst.variable(ty, r)?;
                inst.check_settable(v)?;
                check(inst, v, x)?;
            }
            for (&r, &x) in refs.iter().zip(values) {
                if !write(&mut inst.model, r, x) {
                    return Err(internal(function, inst.variable(ty, r)?.name));
                }
            }
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn set_real<M: Model>(c: fmi2Component, vr: *const u32, n: usize, v: *const f64) -> c_int {
    unsafe { set::<M, f64>(c, "fmi2SetReal", BaseType::Real, vr, n, v, |i, var, x| i.check_real(var, x), |m, r, x| m.set_real(r, x)) }
}

pub unsafe fn set_integer<M: Model>(c: fmi2Component, vr: *const u32, n: usize, v: *const i32) -> c_int {
    unsafe {
        set::<M, i32>(c, "fmi2SetInteger", BaseType::Integer, vr, n, v, |i, var, x| i.check_integer(var, x), |m, r, x| m.set_integer(r, x))
    }
}

pub unsafe fn set_boolean<M: Model>(c: fmi2Component, vr: *const u32, n: usize, v: *const fmi2Boolean) -> c_int {
    unsafe {
        set::<M, fmi2Boolean>(
            c,
            "fmi2SetBoolean",
            BaseType::Boolean,
            vr,
            n,
            v,
            |_, _, _| Ok(()),
            |m, r, x| m.set_boolean(r, x != fmi2False),
        )
    }
}

pub unsafe fn set_string<M: Model>(c: fmi2Component, vr: *const u32, n: usize, v: *const fmi2String) -> c_int {
    unsafe {
        call::<M>(c, "fmi2SetString", allowed::SET, |inst| {
            let refs = array(vr, n, "vr")?;
            let values = array(v, n, "value")?;
            let mut texts = Vec::with_capacity(n);
            for (&r, &p) in refs.iter().zip(values) {
                let var = inst.variable(BaseType::String, r)?;
                inst.check_settable(var)?;
                match c_str(p) {
                    Some(s) => texts.push(s),
                    None => return refuse(format!("value for \"{}\" is NULL or not UTF-8", var.name)),
                }
            }
            for (&r, s) in refs.iter().zip(texts) {
                if !inst.model.set_string(r, s) {
                    return Err(internal("fmi2SetString", inst.variable(BaseType::String, r)?.name));
                }
            }
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn do_step<M: Model>(c: fmi2Component, t: fmi2Real, h: fmi2Real, _no_prior: fmi2Boolean) -> c_int {
    unsafe {
        call::<M>(c, "fmi2DoStep", allowed::STEP, |inst| {
            if !h.is_finite() || h <= 0.0 {
                return refuse(format!("communicationStepSize {h} must be finite and > 0"));
            }
            let now = inst.clock.time;
            // Tolerate the round-off of a master that accumulates t += h.
            let tolerance = 1e-9 * now.abs().max(1.0);
            if !t.is_finite() || (t - now).abs() > tolerance {
                return refuse(format!("currentCommunicationPoint {t} differs from the FMU's time {now}"));
            }
            if let Some(stop) = inst.clock.stop_time
                && t + h > stop + 1e-9 * stop.abs().max(1.0)
            {
                return refuse(format!("step to {} passes the stopTime {stop}", t + h));
            }
            inst.model.check_step(h).map_err(Fail::Refused)?;
            inst.model.do_step(t, h, &inst.logger).map_err(Fail::Failed)?;
            inst.clock.time = t + h;
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn unsupported<M: Model>(c: fmi2Component, function: &'static str, why: &str) -> c_int {
    unsafe { call::<M>(c, function, allowed::ANY, |_| refuse(format!("not supported ({why})"))) }
}

pub unsafe fn get_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, v: *mut c_int) -> c_int {
    unsafe {
        call::<M>(c, "fmi2GetStatus", allowed::STATUS, |_| {
            out(v, "value")?;
            if kind == fmi2DoStepStatus {
                // No step is ever pending.
                Ok(fmi2Discard)
            } else {
                refuse(format!("status kind {kind} is not defined for fmi2GetStatus"))
            }
        })
    }
}

pub unsafe fn get_real_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, v: *mut f64) -> c_int {
    unsafe {
        call::<M>(c, "fmi2GetRealStatus", allowed::STATUS, |inst| {
            let v = out(v, "value")?;
            if kind == fmi2LastSuccessfulTime {
                *v = inst.clock.time;
                Ok(fmi2OK)
            } else {
                refuse(format!("status kind {kind} is not defined for fmi2GetRealStatus"))
            }
        })
    }
}

pub unsafe fn get_integer_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, v: *mut i32) -> c_int {
    unsafe {
        call::<M>(c, "fmi2GetIntegerStatus", allowed::STATUS, |_| {
            out(v, "value")?;
            refuse(format!("status kind {kind} is not defined for fmi2GetIntegerStatus"))
        })
    }
}

pub unsafe fn get_boolean_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, v: *mut fmi2Boolean) -> c_int {
    unsafe {
        call::<M>(c, "fmi2GetBooleanStatus", allowed::STATUS, |_| {
            let v = out(v, "value")?;
            if kind == fmi2Terminated {
                // The FMU never asks to end the simulation early.
                *v = fmi2False;
                Ok(fmi2OK)
            } else {
                refuse(format!("status kind {kind} is not defined for fmi2GetBooleanStatus"))
            }
        })
    }
}

pub unsafe fn get_string_status<M: Model>(c: fmi2Component, kind: fmi2StatusKind, v: *mut fmi2String) -> c_int {
    unsafe {
        call::<M>(c, "fmi2GetStringStatus", allowed::STATUS, |_| {
            out(v, "value")?;
            if kind == fmi2PendingStatus {
                Ok(fmi2Discard)
            } else {
                refuse(format!("status kind {kind} is not defined for fmi2GetStringStatus"))
            }
        })
    }
}

// ---- FMU states ----

fn snapshot_of<M: Model>(inst: &Instance<M>) -> Snapshot<M> {
    Snapshot { clock: inst.clock, model: inst.model.clone() }
}

/// Resolves an FMU state pointer, refusing any this instance did not issue.
fn issued<'a, M: Model>(inst: &Instance<M>, state: fmi2FMUstate) -> Result<&'a mut Snapshot<M>, Fail> {
    let ptr = state as *mut Snapshot<M>;
    if state.is_null() {
        return refuse("FMU state is NULL");
    }
    if !inst.is_snapshot(ptr) {
        return refuse("FMU state was not issued by this instance (or was already freed)");
    }
    // SAFETY: the pointer is in this instance's list of live snapshots.
    Ok(unsafe { &mut *ptr })
}

pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> c_int {
    unsafe {
        call::<M>(c, "fmi2GetFMUstate", allowed::FMU_STATE, |inst| {
            let slot = out(state, "FMUstate")?;
            let snapshot = snapshot_of(inst);
            if slot.is_null() {
                let ptr = Box::into_raw(Box::new(snapshot));
                inst.snapshots.push(ptr);
                *slot = ptr as fmi2FMUstate;
            } else {
                // FMI allows reusing a state the importer got from us earlier.
                *issued(inst, *slot)? = snapshot;
            }
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> c_int {
    unsafe {
        call::<M>(c, "fmi2SetFMUstate", allowed::FMU_STATE, |inst| {
            let snapshot = issued(inst, state)?.clone();
            inst.clock = snapshot.clock;
            inst.model = snapshot.model;
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> c_int {
    unsafe {
        call::<M>(c, "fmi2FreeFMUstate", allowed::FMU_STATE, |inst| {
            let slot = out(state, "FMUstate")?;
            if slot.is_null() {
                return Ok(fmi2OK);
            }
            let ptr = *slot as *mut Snapshot<M>;
            issued(inst, *slot)?;
            inst.snapshots.retain(|p| *p != ptr);
            drop(Box::from_raw(ptr));
            *slot = std::ptr::null_mut();
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn serialized_fmu_state_size<M: Model>(c: fmi2Component, state: fmi2FMUstate, size: *mut usize) -> c_int {
    unsafe {
        call::<M>(c, "fmi2SerializedFMUstateSize", allowed::FMU_STATE, |inst| {
            let size = out(size, "size")?;
            let bytes = issued(inst, state)?.to_bytes().map_err(|e| Fail::Refused(e.to_string()))?;
            *size = bytes.len();
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn serialize_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate, buffer: *mut fmi2Byte, size: usize) -> c_int {
    unsafe {
        call::<M>(c, "fmi2SerializeFMUstate", allowed::FMU_STATE, |inst| {
            let bytes = issued(inst, state)?.to_bytes().map_err(|e| Fail::Refused(e.to_string()))?;
            if size < bytes.len() {
                return refuse(format!("buffer of {size} bytes is too small for {} bytes", bytes.len()));
            }
            let buffer = array_mut(buffer as *mut u8, bytes.len(), "serializedState")?;
            buffer.copy_from_slice(&bytes);
            Ok(fmi2OK)
        })
    }
}

pub unsafe fn deserialize_fmu_state<M: Model>(c: fmi2Component, bytes: *const fmi2Byte, size: usize, state: *mut fmi2FMUstate) -> c_int {
    unsafe {
        call::<M>(c, "fmi2DeSerializeFMUstate", allowed::FMU_STATE, |inst| {
            let slot = out(state, "FMUstate")?;
            if bytes.is_null() {
                return refuse("serializedState is NULL");
            }
            let data = slice::from_raw_parts(bytes as *const u8, size);
            let snapshot = Snapshot::<M>::from_bytes(data).map_err(|e| Fail::Refused(format!("serialized state refused: {e}")))?;
            if slot.is_null() {
                let ptr = Box::into_raw(Box::new(snapshot));
                inst.snapshots.push(ptr);
                *slot = ptr as fmi2FMUstate;
            } else {
                *issued(inst, *slot)? = snapshot;
            }
            Ok(fmi2OK)
        })
    }
}
