//! A safe, owning wrapper around one FMU instance, FMI 2.0 or FMI 3.0 behind the same API.
//!
//! Each call dispatches on the version once ([`Api`]); the differences are kept here:
//! FMI 3.0 has no `fmi3SetupExperiment` (the experiment goes to
//! `fmi3EnterInitializationMode`), passes `nValues` with every getter and setter, has a
//! one-byte `fmi3Boolean`, and returns `fmi3DoStep`'s outcome in out-arguments rather than
//! through the `fmi2Get*Status` functions.

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, Ordering};

use fmi2_types::*;

use super::error::{FmiError, ReturnedStatus};
use super::fmu::Fmu;
use super::library::{Api, Functions, Interface, InterfaceApi};
use super::logger::{LogEnv, LogSink, StdLogSink, fmi_importer_fmi2_logger, fmi3_log_message};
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
    /// The `loggingOn` argument of fmi2Instantiate / fmi3InstantiateCoSimulation.
    pub logging_on: bool,
    pub sink: Arc<dyn LogSink>,
}

impl Default for InstanceOptions {
    fn default() -> Self {
        InstanceOptions { visible: false, logging_on: false, sink: Arc::new(StdLogSink) }
    }
}

/// What a successful (or discarded) `fmi2DoStep` / `fmi3DoStep` reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepStatus {
    Ok,
    Warning,
    /// The FMU could not complete the step (FMI 3.0: `fmi3Discard`, or an early return);
    /// see [`Instance::last_successful_time`].
    Discard,
    /// The FMU asks to end the simulation: FMI 2.0 `fmi2Discard` with
    /// `fmi2GetBooleanStatus(fmi2Terminated)` true, FMI 3.0 `terminateSimulation` set by
    /// `fmi3DoStep`. It got as far as [`Instance::last_successful_time`]; the importer is to call
    /// `terminate` next, not another step.
    Terminate,
}

/// The experiment `setup_experiment` was given; FMI 3.0 passes it on entering
/// initialization mode.
#[derive(Debug, Clone, Copy)]
struct Experiment {
    tolerance: Option<f64>,
    start: f64,
    stop: Option<f64>,
}

/// What the last `fmi3DoStep` returned in its out-arguments (FMI 2.0 asks the FMU instead).
#[derive(Debug, Clone, Copy)]
struct StepReport {
    terminate: bool,
    last_successful_time: f64,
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
    /// `fmi2Component` or `fmi3Instance` (both `void *`).
    comp: *mut c_void,
    api: Api,
    /// The imported interface's own functions.
    iface: InterfaceApi,
    /// Model Exchange: the lengths of the state and of the event-indicator vectors
    /// (the description's, or FMI 3.0's `fmi3GetNumberOf...` once asked).
    nx: usize,
    nz: usize,
    fmu: Fmu,
    name: String,
    time: f64,
    failed: bool,
    id: u64,
    states: Vec<Arc<StateCell>>,
    experiment: Experiment,
    last_step: StepReport,
    // Must outlive `comp`: the FMU keeps pointers to both (FMI 3.0 has no callback struct).
    _callbacks: Option<Box<fmi2CallbackFunctions>>,
    env: Box<LogEnv>,
    _name_c: CString,
}

// SAFETY: FMI 2.0 and FMI 3.0 allow an instance to be used from any thread as long as calls
// are not concurrent; `Instance` is not `Sync` and every call takes `&mut self`.
unsafe impl Send for Instance {}

impl Fmu {
    /// Instantiates for the interface the FMU was loaded for ([`Fmu::interface`]) with default
    /// options (not visible, logging off, messages to the `log` crate).
    pub fn instantiate(&self, name: &str) -> Result<Instance, FmiError> {
        self.instantiate_with(name, &InstanceOptions::default())
    }

    pub fn instantiate_with(&self, name: &str, opts: &InstanceOptions) -> Result<Instance, FmiError> {
        let inner = &self.inner;
        if inner.fatal.load(Ordering::Acquire) {
            return Err(FmiError::Fatal { instance: name.to_string() });
        }
        let once = inner.capabilities.once_per_process;
        let before = inner.live_instances.fetch_add(1, Ordering::AcqRel);
        if once && before > 0 {
            inner.live_instances.fetch_sub(1, Ordering::AcqRel);
            return Err(FmiError::OnlyOneInstance { fmu: self.model_name().to_string() });
        }
        let made = self.instantiate_component(name, opts);
        if made.is_err() {
            inner.live_instances.fetch_sub(1, Ordering::AcqRel);
        }
        let (comp, callbacks, env, name_c) = made?;
        Ok(Instance {
            comp,
            api: inner.library.api,
            iface: inner.library.interface,
            nx: inner.states,
            nz: inner.event_indicators,
            fmu: self.clone(),
            name: name.to_string(),
            time: f64::NAN,
            failed: false,
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            states: Vec::new(),
            experiment: Experiment { tolerance: None, start: 0.0, stop: None },
            last_step: StepReport { terminate: false, last_successful_time: f64::NAN },
            _callbacks: callbacks,
            env,
            _name_c: name_c,
        })
    }

    /// `fmi2Instantiate` (as `fmi2CoSimulation` or `fmi2ModelExchange`),
    /// `fmi3InstantiateCoSimulation` (event mode, early return and intermediate updates not
    /// used) or `fmi3InstantiateModelExchange`; NULL is an error with the FMU's messages.
    #[allow(clippy::type_complexity)]
    fn instantiate_component(
        &self,
        name: &str,
        opts: &InstanceOptions,
    ) -> Result<(*mut c_void, Option<Box<fmi2CallbackFunctions>>, Box<LogEnv>, CString), FmiError> {
        let inner = &self.inner;
        let function = match inner.library.interface {
            InterfaceApi::Cs2(_) | InterfaceApi::Me2(_) => "fmi2Instantiate",
            InterfaceApi::Cs3(_) => "fmi3InstantiateCoSimulation",
            InterfaceApi::Me3(_) => "fmi3InstantiateModelExchange",
        };
        let name_c = CString::new(name).map_err(|_| FmiError::NulInString { instance: name.to_string(), function })?;
        let env = LogEnv::new(name.to_string(), opts.sink.clone(), self.is_fmi3());
        let env_ptr = &*env as *const LogEnv as *mut c_void;
        let (comp, callbacks) = match inner.library.api {
            Api::Fmi2(f) => {
                let (comp, callbacks) = self.instantiate_fmi2(&f, &name_c, env_ptr, opts);
                (comp, Some(callbacks))
            }
            Api::Fmi3(_) => (self.instantiate_fmi3(&name_c, env_ptr, opts), None),
        };
        if comp.is_null() {
            return Err(FmiError::InstantiateFailed {
                instance: name.to_string(),
                function,
                model: self.model_name().to_string(),
                guid: inner.md.guid.as_str().into(),
                messages: env.recent().into(),
            });
        }
        Ok((comp, callbacks, env, name_c))
    }

    /// `fmi2Instantiate` for the imported interface, logging through the C shim into `env`;
    /// the callbacks must outlive the component.
    fn instantiate_fmi2(
        &self,
        f: &Functions,
        name: &CString,
        env: *mut c_void,
        opts: &InstanceOptions,
    ) -> (*mut c_void, Box<fmi2CallbackFunctions>) {
        let inner = &self.inner;
        // The C shim has exactly the FMI 2.0 logger signature.
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: Some(fmi_importer_fmi2_logger),
            allocateMemory: Some(allocate_memory),
            freeMemory: Some(free_memory),
            stepFinished: None,
            componentEnvironment: env,
        });
        // SAFETY: all strings are NUL-terminated and outlive the call; `callbacks` and `env`
        // live in boxes owned by the returned instance, which frees the component first.
        let comp = unsafe {
            (f.instantiate)(
                name.as_ptr(),
                if self.interface() == Interface::ModelExchange { fmi2ModelExchange } else { fmi2CoSimulation },
                inner.guid.as_ptr(),
                inner.resource_location.as_ptr(),
                &*callbacks,
                opts.visible as fmi2Boolean,
                opts.logging_on as fmi2Boolean,
            )
        };
        (comp, callbacks)
    }

    /// `fmi3InstantiateCoSimulation` without event mode, early return or intermediate updates,
    /// or `fmi3InstantiateModelExchange`; `env` the instance environment the log callback
    /// receives.
    fn instantiate_fmi3(&self, name: &CString, env: *mut c_void, opts: &InstanceOptions) -> *mut c_void {
        let inner = &self.inner;
        let f = match inner.library.interface {
            InterfaceApi::Cs3(f) => f,
            InterfaceApi::Me3(f) => {
                // SAFETY: as for FMI 2.0; `env` lives in a box owned by the returned instance.
                return unsafe {
                    (f.instantiate_model_exchange)(
                        name.as_ptr(),
                        inner.guid.as_ptr(),
                        inner.resource_location.as_ptr(),
                        opts.visible as u8,
                        opts.logging_on as u8,
                        env,
                        Some(fmi3_log_message),
                    )
                };
            }
            InterfaceApi::Cs2(_) | InterfaceApi::Me2(_) => unreachable!("an FMI 3.0 library has FMI 3.0 interface functions"),
        };
        // SAFETY: as for FMI 2.0; `env` lives in a box owned by the returned instance.
        unsafe {
            (f.instantiate_co_simulation)(
                name.as_ptr(),
                inner.guid.as_ptr(),
                inner.resource_location.as_ptr(),
                opts.visible as u8,
                opts.logging_on as u8,
                0,
                0,
                std::ptr::null(),
                0,
                env,
                Some(fmi3_log_message),
                None,
            )
        }
    }
}

/// Calls `table.function(comp, args...)` and checks the status it returns.
macro_rules! call {
    ($self:ident, $fname:literal, $table:ident . $f:ident ( $($arg:expr),* )) => {{
        $self.guard()?;
        // SAFETY: `comp` is a live component of this library; arguments are checked by the
        // callers (slice lengths, NUL-terminated strings).
        let raw = unsafe { ($table.$f)($self.comp $(, $arg)*) };
        $self.check($fname, raw)
    }};
}

/// The Boolean buffer of one chunk of a getter or setter call: `fmi2Boolean` is an `int`,
/// `fmi3Boolean` one byte; both are passed as arrays of their own type.
const BOOL_CHUNK: usize = 64;

impl Instance {
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn fmu(&self) -> &Fmu {
        &self.fmu
    }

    /// The communication point of the last `do_step` call, or for Model Exchange the time of
    /// the last `set_time` (NaN before the first).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The FMU's most recent log messages, oldest first.
    pub fn recent_messages(&self) -> Vec<String> {
        self.env.recent()
    }

    /// The raw component and FMI 2.0 function table, for tests that drive the C API
    /// directly; `None` for an FMI 3.0 instance.
    ///
    /// # Safety
    /// The caller must follow the FMI 2.0 calling sequence and must not free the component.
    pub unsafe fn raw(&self) -> Option<(fmi2Component, &Functions)> {
        match &self.api {
            Api::Fmi2(f) => Some((self.comp, f)),
            Api::Fmi3(_) => None,
        }
    }

    #[inline]
    fn guard(&self) -> Result<(), FmiError> {
        if self.fmu.inner.fatal.load(Ordering::Relaxed) { Err(self.fatal_error()) } else { Ok(()) }
    }

    /// Out of line, so that a call's checks cost no register saves for their messages.
    #[cold]
    #[inline(never)]
    fn fatal_error(&self) -> FmiError {
        FmiError::Fatal { instance: self.name.clone() }
    }

    #[inline]
    fn check(&mut self, function: &'static str, raw: c_int) -> Result<fmi2Status, FmiError> {
        if raw == fmi2Status::fmi2OK as c_int { Ok(fmi2Status::fmi2OK) } else { self.check_slow(function, raw) }
    }

    #[cold]
    #[inline(never)]
    fn check_slow(&mut self, function: &'static str, raw: c_int) -> Result<fmi2Status, FmiError> {
        let fmi3 = matches!(self.api, Api::Fmi3(_));
        let status = match fmi2Status::from_raw(raw) {
            Some(fmi2Status::fmi2Warning) => return Ok(fmi2Status::fmi2Warning),
            Some(fmi2Status::fmi2Pending) if fmi3 => ReturnedStatus::Invalid(raw),
            Some(s) if fmi3 => ReturnedStatus::Fmi3(s),
            Some(s) => ReturnedStatus::Known(s),
            None => ReturnedStatus::Invalid(raw),
        };
        match status.status() {
            Some(fmi2Status::fmi2Fatal) | None => {
                // An invalid status means the binary is not behaving as the standard says: treat as fatal.
                self.fmu.inner.fatal.store(true, Ordering::Release);
            }
            Some(fmi2Status::fmi2Error) => self.failed = true,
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

    /// Whether a call returned an error status (the instance can then only be reset or freed).
    pub fn has_failed(&self) -> bool {
        self.failed
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), FmiError> {
        let function = if self.fmu.is_fmi3() { "fmi3SetDebugLogging" } else { "fmi2SetDebugLogging" };
        let cs: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c))
            .collect::<Result<_, _>>()
            .map_err(|_| FmiError::NulInString { instance: self.name.clone(), function })?;
        let ptrs: Vec<fmi2String> = cs.iter().map(|c| c.as_ptr()).collect();
        let p = if ptrs.is_empty() { std::ptr::null() } else { ptrs.as_ptr() };
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2SetDebugLogging", f.set_debug_logging(on as fmi2Boolean, ptrs.len(), p)),
            Api::Fmi3(f) => call!(self, "fmi3SetDebugLogging", f.set_debug_logging(on as u8, ptrs.len(), p)),
        }
        .map(drop)
    }

    /// FMI 2.0: `fmi2SetupExperiment`. FMI 3.0 has no such call: the values are kept and
    /// passed to `fmi3EnterInitializationMode`.
    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Result<(), FmiError> {
        self.experiment = Experiment { tolerance, start, stop };
        let r = match &self.api {
            Api::Fmi2(f) => call!(
                self,
                "fmi2SetupExperiment",
                f.setup_experiment(
                    tolerance.is_some() as fmi2Boolean,
                    tolerance.unwrap_or(0.0),
                    start,
                    stop.is_some() as fmi2Boolean,
                    stop.unwrap_or(0.0)
                )
            ),
            Api::Fmi3(_) => self.guard().map(|()| fmi2Status::fmi2OK),
        };
        self.time = start;
        r.map(drop)
    }

    pub fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        let e = self.experiment;
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2EnterInitializationMode", f.enter_initialization_mode()),
            Api::Fmi3(f) => call!(
                self,
                "fmi3EnterInitializationMode",
                f.enter_initialization_mode(
                    e.tolerance.is_some() as u8,
                    e.tolerance.unwrap_or(0.0),
                    e.start,
                    e.stop.is_some() as u8,
                    e.stop.unwrap_or(0.0)
                )
            ),
        }
        .map(drop)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2ExitInitializationMode", f.exit_initialization_mode()),
            Api::Fmi3(f) => call!(self, "fmi3ExitInitializationMode", f.exit_initialization_mode()),
        }
        .map(drop)
    }

    /// FMI 3.0's `fmi3EnterConfigurationMode` (for structural parameters); FMI 2.0 has none.
    pub fn enter_configuration_mode(&mut self) -> Result<(), FmiError> {
        match &self.api {
            Api::Fmi3(f) => call!(self, "fmi3EnterConfigurationMode", f.enter_configuration_mode()).map(drop),
            Api::Fmi2(_) => Err(self.unsupported("Configuration Mode (FMI 3.0 only)")),
        }
    }

    /// FMI 3.0's `fmi3ExitConfigurationMode`; FMI 2.0 has none.
    pub fn exit_configuration_mode(&mut self) -> Result<(), FmiError> {
        match &self.api {
            Api::Fmi3(f) => call!(self, "fmi3ExitConfigurationMode", f.exit_configuration_mode()).map(drop),
            Api::Fmi2(_) => Err(self.unsupported("Configuration Mode (FMI 3.0 only)")),
        }
    }

    pub fn terminate(&mut self) -> Result<(), FmiError> {
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2Terminate", f.terminate()),
            Api::Fmi3(f) => call!(self, "fmi3Terminate", f.terminate()),
        }
        .map(drop)
    }

    pub fn reset(&mut self) -> Result<(), FmiError> {
        let r = match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2Reset", f.reset()),
            Api::Fmi3(f) => call!(self, "fmi3Reset", f.reset()),
        };
        if r.is_ok() {
            self.failed = false;
            self.time = f64::NAN;
        }
        r.map(drop)
    }

    fn unsupported(&self, capability: &'static str) -> FmiError {
        FmiError::Unsupported { instance: self.name.clone(), capability }
    }

    /// Refuses `count` value references with `values` values; `function` is named by
    /// version ([`Instance::name_of`]) only when it does.
    #[inline]
    fn lengths(&self, function: (&'static str, &'static str), count: usize, values: usize) -> Result<(), FmiError> {
        if count == values { Ok(()) } else { Err(self.length_mismatch(function, count, values)) }
    }

    #[cold]
    #[inline(never)]
    fn length_mismatch(&self, (fmi2, fmi3): (&'static str, &'static str), count: usize, values: usize) -> FmiError {
        FmiError::LengthMismatch { instance: self.name.clone(), function: self.name_of(fmi2, fmi3), count, values }
    }

    /// The function name of a getter or setter in this instance's version.
    fn name_of(&self, fmi2: &'static str, fmi3: &'static str) -> &'static str {
        if matches!(self.api, Api::Fmi3(_)) { fmi3 } else { fmi2 }
    }

    #[inline(always)]
    pub fn get_reals(&mut self, vrs: &[RealRef], out: &mut [f64]) -> Result<(), FmiError> {
        self.lengths(("fmi2GetReal", "fmi3GetFloat64"), vrs.len(), out.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        let (vr, n, values) = (vrs.as_ptr().cast(), vrs.len(), out.as_mut_ptr());
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2GetReal", f.get_real(vr, n, values)),
            Api::Fmi3(f) => call!(self, "fmi3GetFloat64", f.get_float64(vr, n, values, n)),
        }
        .map(drop)
    }

    /// The elements of an FMI 3.0 `Float64` array, row-major, into `out` (`array.len` of
    /// them): one `fmi3GetFloat64` of one value reference.
    pub fn get_real_array(&mut self, array: RealArrayRef, out: &mut [f64]) -> Result<(), FmiError> {
        if out.len() != array.len {
            return Err(FmiError::ArrayLength { instance: self.name.clone(), vr: array.vr.0, len: array.len, values: out.len() });
        }
        let (vr, values, n) = (std::ptr::from_ref(&array.vr).cast(), out.as_mut_ptr(), out.len());
        match &self.api {
            Api::Fmi3(f) => call!(self, "fmi3GetFloat64", f.get_float64(vr, 1, values, n)).map(drop),
            Api::Fmi2(_) => Err(self.unsupported("arrays (FMI 3.0 only)")),
        }
    }

    /// An FMI 3.0 `Float64` array with the sizes this instance has now: each dimension that
    /// is a structural parameter read with `fmi3GetUInt64` (after initialization, or after
    /// Configuration Mode, the value the FMU works with). The handle reads every element with
    /// one `fmi3GetFloat64`; the dimensions name its columns. A size of 0 is an array of no
    /// elements; sizes whose product overflows are refused.
    pub fn real_array(&mut self, shape: &RealArrayShape) -> Result<(RealArrayRef, Vec<usize>), FmiError> {
        let mut dims = Vec::with_capacity(shape.dims.len());
        for d in &shape.dims {
            dims.push(match d {
                ArrayDimension::Fixed(n) => *n,
                ArrayDimension::Parameter { size, name } => {
                    let n = self.get_uint64(*size)?;
                    usize::try_from(n).map_err(|_| FmiError::NotArray {
                        fmu: self.fmu.model_name().to_string(),
                        name: shape.name.clone(),
                        why: format!("its size {name} = {n} does not fit in memory"),
                    })?
                }
            });
        }
        let array = super::fmu::array_ref(self.fmu.model_name(), shape, &dims)?;
        Ok((array, dims))
    }

    /// FMI 3.0 `fmi3GetUInt64`; FMI 2.0 has no such type.
    pub fn get_uint64s(&mut self, vrs: &[UInt64Ref], out: &mut [u64]) -> Result<(), FmiError> {
        self.lengths(("fmi3GetUInt64", "fmi3GetUInt64"), vrs.len(), out.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        let (vr, n, values) = (vrs.as_ptr().cast(), vrs.len(), out.as_mut_ptr());
        match &self.api {
            Api::Fmi3(f) => call!(self, "fmi3GetUInt64", f.get_uint64(vr, n, values, n)).map(drop),
            Api::Fmi2(_) => Err(self.unsupported("UInt64 variables (FMI 3.0 only)")),
        }
    }

    /// FMI 3.0 `fmi3SetUInt64` (a structural parameter only in Configuration Mode).
    pub fn set_uint64s(&mut self, vrs: &[UInt64Ref], values: &[u64]) -> Result<(), FmiError> {
        self.lengths(("fmi3SetUInt64", "fmi3SetUInt64"), vrs.len(), values.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        let (vr, n, values) = (vrs.as_ptr().cast(), vrs.len(), values.as_ptr());
        match &self.api {
            Api::Fmi3(f) => call!(self, "fmi3SetUInt64", f.set_uint64(vr, n, values, n)).map(drop),
            Api::Fmi2(_) => Err(self.unsupported("UInt64 variables (FMI 3.0 only)")),
        }
    }

    pub fn get_uint64(&mut self, vr: UInt64Ref) -> Result<u64, FmiError> {
        let mut v = [0];
        self.get_uint64s(&[vr], &mut v)?;
        Ok(v[0])
    }

    pub fn set_uint64(&mut self, vr: UInt64Ref, value: u64) -> Result<(), FmiError> {
        self.set_uint64s(&[vr], &[value])
    }

    #[inline]
    pub fn set_reals(&mut self, vrs: &[RealRef], values: &[f64]) -> Result<(), FmiError> {
        self.lengths(("fmi2SetReal", "fmi3SetFloat64"), vrs.len(), values.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        let (vr, n, values) = (vrs.as_ptr().cast(), vrs.len(), values.as_ptr());
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2SetReal", f.set_real(vr, n, values)),
            Api::Fmi3(f) => call!(self, "fmi3SetFloat64", f.set_float64(vr, n, values, n)),
        }
        .map(drop)
    }

    pub fn get_integers(&mut self, vrs: &[IntegerRef], out: &mut [i32]) -> Result<(), FmiError> {
        self.lengths(("fmi2GetInteger", "fmi3GetInt32"), vrs.len(), out.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        let (vr, n, values) = (vrs.as_ptr().cast(), vrs.len(), out.as_mut_ptr());
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2GetInteger", f.get_integer(vr, n, values)),
            Api::Fmi3(f) => call!(self, "fmi3GetInt32", f.get_int32(vr, n, values, n)),
        }
        .map(drop)
    }

    pub fn set_integers(&mut self, vrs: &[IntegerRef], values: &[i32]) -> Result<(), FmiError> {
        self.lengths(("fmi2SetInteger", "fmi3SetInt32"), vrs.len(), values.len())?;
        if vrs.is_empty() {
            return Ok(());
        }
        let (vr, n, values) = (vrs.as_ptr().cast(), vrs.len(), values.as_ptr());
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2SetInteger", f.set_integer(vr, n, values)),
            Api::Fmi3(f) => call!(self, "fmi3SetInt32", f.set_int32(vr, n, values, n)),
        }
        .map(drop)
    }

    pub fn get_booleans(&mut self, vrs: &[BooleanRef], out: &mut [bool]) -> Result<(), FmiError> {
        self.lengths(("fmi2GetBoolean", "fmi3GetBoolean"), vrs.len(), out.len())?;
        let mut buf2 = [0 as fmi2Boolean; BOOL_CHUNK];
        let mut buf3 = [0u8; BOOL_CHUNK];
        for (vr, o) in vrs.chunks(BOOL_CHUNK).zip(out.chunks_mut(BOOL_CHUNK)) {
            let (p, n) = (vr.as_ptr().cast(), vr.len());
            match &self.api {
                Api::Fmi2(f) => {
                    call!(self, "fmi2GetBoolean", f.get_boolean(p, n, buf2.as_mut_ptr()))?;
                    o.iter_mut().zip(&buf2).for_each(|(dst, src)| *dst = *src != fmi2False);
                }
                Api::Fmi3(f) => {
                    call!(self, "fmi3GetBoolean", f.get_boolean(p, n, buf3.as_mut_ptr(), n))?;
                    o.iter_mut().zip(&buf3).for_each(|(dst, src)| *dst = *src != 0);
                }
            }
        }
        Ok(())
    }

    pub fn set_booleans(&mut self, vrs: &[BooleanRef], values: &[bool]) -> Result<(), FmiError> {
        self.lengths(("fmi2SetBoolean", "fmi3SetBoolean"), vrs.len(), values.len())?;
        let mut buf2 = [0 as fmi2Boolean; BOOL_CHUNK];
        let mut buf3 = [0u8; BOOL_CHUNK];
        for (vr, v) in vrs.chunks(BOOL_CHUNK).zip(values.chunks(BOOL_CHUNK)) {
            let (p, n) = (vr.as_ptr().cast(), vr.len());
            match &self.api {
                Api::Fmi2(f) => {
                    buf2.iter_mut().zip(v).for_each(|(dst, src)| *dst = if *src { fmi2True } else { fmi2False });
                    call!(self, "fmi2SetBoolean", f.set_boolean(p, n, buf2.as_ptr()))?;
                }
                Api::Fmi3(f) => {
                    buf3.iter_mut().zip(v).for_each(|(dst, src)| *dst = u8::from(*src));
                    call!(self, "fmi3SetBoolean", f.set_boolean(p, n, buf3.as_ptr(), n))?;
                }
            }
        }
        Ok(())
    }

    pub fn get_strings(&mut self, vrs: &[StringRef]) -> Result<Vec<String>, FmiError> {
        if vrs.is_empty() {
            return Ok(Vec::new());
        }
        let function = self.name_of("fmi2GetString", "fmi3GetString");
        let mut ptrs = vec![std::ptr::null::<c_char>(); vrs.len()];
        let (vr, n, values) = (vrs.as_ptr().cast(), vrs.len(), ptrs.as_mut_ptr());
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2GetString", f.get_string(vr, n, values)),
            Api::Fmi3(f) => call!(self, "fmi3GetString", f.get_string(vr, n, values, n)),
        }?;
        ptrs.iter()
            .map(|&p| {
                if p.is_null() {
                    Err(FmiError::NullPointer { instance: self.name.clone(), function })
                } else {
                    // SAFETY: the FMU returned NUL-terminated strings valid until its next call.
                    Ok(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
                }
            })
            .collect()
    }

    pub fn set_strings(&mut self, vrs: &[StringRef], values: &[&str]) -> Result<(), FmiError> {
        self.lengths(("fmi2SetString", "fmi3SetString"), vrs.len(), values.len())?;
        let function = self.name_of("fmi2SetString", "fmi3SetString");
        if vrs.is_empty() {
            return Ok(());
        }
        let cs: Vec<CString> = values
            .iter()
            .map(|s| CString::new(*s))
            .collect::<Result<_, _>>()
            .map_err(|_| FmiError::NulInString { instance: self.name.clone(), function })?;
        let ptrs: Vec<fmi2String> = cs.iter().map(|c| c.as_ptr()).collect();
        let (vr, n, values) = (vrs.as_ptr().cast(), vrs.len(), ptrs.as_ptr());
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2SetString", f.set_string(vr, n, values)),
            Api::Fmi3(f) => call!(self, "fmi3SetString", f.set_string(vr, n, values, n)),
        }
        .map(drop)
    }

    #[inline]
    pub fn get_real(&mut self, vr: RealRef) -> Result<f64, FmiError> {
        let mut v = [0.0];
        self.get_reals(&[vr], &mut v)?;
        Ok(v[0])
    }
    #[inline]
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

    /// Advances from `t` by `h`. A discarded step comes back as `Ok(StepStatus::Discard)`;
    /// so does an FMI 3.0 early return (`earlyReturn`), which the importer never allows but
    /// an FMU might still report; a request to end the simulation as
    /// `Ok(StepStatus::Terminate)`. FMI 3.0's `eventHandlingNeeded` is refused: instances are
    /// made without event mode.
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64, no_set_prior: bool) -> Result<StepStatus, FmiError> {
        self.guard()?;
        self.time = t;
        let (raw, early) = match &self.iface {
            // SAFETY: live component; scalar arguments only.
            InterfaceApi::Cs2(f) => (unsafe { (f.do_step)(self.comp, t, h, no_set_prior as fmi2Boolean) }, false),
            InterfaceApi::Cs3(f) => {
                let do_step = f.do_step;
                self.do_step_fmi3(do_step, t, h, no_set_prior)?
            }
            InterfaceApi::Me2(_) | InterfaceApi::Me3(_) => return Err(self.not_co_simulation()),
        };
        if raw == fmi2Status::fmi2OK as c_int && !early {
            self.time = t + h;
            return Ok(StepStatus::Ok);
        }
        self.step_outcome(raw, early, t + h)
    }

    /// What a step that did not simply succeed means: a discard, a request to end the
    /// simulation, a warning (the instance then at `end`), or an error. Out of line: the master's loop inlines `do_step`.
    #[cold]
    #[inline(never)]
    fn step_outcome(&mut self, raw: c_int, early: bool, end: f64) -> Result<StepStatus, FmiError> {
        if raw == fmi2Status::fmi2Discard as c_int {
            // An FMU without the status functions (they may answer fmi2Discard) only discarded.
            let terminated = matches!(self.terminated_status(), Ok(true));
            return Ok(if terminated { StepStatus::Terminate } else { StepStatus::Discard });
        }
        let s = self.check(self.name_of("fmi2DoStep", "fmi3DoStep"), raw)?;
        if self.last_step.terminate {
            let last = self.last_step.last_successful_time;
            self.time = if last.is_finite() { last } else { end };
            return Ok(StepStatus::Terminate);
        }
        if early {
            return Ok(StepStatus::Discard);
        }
        self.time = end;
        Ok(if s == fmi2Status::fmi2Warning { StepStatus::Warning } else { StepStatus::Ok })
    }

    /// `fmi3DoStep` with its out-arguments: the raw status and whether the step needs a second
    /// look (it returned early, or asked to end the simulation). Out of line, so that the FMI 2.0 path of `do_step` stays a short function (its
    /// four out-arguments cost every caller of an inlined `do_step` register saves).
    #[inline(never)]
    fn do_step_fmi3(&mut self, do_step: fmi3_types::fmi3DoStepTYPE, t: f64, h: f64, no_set_prior: bool) -> Result<(c_int, bool), FmiError> {
        let (mut event, mut terminate, mut early) = (0u8, 0u8, 0u8);
        let mut last = f64::NAN;
        // SAFETY: live instance; the out-arguments are valid for the call.
        let raw = unsafe { do_step(self.comp, t, h, no_set_prior as u8, &mut event, &mut terminate, &mut early, &mut last) };
        self.last_step = StepReport { terminate: terminate != 0, last_successful_time: last };
        if event != 0 && raw <= fmi2Status::fmi2Warning as c_int {
            return Err(self.unsupported("event mode (fmi3DoStep set eventHandlingNeeded, but the instance was made without it)"));
        }
        Ok((raw, early != 0 || terminate != 0))
    }

    /// `fmi2CancelStep`; FMI 3.0 has no such function.
    pub fn cancel_step(&mut self) -> Result<(), FmiError> {
        match &self.iface {
            InterfaceApi::Cs2(f) => call!(self, "fmi2CancelStep", f.cancel_step()).map(drop),
            InterfaceApi::Cs3(_) => Err(self.unsupported("cancelling a step (FMI 2.0 only)")),
            InterfaceApi::Me2(_) | InterfaceApi::Me3(_) => Err(self.not_co_simulation()),
        }
    }

    /// The error of a co-simulation call on a Model Exchange instance. Out of line: `do_step`
    /// is inlined into the master's loop.
    #[cold]
    #[inline(never)]
    fn not_co_simulation(&self) -> FmiError {
        self.unsupported("co-simulation calls (the instance was made for Model Exchange)")
    }

    /// After a discarded step: FMI 2.0 `fmi2GetRealStatus(fmi2LastSuccessfulTime)`, FMI 3.0
    /// the `lastSuccessfulTime` the last `fmi3DoStep` returned.
    pub fn last_successful_time(&mut self) -> Result<f64, FmiError> {
        match &self.iface {
            InterfaceApi::Cs2(f) => {
                let mut t = 0.0;
                call!(self, "fmi2GetRealStatus", f.get_real_status(fmi2LastSuccessfulTime, &mut t))?;
                Ok(t)
            }
            InterfaceApi::Cs3(_) => Ok(self.last_step.last_successful_time),
            InterfaceApi::Me2(_) | InterfaceApi::Me3(_) => Err(self.not_co_simulation()),
        }
    }

    /// Whether the FMU wants the simulation to end: FMI 2.0 `fmi2GetBooleanStatus(fmi2Terminated)`,
    /// FMI 3.0 the `terminateSimulation` of the last `fmi3DoStep`.
    pub fn terminated_status(&mut self) -> Result<bool, FmiError> {
        match &self.iface {
            InterfaceApi::Cs2(f) => {
                let mut b: fmi2Boolean = 0;
                call!(self, "fmi2GetBooleanStatus", f.get_boolean_status(fmi2Terminated, &mut b))?;
                Ok(b != fmi2False)
            }
            InterfaceApi::Cs3(_) => Ok(self.last_step.terminate),
            InterfaceApi::Me2(_) | InterfaceApi::Me3(_) => Err(self.not_co_simulation()),
        }
    }

    fn require_states(&self) -> Result<(), FmiError> {
        if self.fmu.inner.capabilities.get_and_set_state {
            Ok(())
        } else {
            Err(self.unsupported(self.name_of("canGetAndSetFMUstate", "canGetAndSetFMUState")))
        }
    }

    fn require_serialization(&self) -> Result<(), FmiError> {
        if self.fmu.inner.capabilities.serialize_state {
            Ok(())
        } else {
            Err(self.unsupported(self.name_of("canSerializeFMUstate", "canSerializeFMUState")))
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
            // SAFETY: `p` came from this component's get/deserialize state function.
            let (function, raw) = match &self.api {
                Api::Fmi2(f) => ("fmi2FreeFMUstate", unsafe { (f.free_fmu_state)(self.comp, &mut p) }),
                Api::Fmi3(f) => ("fmi3FreeFMUState", unsafe { (f.free_fmu_state)(self.comp, &mut p) }),
            };
            let _ = self.check(function, raw);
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

    /// The get-state call into `p` (a new state when NULL, else overwriting that one).
    fn get_state_into(&mut self, p: &mut fmi2FMUstate) -> Result<(), FmiError> {
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2GetFMUstate", f.get_fmu_state(p)),
            Api::Fmi3(f) => call!(self, "fmi3GetFMUState", f.get_fmu_state(p)),
        }
        .map(drop)
    }

    pub fn get_fmu_state(&mut self) -> Result<FmuState, FmiError> {
        self.require_states()?;
        self.sweep_states();
        let mut p: fmi2FMUstate = std::ptr::null_mut();
        self.get_state_into(&mut p)?;
        if p.is_null() {
            return Err(FmiError::NullPointer {
                instance: self.name.clone(),
                function: self.name_of("fmi2GetFMUstate", "fmi3GetFMUState"),
            });
        }
        Ok(self.adopt(p))
    }

    /// Overwrites a saved state with the current one (no new allocation in the FMU).
    pub fn update_fmu_state(&mut self, state: &mut FmuState) -> Result<(), FmiError> {
        self.own(state)?;
        let mut p = state.cell.ptr.load(Ordering::Acquire);
        self.get_state_into(&mut p)?;
        state.cell.ptr.store(p, Ordering::Release);
        Ok(())
    }

    pub fn set_fmu_state(&mut self, state: &FmuState) -> Result<(), FmiError> {
        self.own(state)?;
        let p = state.cell.ptr.load(Ordering::Acquire);
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2SetFMUstate", f.set_fmu_state(p)),
            Api::Fmi3(f) => call!(self, "fmi3SetFMUState", f.set_fmu_state(p)),
        }
        .map(drop)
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
        self.require_serialization()?;
        let p = state.cell.ptr.load(Ordering::Acquire);
        let mut size = 0usize;
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2SerializedFMUstateSize", f.serialized_fmu_state_size(p, &mut size)),
            Api::Fmi3(f) => call!(self, "fmi3SerializedFMUStateSize", f.serialized_fmu_state_size(p, &mut size)),
        }?;
        let mut bytes = vec![0u8; size];
        let out = bytes.as_mut_ptr();
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2SerializeFMUstate", f.serialize_fmu_state(p, out.cast(), size)),
            Api::Fmi3(f) => call!(self, "fmi3SerializeFMUState", f.serialize_fmu_state(p, out, size)),
        }?;
        Ok(bytes)
    }

    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<FmuState, FmiError> {
        self.require_serialization()?;
        self.sweep_states();
        let mut p: fmi2FMUstate = std::ptr::null_mut();
        let (data, n) = (bytes.as_ptr(), bytes.len());
        match &self.api {
            Api::Fmi2(f) => call!(self, "fmi2DeSerializeFMUstate", f.de_serialize_fmu_state(data.cast(), n, &mut p)),
            Api::Fmi3(f) => call!(self, "fmi3DeserializeFMUState", f.deserialize_fmu_state(data, n, &mut p)),
        }?;
        if p.is_null() {
            let function = self.name_of("fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState");
            return Err(FmiError::NullPointer { instance: self.name.clone(), function });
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
            // SAFETY: the component is live and freed exactly once; after a fatal error the
            // standard forbids any further call, so it is leaked instead.
            match &self.api {
                Api::Fmi2(f) => unsafe { (f.free_instance)(self.comp) },
                Api::Fmi3(f) => unsafe { (f.free_instance)(self.comp) },
            }
        }
        self.fmu.inner.live_instances.fetch_sub(1, Ordering::AcqRel);
    }
}

mod model_exchange;
pub use model_exchange::{DiscreteStates, IntegratorStep};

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
