//! A raw loader of the project's FMU binaries for ABI tests: every one of the 44 functions
//! (34 common and co-simulation, 10 Model Exchange) as a C function pointer, with no safety
//! net, so tests can make the calls a careless or hostile importer would make.

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub use fmi2_types::*;

pub mod fmi3;

unsafe extern "C" {
    fn abi_logger(env: *mut c_void, instance: fmi2String, status: c_int, category: fmi2String, format: fmi2String, ...);
}

macro_rules! api {
    ($($name:ident : $ty:ty),* $(,)?) => {
        /// The 34 functions of one loaded binary.
        #[allow(non_snake_case)]
        pub struct Api {
            _lib: libloading::Library,
            $(pub $name: $ty,)*
        }
        impl Api {
            #[allow(non_snake_case)]
            fn resolve(lib: libloading::Library) -> Result<Api, String> {
                // SAFETY: the symbols are declared with the FMI 2.0 signatures.
                unsafe {
                    $(let $name = *lib
                        .get::<$ty>(concat!(stringify!($name), "\0").as_bytes())
                        .map_err(|e| format!("{}: {e}", stringify!($name)))?;)*
                    Ok(Api { _lib: lib, $($name,)* })
                }
            }
        }
    };
}

api! {
    fmi2GetTypesPlatform: fmi2GetTypesPlatformTYPE,
    fmi2GetVersion: fmi2GetVersionTYPE,
    fmi2SetDebugLogging: fmi2SetDebugLoggingTYPE,
    fmi2Instantiate: fmi2InstantiateTYPE,
    fmi2FreeInstance: fmi2FreeInstanceTYPE,
    fmi2SetupExperiment: fmi2SetupExperimentTYPE,
    fmi2EnterInitializationMode: fmi2EnterInitializationModeTYPE,
    fmi2ExitInitializationMode: fmi2ExitInitializationModeTYPE,
    fmi2Terminate: fmi2TerminateTYPE,
    fmi2Reset: fmi2ResetTYPE,
    fmi2GetReal: fmi2GetRealTYPE,
    fmi2GetInteger: fmi2GetIntegerTYPE,
    fmi2GetBoolean: fmi2GetBooleanTYPE,
    fmi2GetString: fmi2GetStringTYPE,
    fmi2SetReal: fmi2SetRealTYPE,
    fmi2SetInteger: fmi2SetIntegerTYPE,
    fmi2SetBoolean: fmi2SetBooleanTYPE,
    fmi2SetString: fmi2SetStringTYPE,
    fmi2GetFMUstate: fmi2GetFMUstateTYPE,
    fmi2SetFMUstate: fmi2SetFMUstateTYPE,
    fmi2FreeFMUstate: fmi2FreeFMUstateTYPE,
    fmi2SerializedFMUstateSize: fmi2SerializedFMUstateSizeTYPE,
    fmi2SerializeFMUstate: fmi2SerializeFMUstateTYPE,
    fmi2DeSerializeFMUstate: fmi2DeSerializeFMUstateTYPE,
    fmi2GetDirectionalDerivative: fmi2GetDirectionalDerivativeTYPE,
    fmi2SetRealInputDerivatives: fmi2SetRealInputDerivativesTYPE,
    fmi2GetRealOutputDerivatives: fmi2GetRealOutputDerivativesTYPE,
    fmi2DoStep: fmi2DoStepTYPE,
    fmi2CancelStep: fmi2CancelStepTYPE,
    fmi2GetStatus: fmi2GetStatusTYPE,
    fmi2GetRealStatus: fmi2GetRealStatusTYPE,
    fmi2GetIntegerStatus: fmi2GetIntegerStatusTYPE,
    fmi2GetBooleanStatus: fmi2GetBooleanStatusTYPE,
    fmi2GetStringStatus: fmi2GetStringStatusTYPE,
}

/// The 10 Model Exchange functions of one loaded binary.
#[allow(non_snake_case)]
pub struct MeApi {
    pub fmi2EnterEventMode: fmi2EnterEventModeTYPE,
    pub fmi2NewDiscreteStates: fmi2NewDiscreteStatesTYPE,
    pub fmi2EnterContinuousTimeMode: fmi2EnterContinuousTimeModeTYPE,
    pub fmi2CompletedIntegratorStep: fmi2CompletedIntegratorStepTYPE,
    pub fmi2SetTime: fmi2SetTimeTYPE,
    pub fmi2SetContinuousStates: fmi2SetContinuousStatesTYPE,
    pub fmi2GetDerivatives: fmi2GetDerivativesTYPE,
    pub fmi2GetEventIndicators: fmi2GetEventIndicatorsTYPE,
    pub fmi2GetContinuousStates: fmi2GetContinuousStatesTYPE,
    pub fmi2GetNominalsOfContinuousStates: fmi2GetNominalsOfContinuousStatesTYPE,
}

impl MeApi {
    fn resolve(lib: &libloading::Library) -> Result<MeApi, String> {
        // SAFETY: the symbols are declared with the FMI 2.0 signatures.
        unsafe {
            macro_rules! get {
                ($name:ident) => {
                    *lib.get(concat!(stringify!($name), "\0").as_bytes()).map_err(|e| format!("{}: {e}", stringify!($name)))?
                };
            }
            Ok(MeApi {
                fmi2EnterEventMode: get!(fmi2EnterEventMode),
                fmi2NewDiscreteStates: get!(fmi2NewDiscreteStates),
                fmi2EnterContinuousTimeMode: get!(fmi2EnterContinuousTimeMode),
                fmi2CompletedIntegratorStep: get!(fmi2CompletedIntegratorStep),
                fmi2SetTime: get!(fmi2SetTime),
                fmi2SetContinuousStates: get!(fmi2SetContinuousStates),
                fmi2GetDerivatives: get!(fmi2GetDerivatives),
                fmi2GetEventIndicators: get!(fmi2GetEventIndicators),
                fmi2GetContinuousStates: get!(fmi2GetContinuousStates),
                fmi2GetNominalsOfContinuousStates: get!(fmi2GetNominalsOfContinuousStates),
            })
        }
    }
}

/// The states of a Model Exchange instance, the same in FMI 2.0 (section 3.2.3) and FMI 3.0
/// (section 3.2): both versions' call-state matrices walk them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Me {
    Instantiated,
    InitializationMode,
    EventMode,
    ContinuousTimeMode,
    Terminated,
    Error,
}
pub const ME_STATES: [Me; 6] = [Me::Instantiated, Me::InitializationMode, Me::EventMode, Me::ContinuousTimeMode, Me::Terminated, Me::Error];

/// The index of the state in the FMU state bytes, either version's (see `Raw::state_index`).
pub fn me_index(s: Me) -> u8 {
    match s {
        Me::Instantiated => 0,
        Me::InitializationMode => 1,
        Me::Terminated => 3,
        Me::Error => 4,
        Me::EventMode => 5,
        Me::ContinuousTimeMode => 6,
    }
}

pub const OK: c_int = fmi2Status::fmi2OK as c_int;
pub const DISCARD: c_int = fmi2Status::fmi2Discard as c_int;
pub const ERROR: c_int = fmi2Status::fmi2Error as c_int;

/// One of the project's FMUs: its binary and its modelDescription.
pub struct Fmu {
    pub name: &'static str,
    pub api: Api,
    pub me: MeApi,
    pub md: fmi_description::ModelDescription,
    pub guid: CString,
}

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Where cargo put the FMU libraries it built for the running test binary: the FMU crates
/// are dev-dependencies of this package, so `cargo test` rebuilds them whenever their
/// source changed, and their `cdylib`s land beside the test executable (`target/<profile>/deps`).
/// `target/release/lib*.so` is not used: it is whatever the last `cargo build` left there.
pub fn library_path(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    let deps = exe.parent().expect("the test executable has a folder");
    deps.join(format!("lib{name}.so"))
}

impl Fmu {
    /// Loads the library `cargo test` built for this test binary (see [`library_path`]).
    pub fn load(name: &'static str) -> Fmu {
        let root = repo_root();
        let so = library_path(name);
        assert!(
            so.exists(),
            "{} is missing: run these tests with `cargo test -p fmu-abi-tests`, which builds the FMU crates first",
            so.display()
        );
        let xml = std::fs::read_to_string(root.join(format!("modelDescription/{name}.xml"))).unwrap();
        let md = fmi_description::ModelDescription::parse(&xml).unwrap();
        // SAFETY: our own library; its initializers are Rust's and do nothing unusual.
        let lib = unsafe { libloading::Library::new(&so) }.unwrap();
        let me = MeApi::resolve(&lib).unwrap();
        let api = Api::resolve(lib).unwrap();
        let guid = CString::new(md.guid.clone()).unwrap();
        Fmu { name, api, me, md, guid }
    }

    pub fn vr(&self, name: &str) -> u32 {
        self.md.variable(name).unwrap_or_else(|| panic!("{}: no variable {name}", self.name)).value_reference
    }
}

/// Messages the FMU sent to the logger.
#[derive(Default)]
pub struct Log {
    messages: Mutex<Vec<(c_int, String, String)>>,
}

impl Log {
    pub fn all(&self) -> Vec<(c_int, String, String)> {
        self.messages.lock().unwrap().clone()
    }
    pub fn clear(&self) {
        self.messages.lock().unwrap().clear();
    }
    pub fn last_error(&self) -> Option<String> {
        self.messages.lock().unwrap().iter().rev().find(|m| m.0 >= ERROR).map(|m| m.2.clone())
    }
    pub fn count(&self) -> usize {
        self.messages.lock().unwrap().len()
    }
}

unsafe extern "C" fn sink(ctx: *mut c_void, status: c_int, category: *const c_char, message: *const c_char) {
    let log = unsafe { &*(ctx as *const Log) };
    let category = unsafe { CStr::from_ptr(category) }.to_string_lossy().into_owned();
    let message = unsafe { CStr::from_ptr(message) }.to_string_lossy().into_owned();
    log.messages.lock().unwrap().push((status, category, message));
}

#[repr(C)]
struct Sink {
    f: unsafe extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char),
    ctx: *mut c_void,
}

/// The callbacks an importer passes to `fmi2Instantiate`, logging into a [`Log`].
/// Boxed so that the addresses handed to the FMU stay put.
pub struct Callbacks {
    pub log: Box<Log>,
    _sink: Box<Sink>,
    pub functions: Box<fmi2CallbackFunctions>,
}

unsafe impl Send for Callbacks {}
unsafe impl Sync for Callbacks {}

impl Callbacks {
    pub fn new() -> Callbacks {
        let log = Box::new(Log::default());
        let sink = Box::new(Sink { f: sink, ctx: &*log as *const Log as *mut c_void });
        let functions = Box::new(fmi2CallbackFunctions {
            logger: Some(abi_logger),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*sink as *const Sink as *mut c_void,
        });
        Callbacks { log, _sink: sink, functions }
    }
}

impl Default for Callbacks {
    fn default() -> Self {
        Self::new()
    }
}

/// A raw instance handle; freed on drop unless `forget` was called.
pub struct Raw<'a> {
    pub fmu: &'a Fmu,
    pub c: fmi2Component,
    pub callbacks: Callbacks,
}

unsafe impl Send for Raw<'_> {}

impl<'a> Raw<'a> {
    pub fn new(fmu: &'a Fmu) -> Raw<'a> {
        Raw::of_kind(fmu, fmi2CoSimulation)
    }

    /// An instance for Model Exchange.
    pub fn new_me(fmu: &'a Fmu) -> Raw<'a> {
        Raw::of_kind(fmu, fmi2ModelExchange)
    }

    fn of_kind(fmu: &'a Fmu, kind: fmi2Type) -> Raw<'a> {
        let callbacks = Callbacks::new();
        let c = unsafe {
            (fmu.api.fmi2Instantiate)(
                c"abi".as_ptr(),
                kind,
                fmu.guid.as_ptr(),
                c"file:///tmp".as_ptr(),
                &*callbacks.functions,
                fmi2False,
                fmi2False,
            )
        };
        assert!(!c.is_null(), "{} did not instantiate: {:?}", fmu.name, callbacks.log.all());
        Raw { fmu, c, callbacks }
    }

    pub fn initialized(fmu: &'a Fmu) -> Raw<'a> {
        let r = Raw::new(fmu);
        r.init();
        r
    }

    pub fn init(&self) {
        let a = &self.fmu.api;
        unsafe {
            assert_eq!((a.fmi2SetupExperiment)(self.c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!((a.fmi2EnterInitializationMode)(self.c), OK);
            assert_eq!((a.fmi2ExitInitializationMode)(self.c), OK);
        }
    }

    pub fn get(&self, name: &str) -> f64 {
        let mut v = f64::NAN;
        let vr = self.fmu.vr(name);
        assert_eq!(unsafe { (self.fmu.api.fmi2GetReal)(self.c, &vr, 1, &mut v) }, OK, "get {name}");
        v
    }

    pub fn set(&self, name: &str, value: f64) -> c_int {
        let vr = self.fmu.vr(name);
        unsafe { (self.fmu.api.fmi2SetReal)(self.c, &vr, 1, &value) }
    }

    pub fn set_int(&self, name: &str, value: i32) -> c_int {
        let vr = self.fmu.vr(name);
        unsafe { (self.fmu.api.fmi2SetInteger)(self.c, &vr, 1, &value) }
    }

    pub fn step(&self, t: f64, h: f64) -> c_int {
        unsafe { (self.fmu.api.fmi2DoStep)(self.c, t, h, fmi2True) }
    }

    /// The state machine's state, from the FMU state bytes (the first payload byte, after the
    /// 24-byte header, is its index: instantiated, initialization mode, step complete,
    /// terminated, error, event mode, continuous-time mode).
    pub fn state_index(&self) -> u8 {
        self.serialize_state()[24]
    }

    /// Takes an FMU state, serializes it and frees it: the bytes of the instance as it is.
    pub fn serialize_state(&self) -> Vec<u8> {
        let a = &self.fmu.api;
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        let mut size = 0;
        unsafe {
            assert_eq!((a.fmi2GetFMUstate)(self.c, &mut state), OK);
            assert_eq!((a.fmi2SerializedFMUstateSize)(self.c, state, &mut size), OK);
            let mut buf = vec![0u8; size];
            assert_eq!((a.fmi2SerializeFMUstate)(self.c, state, buf.as_mut_ptr() as *mut c_char, size), OK);
            assert_eq!((a.fmi2FreeFMUstate)(self.c, &mut state), OK);
            buf
        }
    }

    pub fn last_error(&self) -> String {
        self.callbacks.log.last_error().unwrap_or_default()
    }

    /// Hands the instance over to a test that frees it itself.
    pub fn forget(mut self) {
        self.c = std::ptr::null_mut();
    }
}

impl Drop for Raw<'_> {
    fn drop(&mut self) {
        if !self.c.is_null() {
            unsafe { (self.fmu.api.fmi2FreeInstance)(self.c) };
        }
    }
}

/// The two FMUs connected as the paper's loop, stepped through the C ABI: the ordering of
/// docs/design.md section 2 (set x, read u, set the plant's u, step both).
pub struct Loop<'a> {
    pub plant: Raw<'a>,
    pub ident: Raw<'a>,
    vr: [u32; 4],
    pub t: f64,
}

impl<'a> Loop<'a> {
    pub fn new(plant: &'a Fmu, ident: &'a Fmu) -> Loop<'a> {
        let vr = [plant.vr("x"), ident.vr("x"), ident.vr("u"), plant.vr("u")];
        Loop { plant: Raw::new(plant), ident: Raw::new(ident), vr, t: 0.0 }
    }

    pub fn init(&self) {
        self.plant.init();
        self.ident.init();
    }

    pub fn step(&mut self, h: f64) {
        let (p, i) = (&self.plant.fmu.api, &self.ident.fmu.api);
        let mut x = 0.0;
        let mut u = 0.0;
        unsafe {
            assert_eq!((p.fmi2GetReal)(self.plant.c, &self.vr[0], 1, &mut x), OK);
            assert_eq!((i.fmi2SetReal)(self.ident.c, &self.vr[1], 1, &x), OK);
            assert_eq!((i.fmi2GetReal)(self.ident.c, &self.vr[2], 1, &mut u), OK);
            assert_eq!((p.fmi2SetReal)(self.plant.c, &self.vr[3], 1, &u), OK);
            assert_eq!((p.fmi2DoStep)(self.plant.c, self.t, h, fmi2True), OK, "{}", self.plant.last_error());
            assert_eq!((i.fmi2DoStep)(self.ident.c, self.t, h, fmi2True), OK, "{}", self.ident.last_error());
        }
        self.t += h;
    }
}

/// Parameters that make a model's numbers blow up within a few steps, and the input that
/// excites the identifier meanwhile: how the state machine tests of both ABIs reach the
/// error state (a model failure, not a refused call).
pub fn blow_up_parameters(fmu: &str) -> &'static [(&'static str, f64)] {
    match fmu {
        "ServoPlant" => &[("v0", 1.0), ("gamma2", -1e300)],
        _ => &[("Gamma_gamma1", 1e300), ("Gamma_gamma2", 1e300), ("Gamma_b", 1e300)],
    }
}

/// The identifier's input `x` at time `t` while it is driven into the error state.
pub fn blow_up_input(t: f64) -> f64 {
    (t * 50.0).sin()
}

/// `n` with its digits in groups of three, as the documents print counts (`84 706`).
pub fn grouped(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// Fails unless the document (a path from the repository root) contains `text`: a figure
/// the calling test measured, so that the document cannot keep a number the code no longer
/// gives.
pub fn assert_documented(doc: &str, text: &str) {
    let path = repo_root().join(doc);
    let content = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(content.contains(text), "{doc} does not say {text:?}, which this test measured: update the document");
}

/// The number of continuous states and event indicators a test passes to the Model Exchange
/// functions of `fmu` (its own counts; the identifier, which has none, refuses every call).
pub fn me_sizes(fmu: &Fmu) -> (usize, usize) {
    (fmu.md.continuous_states().len(), fmu.md.number_of_event_indicators as usize)
}

/// One call of the Model Exchange function `function` with valid arguments (the instance's
/// own sizes and the time it is at); `None` for a function that is not one of them.
pub fn call_me(r: &Raw<'_>, function: &str) -> Option<c_int> {
    let a = &r.fmu.me;
    let c = r.c;
    let (n, nz) = me_sizes(r.fmu);
    let mut values = [0.0f64; 8];
    let (mut enter, mut terminate) = (fmi2True, fmi2True);
    let mut info = fmi2EventInfo {
        newDiscreteStatesNeeded: 0,
        terminateSimulation: 0,
        nominalsOfContinuousStatesChanged: 0,
        valuesOfContinuousStatesChanged: 0,
        nextEventTimeDefined: 0,
        nextEventTime: 0.0,
    };
    unsafe {
        Some(match function {
            "fmi2EnterEventMode" => (a.fmi2EnterEventMode)(c),
            "fmi2NewDiscreteStates" => (a.fmi2NewDiscreteStates)(c, &mut info),
            "fmi2EnterContinuousTimeMode" => (a.fmi2EnterContinuousTimeMode)(c),
            "fmi2CompletedIntegratorStep" => {
                let status = (a.fmi2CompletedIntegratorStep)(c, fmi2True, &mut enter, &mut terminate);
                if status == OK {
                    assert_eq!((enter, terminate), (fmi2False, fmi2False), "no step events, no termination");
                }
                status
            }
            "fmi2SetTime" => (a.fmi2SetTime)(c, 0.0),
            "fmi2SetContinuousStates" => (a.fmi2SetContinuousStates)(c, values.as_ptr(), n),
            "fmi2GetDerivatives" => (a.fmi2GetDerivatives)(c, values.as_mut_ptr(), n),
            "fmi2GetEventIndicators" => (a.fmi2GetEventIndicators)(c, values.as_mut_ptr(), nz),
            "fmi2GetContinuousStates" => (a.fmi2GetContinuousStates)(c, values.as_mut_ptr(), n),
            "fmi2GetNominalsOfContinuousStates" => (a.fmi2GetNominalsOfContinuousStates)(c, values.as_mut_ptr(), n),
            _ => return None,
        })
    }
}

impl Raw<'_> {
    /// The event update loop of Model Exchange at the time the instance is at: updates until
    /// the model asks for no more; the last `fmi2EventInfo`.
    pub fn event_iteration(&self) -> fmi2EventInfo {
        let m = &self.fmu.me;
        let mut info = fmi2EventInfo {
            newDiscreteStatesNeeded: fmi2True,
            terminateSimulation: 0,
            nominalsOfContinuousStatesChanged: 0,
            valuesOfContinuousStatesChanged: 0,
            nextEventTimeDefined: 0,
            nextEventTime: 0.0,
        };
        for _ in 0..100 {
            assert_eq!(unsafe { (m.fmi2NewDiscreteStates)(self.c, &mut info) }, OK, "{}", self.last_error());
            if info.newDiscreteStatesNeeded == fmi2False {
                return info;
            }
        }
        panic!("the event iteration did not settle");
    }

    /// One communication step of a Model Exchange instance in event mode at `t`: the event
    /// update, then the input `u` and one classical RK4 step of `h` through the FMU's own
    /// derivatives (what the co-simulation plant does with `max_substep = h`), ending in event
    /// mode at `t + h`.
    pub fn me_step(&self, t: f64, h: f64, u: f64) {
        let m = &self.fmu.me;
        unsafe {
            assert_eq!((m.fmi2SetTime)(self.c, t), OK);
            self.event_iteration();
            assert_eq!((m.fmi2EnterContinuousTimeMode)(self.c), OK);
            assert_eq!(self.set("u", u), OK);
            let mut x = [0.0; 2];
            assert_eq!((m.fmi2GetContinuousStates)(self.c, x.as_mut_ptr(), 2), OK);
            let f = |time: f64, state: [f64; 2]| {
                let mut dx = [0.0; 2];
                assert_eq!((m.fmi2SetTime)(self.c, time), OK);
                assert_eq!((m.fmi2SetContinuousStates)(self.c, state.as_ptr(), 2), OK);
                assert_eq!((m.fmi2GetDerivatives)(self.c, dx.as_mut_ptr(), 2), OK, "{}", self.last_error());
                dx
            };
            let add = |a: [f64; 2], k: [f64; 2], s: f64| [a[0] + s * k[0], a[1] + s * k[1]];
            let k1 = f(t, x);
            let k2 = f(t + 0.5 * h, add(x, k1, 0.5 * h));
            let k3 = f(t + 0.5 * h, add(x, k2, 0.5 * h));
            let k4 = f(t + h, add(x, k3, h));
            let next = [0, 1].map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            assert_eq!((m.fmi2SetTime)(self.c, t + h), OK);
            assert_eq!((m.fmi2SetContinuousStates)(self.c, next.as_ptr(), 2), OK);
            let (mut enter, mut terminate) = (fmi2True, fmi2True);
            assert_eq!((m.fmi2CompletedIntegratorStep)(self.c, fmi2True, &mut enter, &mut terminate), OK);
            assert_eq!((m.fmi2EnterEventMode)(self.c), OK);
        }
    }
}

impl Raw<'_> {
    /// Deserializes `bytes` and makes them the instance's state: the status of the first call
    /// that fails (the deserialized copy is freed either way).
    pub fn restore_bytes(&self, bytes: &[u8]) -> c_int {
        let a = &self.fmu.api;
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        unsafe {
            let status = (a.fmi2DeSerializeFMUstate)(self.c, bytes.as_ptr() as *const c_char, bytes.len(), &mut state);
            if status != OK {
                return status;
            }
            let status = (a.fmi2SetFMUstate)(self.c, state);
            assert_eq!((a.fmi2FreeFMUstate)(self.c, &mut state), OK);
            status
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn counts_are_grouped_by_three_digits() {
        let cases = [(0, "0"), (16, "16"), (340, "340"), (1000, "1 000"), (84_706, "84 706"), (1_234_567, "1 234 567")];
        for (n, text) in cases {
            assert_eq!(super::grouped(n), text);
        }
    }
}
