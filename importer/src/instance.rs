//! A safe, owning wrapper around one FMU instance.

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, Ordering};

use fmi2_types::*;

use super::error::{FmiError, ReturnedStatus};
use super::fmu::Fmu;
use super::library::Functions;
use super::logger::{LogEnv, LogSink, StdLogSink, fmi_importer_fmi2_logger};
use super::vars::*;

unsafe extern "C" {
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

unsafe extern "C" fn allocate_memory(n: usize, size: usize) -> *mut c_void {
    // SAFETY: calloc is safe to call with any arguments.
    unsafe { calloc(n, size) }
}

unsafe extern "C" fn free_memory(p: *mut c_void) {
    // SAFETY: the FMU passes back pointers it got from `allocate_memory`, or NULL.
    unsafe { free(p) }
}

/// Options for [`Fmu::instantiate_with`].
#[derive(Clone)]
pub struct InstanceOptions {
    pub visible: bool,
    /// The `loggingOn` argument of fmi2Instantiate.
    pub logging_on: bool,
    pub sink: Arc<dyn LogSink>,
}

impl Default for InstanceOptions {
    fn default() -> Self {
        InstanceOptions { visible: false, logging_on: false, sink: Arc::new(StdLogSink) }
    }
}

/// What a successful (or discarded) `fmi2DoStep` reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStatus {
    Ok,
    Warning,
    /// The FMU could not complete the step; see [`Instance::last_successful_time`].
    Discard,
}

struct StateCell {
    ptr: AtomicPtr<c_void>,
    dropped: AtomicBool,
}

/// A saved FMU state. It can be sent to other threads and dropped anywhere: the owning
/// instance frees dropped states on its next state call, and all of them when it is dropped,
/// so the FMU is only ever called from the thread that uses the instance.
pub struct FmuState {
    cell: Arc<StateCell>,
    owner: u64,
}

impl Drop for FmuState {
    fn drop(&mut self) {
        self.cell.dropped.store(true, Ordering::Release);
    }
}

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

/// One instance of an FMU, freed on drop. `Send`, not `Sync`: move it to the thread that
/// steps it.
pub struct Instance {
    comp: fmi2Component,
    f: Functions,
    fmu: Fmu,
    name: String,
    time: f64,
    failed: bool,
    id: u64,
    states: Vec<Arc<StateCell>>,
    // Must outlive `comp`: the FMU keeps pointers to both.
    _callbacks: Box<fmi2CallbackFunctions>,
    env: Box<LogEnv>,
    _name_c: CString,
}

// SAFETY: FMI 2.0 allows an instance to be used from any thread as long as calls are not
// concurrent; `Instance` is not `Sync` and every call takes `&mut self`.
unsafe impl Send for Instance {}

impl Fmu {
    /// Instantiates for co-simulation with default options (not visible, logging off, messages
    /// to the `log` crate).
    pub fn instantiate(&self, name: &str) -> Result<Instance, FmiError> {
        self.instantiate_with(name, &InstanceOptions::default())
    }

    pub fn instantiate_with(&self, name: &str, opts: &InstanceOptions) -> Result<Instance, FmiError> {
        let inner = &self.inner;
        if inner.fatal.load(Ordering::Acquire) {
            return Err(FmiError::Fatal { instance: name.to_string() });
        }
        let once = self.co_simulation().can_be_instantiated_only_once_per_process;
        let before = inner.live_instances.fetch_add(1, Ordering::AcqRel);
        if once && before > 0 {
            inner.live_instances.fetch_sub(1, Ordering::AcqRel);
            return Err(FmiError::OnlyOneInstance { fmu: self.model_name().to_string() });
        }
        let release = || {
            inner.live_instances.fetch_sub(1, Ordering::AcqRel);
        };
        let name_c = match CString::new(name) {
            Ok(c) => c,
            Err(_) => {
                release();
                return Err(FmiError::NulInString { instance: name.to_string(), function: "fmi2Instantiate" });
            }
        };
        let env = LogEnv::new(name.to_string(), opts.sink.clone());
        // The C shim has exactly the FMI 2.0 logger signature.
        let logger: fmi2CallbackLogger = Some(fmi_importer_fmi2_logger);
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger,
            allocateMemory: Some(allocate_memory),
            freeMemory: Some(free_memory),
            stepFinished: None,
            componentEnvironment: &*env as *const LogEnv as *mut c_void,
        });
        let f = inner.library.functions;
        // SAFETY: all strings are NUL-terminated and outlive the call; `callbacks` and `env`
        // live in boxes owned by the returned instance, which frees the component first.
        let comp = unsafe {
            (f.instantiate)(
                name_c.as_ptr(),
                fmi2CoSimulation,
                inner.guid.as_ptr(),
                inner.resource_uri.as_ptr(),
                &*callbacks,
                opts.visible as fmi2Boolean,
                opts.logging_on as fmi2Boolean,
            )
        };
        if comp.is_null() {
            release();
            return Err(FmiError::InstantiateFailed {
                instance: name.to_string(),
                model: self.model_name().to_string(),
                guid: inner.md.guid.clone(),
                messages: env.recent(),
            });
        }
        Ok(Instance {
            comp,
            f,
            fmu: self.clone(),
            name: name.to_string(),
            time: f64::NAN,
            failed: false,
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            states: Vec::new(),
            _callbacks: callbacks,
            env,
            _name_c: name_c,
        })
    }
}

macro_rules! call {
    ($self:ident, $fname:literal, $f:ident ( $($arg:expr),* )) => {{
        $self.guard()?;
        // SAFETY: `comp` is a live component of this library; arguments are checked by the
        // callers (slice lengths, NUL-terminated strings).
        let raw = unsafe { ($self.f.$f)($self.comp $(, $arg)*) };
        $self.check($fname, raw)
    }};
}

impl Instance {
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn fmu(&self) -> &Fmu {
        &self.fmu
    }

    /// The communication point of the last `do_step` call (NaN before the first).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The FMU's most recent log messages, oldest first.
    pub fn recent_messages(&self) -> Vec<String> {
        self.env.recent()
    }

    /// The raw component and function table, for tests that drive the C API directly.
    ///
    /// # Safety
    /// The caller must follow the FMI 2.0 calling sequence and must not free the component.
    pub unsafe fn raw(&self) -> (fmi2Component, &Functions) {
        (self.comp, &self.f)
    }

    #[inline]
    fn guard(&self) -> Result<(), FmiError> {
        if self.fmu.inner.fatal.load(Ordering::Relaxed) { Err(FmiError::Fatal { instance: self.name.clone() }) } else { Ok(()) }
    }

    #[inline]
    fn check(&mut self, function: &'static str, raw: c_int) -> Result<fmi2Status, FmiError> {
        if raw == fmi2Status::fmi2OK as c_int { Ok(fmi2Status::fmi2OK) } else { self.check_slow(function, raw) }
    }

    #[cold]
    fn check_slow(&mut self, function: &'static str, raw: c_int) -> Result<fmi2Status, FmiError> {
        let status = match fmi2Status::from_raw(raw) {
            Some(fmi2Status::fmi2Warning) => return Ok(fmi2Status::fmi2Warning),
            Some(s) => ReturnedStatus::Known(s),
            None => ReturnedStatus::Invalid(raw),
        };
        match status {
            ReturnedStatus::Known(fmi2Status::fmi2Fatal) | ReturnedStatus::Invalid(_) => {
                // An invalid status means the binary is not behaving as FMI 2.0: treat as fatal.
                self.fmu.inner.fatal.store(true, Ordering::Release);
            }
            ReturnedStatus::Known(fmi2Status::fmi2Error) => self.failed = true,
            _ => {}
        }
        Err(FmiError::Status {
            instance: self.name.clone(),
            function,
            status,
            time: if self.time.is_nan() { None } else { Some(self.time) },
            messages: self.env.recent(),
        })
    }

    /// Whether a call returned fmi2Error (the instance can then only be reset or freed).
    pub fn has_failed(&self) -> bool {
        self.failed
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), FmiError> {
        let cs: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c))
            .collect::<Result<_, _>>()
            .map_err(|_| FmiError::NulInString { instance: self.name.clone(), function: "fmi2SetDebugLogging" })?;
        let ptrs: Vec<fmi2String> = cs.iter().map(|c| c.as_ptr()).collect();
        let p = if ptrs.is_empty() { std::ptr::null() } else { ptrs.as_ptr() };
        call!(self, "fmi2SetDebugLogging", set_debug_logging(on as fmi2Boolean, ptrs.len(), p)).map(drop)
    }

    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Result<(), FmiError> {
        let r = call!(
            self,
            "fmi2SetupExperiment",
            setup_experiment(
                tolerance.is_some() as fmi2Boolean,
                tolerance.unwrap_or(0.0),
                start,
                stop.is_some() as fmi2Boolean,
                stop.unwrap_or(0.0)
            )
        );
        self.time = start;
        r.map(drop)
    }

    pub fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        call!(self, "fmi2EnterInitializationMode", enter_initialization_mode()).map(drop)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        call!(self, "fmi2ExitInitializationMode", exit_initialization_mode()).map(drop)
    }

    pub fn terminate(&mut self) -> Result<(), FmiError> {
        call!(self, "fmi2Terminate", terminate()).map(drop)
    }

    pub fn reset(&mut self) -> Result<(), FmiError> {
        let r = call!(self, "fmi2Reset", reset());
        if r.is_ok() {
            self.failed = false;
            self.time = f64::NAN;
        }
        r.map(drop)
    }

    fn lengths(&self, function: &'static str, count: usize, values: usize) -> Result<(), FmiError> {
        if count == values { Ok(()) } else { Err(FmiError::LengthMismatch { instance: self.name.clone(), function, count, values }) }
    }

    pub fn get_reals(&mut self, vrs: &[RealRef], out: &mut [f64]) -> Result<(), FmiError> {
        self.lengths("fmi2GetReal", vrs.len(), out.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        call!(self, "fmi2GetReal", get_real(vrs.as_ptr().cast(), vrs.len(), out.as_mut_ptr())).map(drop)
    }

    pub fn set_reals(&mut self, vrs: &[RealRef], values: &[f64]) -> Result<(), FmiError> {
        self.lengths("fmi2SetReal", vrs.len(), values.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        call!(self, "fmi2SetReal", set_real(vrs.as_ptr().cast(), vrs.len(), values.as_ptr())).map(drop)
    }

    pub fn get_integers(&mut self, vrs: &[IntegerRef], out: &mut [i32]) -> Result<(), FmiError> {
        self.lengths("fmi2GetInteger", vrs.len(), out.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        call!(self, "fmi2GetInteger", get_integer(vrs.as_ptr().cast(), vrs.len(), out.as_mut_ptr())).map(drop)
    }

    pub fn set_integers(&mut self, vrs: &[IntegerRef], values: &[i32]) -> Result<(), FmiError> {
        self.lengths("fmi2SetInteger", vrs.len(), values.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        call!(self, "fmi2SetInteger", set_integer(vrs.as_ptr().cast(), vrs.len(), values.as_ptr())).map(drop)
    }

    pub fn get_booleans(&mut self, vrs: &[BooleanRef], out: &mut [bool]) -> Result<(), FmiError> {
        self.lengths("fmi2GetBoolean", vrs.len(), out.len())?;
        let mut buf = [0 as fmi2Boolean; 64];
        for (vr, o) in vrs.chunks(64).zip(out.chunks_mut(64)) {
            let b = &mut buf[..vr.len()];
            call!(self, "fmi2GetBoolean", get_boolean(vr.as_ptr().cast(), vr.len(), b.as_mut_ptr()))?;
            for (dst, src) in o.iter_mut().zip(b.iter()) {
                *dst = *src != fmi2False;
            }
        }
        Ok(())
    }

    pub fn set_booleans(&mut self, vrs: &[BooleanRef], values: &[bool]) -> Result<(), FmiError> {
        self.lengths("fmi2SetBoolean", vrs.len(), values.len())?;
        let mut buf = [0 as fmi2Boolean; 64];
        for (vr, v) in vrs.chunks(64).zip(values.chunks(64)) {
            let b = &mut buf[..vr.len()];
            for (dst, src) in b.iter_mut().zip(v) {
                *dst = if *src { fmi2True } else { fmi2False };
            }
            call!(self, "fmi2SetBoolean", set_boolean(vr.as_ptr().cast(), vr.len(), b.as_ptr()))?;
        }
        Ok(())
    }

    pub fn get_strings(&mut self, vrs: &[StringRef]) -> Result<Vec<String>, FmiError> {
        if vrs.is_empty() {
            return Ok(Vec::new());
        }
        let mut ptrs = vec![std::ptr::null::<c_char>(); vrs.len()];
        call!(self, "fmi2GetString", get_string(vrs.as_ptr().cast(), vrs.len(), ptrs.as_mut_ptr()))?;
        ptrs.iter()
            .map(|&p| {
                if p.is_null() {
                    Err(FmiError::NullPointer { instance: self.name.clone(), function: "fmi2GetString" })
                } else {
                    // SAFETY: the FMU returned NUL-terminated strings valid until its next call.
                    Ok(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
                }
            })
            .collect()
    }

    pub fn set_strings(&mut self, vrs: &[StringRef], values: &[&str]) -> Result<(), FmiError> {
        self.lengths("fmi2SetString", vrs.len(), values.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        let cs: Vec<CString> = values
            .iter()
            .map(|s| CString::new(*s))
            .collect::<Result<_, _>>()
            .map_err(|_| FmiError::NulInString { instance: self.name.clone(), function: "fmi2SetString" })?;
        let ptrs: Vec<fmi2String> = cs.iter().map(|c| c.as_ptr()).collect();
        call!(self, "fmi2SetString", set_string(vrs.as_ptr().cast(), vrs.len(), ptrs.as_ptr())).map(drop)
    }

    pub fn get_real(&mut self, vr: RealRef) -> Result<f64, FmiError> {
        let mut v = [0.0];
        self.get_reals(&[vr], &mut v)?;
        Ok(v[0])
    }
    pub fn set_real(&mut self, vr: RealRef, value: f64) -> Result<(), FmiError> {
        self.set_reals(&[vr], &[value])
    }
    pub fn get_integer(&mut self, vr: IntegerRef) -> Result<i32, FmiError> {
        let mut v = [0];
        self.get_integers(&[vr], &mut v)?;
        Ok(v[0])
    }
    pub fn set_integer(&mut self, vr: IntegerRef, value: i32) -> Result<(), FmiError> {
        self.set_integers(&[vr], &[value])
    }
    pub fn get_boolean(&mut self, vr: BooleanRef) -> Result<bool, FmiError> {
        let mut v = [false];
        self.get_booleans(&[vr], &mut v)?;
        Ok(v[0])
    }
    pub fn set_boolean(&mut self, vr: BooleanRef, value: bool) -> Result<(), FmiError> {
        self.set_booleans(&[vr], &[value])
    }
    pub fn get_string(&mut self, vr: StringRef) -> Result<String, FmiError> {
        Ok(self.get_strings(&[vr])?.pop().unwrap_or_default())
    }
    pub fn set_string(&mut self, vr: StringRef, value: &str) -> Result<(), FmiError> {
        self.set_strings(&[vr], &[value])
    }

    /// Reads any variable as a [`Value`].
    pub fn get(&mut self, var: VarRef) -> Result<Value, FmiError> {
        Ok(match var {
            VarRef::Real(r) => Value::Real(self.get_real(r)?),
            VarRef::Integer(r) => Value::Integer(self.get_integer(r)?),
            VarRef::Boolean(r) => Value::Boolean(self.get_boolean(r)?),
            VarRef::String(r) => Value::String(self.get_string(r)?),
        })
    }

    /// Advances from `t` by `h`. fmi2Discard comes back as `Ok(StepStatus::Discard)`.
    pub fn do_step(&mut self, t: f64, h: f64, no_set_prior: bool) -> Result<StepStatus, FmiError> {
        self.guard()?;
        self.time = t;
        // SAFETY: live component; scalar arguments only.
        let raw = unsafe { (self.f.do_step)(self.comp, t, h, no_set_prior as fmi2Boolean) };
        if raw == fmi2Status::fmi2OK as c_int {
            self.time = t + h;
            return Ok(StepStatus::Ok);
        }
        if raw == fmi2Status::fmi2Discard as c_int {
            return Ok(StepStatus::Discard);
        }
        let s = self.check("fmi2DoStep", raw)?;
        self.time = t + h;
        Ok(if s == fmi2Status::fmi2Warning { StepStatus::Warning } else { StepStatus::Ok })
    }

    pub fn cancel_step(&mut self) -> Result<(), FmiError> {
        call!(self, "fmi2CancelStep", cancel_step()).map(drop)
    }

    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`, after a discarded step.
    pub fn last_successful_time(&mut self) -> Result<f64, FmiError> {
        let mut t = 0.0;
        call!(self, "fmi2GetRealStatus", get_real_status(fmi2LastSuccessfulTime, &mut t))?;
        Ok(t)
    }

    /// `fmi2GetBooleanStatus(fmi2Terminated)`: whether the FMU wants the simulation to end.
    pub fn terminated_status(&mut self) -> Result<bool, FmiError> {
        let mut b: fmi2Boolean = 0;
        call!(self, "fmi2GetBooleanStatus", get_boolean_status(fmi2Terminated, &mut b))?;
        Ok(b != fmi2False)
    }

    fn require_states(&self) -> Result<(), FmiError> {
        if self.fmu.co_simulation().can_get_and_set_fmu_state {
            Ok(())
        } else {
            Err(FmiError::Unsupported { instance: self.name.clone(), capability: "canGetAndSetFMUstate" })
        }
    }

    /// Frees the states whose handles were dropped.
    fn sweep_states(&mut self) {
        let mut i = 0;
        while i < self.states.len() {
            if self.states[i].dropped.load(Ordering::Acquire) {
                let cell = self.states.swap_remove(i);
                self.free_cell(&cell);
            } else {
                i += 1;
            }
        }
    }

    fn free_cell(&mut self, cell: &StateCell) {
        let mut p = cell.ptr.swap(std::ptr::null_mut(), Ordering::AcqRel);
        if !p.is_null() && self.guard().is_ok() {
            // SAFETY: `p` came from this component's fmi2GetFMUstate/fmi2DeSerializeFMUstate.
            let raw = unsafe { (self.f.free_fmu_state)(self.comp, &mut p) };
            let _ = self.check("fmi2FreeFMUstate", raw);
        }
    }

    fn own(&self, state: &FmuState) -> Result<(), FmiError> {
        if state.owner == self.id { Ok(()) } else { Err(FmiError::ForeignState { instance: self.name.clone() }) }
    }

    fn adopt(&mut self, p: fmi2FMUstate) -> FmuState {
        let cell = Arc::new(StateCell { ptr: AtomicPtr::new(p), dropped: AtomicBool::new(false) });
        self.states.push(cell.clone());
        FmuState { cell, owner: self.id }
    }

    pub fn get_fmu_state(&mut self) -> Result<FmuState, FmiError> {
        self.require_states()?;
        self.sweep_states();
        let mut p: fmi2FMUstate = std::ptr::null_mut();
        call!(self, "fmi2GetFMUstate", get_fmu_state(&mut p))?;
        if p.is_null() {
            return Err(FmiError::NullPointer { instance: self.name.clone(), function: "fmi2GetFMUstate" });
        }
        Ok(self.adopt(p))
    }

    /// Overwrites a saved state with the current one (no new allocation in the FMU).
    pub fn update_fmu_state(&mut self, state: &mut FmuState) -> Result<(), FmiError> {
        self.own(state)?;
        let mut p = state.cell.ptr.load(Ordering::Acquire);
        call!(self, "fmi2GetFMUstate", get_fmu_state(&mut p))?;
        state.cell.ptr.store(p, Ordering::Release);
        Ok(())
    }

    pub fn set_fmu_state(&mut self, state: &FmuState) -> Result<(), FmiError> {
        self.own(state)?;
        let p = state.cell.ptr.load(Ordering::Acquire);
        call!(self, "fmi2SetFMUstate", set_fmu_state(p)).map(drop)
    }

    /// Frees a state now rather than at the next state call.
    pub fn free_fmu_state(&mut self, state: FmuState) -> Result<(), FmiError> {
        self.own(&state)?;
        if let Some(i) = self.states.iter().position(|c| Arc::ptr_eq(c, &state.cell)) {
            let cell = self.states.swap_remove(i);
            self.free_cell(&cell);
        }
        Ok(())
    }

    pub fn serialize_fmu_state(&mut self, state: &FmuState) -> Result<Vec<u8>, FmiError> {
        self.own(state)?;
        if !self.fmu.co_simulation().can_serialize_fmu_state {
            return Err(FmiError::Unsupported { instance: self.name.clone(), capability: "canSerializeFMUstate" });
        }
        let p = state.cell.ptr.load(Ordering::Acquire);
        let mut size = 0usize;
        call!(self, "fmi2SerializedFMUstateSize", serialized_fmu_state_size(p, &mut size))?;
        let mut bytes = vec![0u8; size];
        call!(self, "fmi2SerializeFMUstate", serialize_fmu_state(p, bytes.as_mut_ptr().cast(), size))?;
        Ok(bytes)
    }

    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<FmuState, FmiError> {
        if !self.fmu.co_simulation().can_serialize_fmu_state {
            return Err(FmiError::Unsupported { instance: self.name.clone(), capability: "canSerializeFMUstate" });
        }
        self.sweep_states();
        let mut p: fmi2FMUstate = std::ptr::null_mut();
        call!(self, "fmi2DeSerializeFMUstate", de_serialize_fmu_state(bytes.as_ptr().cast(), bytes.len(), &mut p))?;
        if p.is_null() {
            return Err(FmiError::NullPointer { instance: self.name.clone(), function: "fmi2DeSerializeFMUstate" });
        }
        Ok(self.adopt(p))
    }

    /// Forgets the FMU's recent log messages (for example after an expected error).
    pub fn clear_messages(&self) {
        self.env.clear_recent();
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.guard().is_ok() {
            for cell in std::mem::take(&mut self.states) {
                self.free_cell(&cell);
            }
            // SAFETY: the component is live and freed exactly once; after fmi2Fatal the standard
            // forbids any further call, so it is leaked instead.
            unsafe { (self.f.free_instance)(self.comp) };
        }
        self.fmu.inner.live_instances.fetch_sub(1, Ordering::AcqRel);
    }
}

#[cfg(test)]
mod tests {
    fn assert_send<T: Send>() {}
    fn assert_send_sync<T: Send + Sync>() {}

    #[test]
    fn thread_safety_markers() {
        assert_send::<super::Instance>();
        assert_send::<super::FmuState>();
        assert_send_sync::<super::Fmu>();
    }
}
