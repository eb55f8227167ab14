//! The FMI 2.0 C types (fmi2TypesPlatform.h, fmi2FunctionTypes.h), by hand.
//!
//! Shared by the export layer (the FMUs) and the importer (the harness), so both
//! sides of the C ABI agree on one definition.
#![allow(non_camel_case_types, non_upper_case_globals, non_snake_case)]

use std::ffi::{c_char, c_int, c_uint, c_void};

pub type fmi2Component = *mut c_void;
pub type fmi2ComponentEnvironment = *mut c_void;
pub type fmi2FMUstate = *mut c_void;
pub type fmi2ValueReference = c_uint;
pub type fmi2Real = f64;
pub type fmi2Integer = c_int;
pub type fmi2Boolean = c_int;
pub type fmi2Char = c_char;
pub type fmi2String = *const fmi2Char;
pub type fmi2Byte = c_char;

pub const fmi2True: fmi2Boolean = 1;
pub const fmi2False: fmi2Boolean = 0;

/// The platform string that `fmi2GetTypesPlatform` returns for these definitions.
pub const TYPES_PLATFORM: &[u8] = b"default\0";
/// The version string that `fmi2GetVersion` returns.
pub const VERSION: &[u8] = b"2.0\0";

/// `fmi2Status` as an `int`-sized C enum.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum fmi2Status {
    fmi2OK = 0,
    fmi2Warning = 1,
    fmi2Discard = 2,
    fmi2Error = 3,
    fmi2Fatal = 4,
    fmi2Pending = 5,
}

impl fmi2Status {
    /// Converts a raw status returned by foreign code; unknown values map to `None`.
    pub fn from_raw(raw: c_int) -> Option<Self> {
        Some(match raw {
            0 => Self::fmi2OK,
            1 => Self::fmi2Warning,
            2 => Self::fmi2Discard,
            3 => Self::fmi2Error,
            4 => Self::fmi2Fatal,
            5 => Self::fmi2Pending,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::fmi2OK => "fmi2OK",
            Self::fmi2Warning => "fmi2Warning",
            Self::fmi2Discard => "fmi2Discard",
            Self::fmi2Error => "fmi2Error",
            Self::fmi2Fatal => "fmi2Fatal",
            Self::fmi2Pending => "fmi2Pending",
        }
    }
}

/// `fmi2Type`: which interface an instance is created for.
pub type fmi2Type = c_int;
pub const fmi2ModelExchange: fmi2Type = 0;
pub const fmi2CoSimulation: fmi2Type = 1;

/// `fmi2StatusKind`, the argument of the `fmi2Get*Status` functions.
pub type fmi2StatusKind = c_int;
pub const fmi2DoStepStatus: fmi2StatusKind = 0;
pub const fmi2PendingStatus: fmi2StatusKind = 1;
pub const fmi2LastSuccessfulTime: fmi2StatusKind = 2;
pub const fmi2Terminated: fmi2StatusKind = 3;

/// The logger is variadic in C (`const char* message, ...`): the message is a printf format.
/// Callers pass `"%s"` plus the text, so a `%` in a message is never interpreted.
pub type fmi2CallbackLogger = Option<
    unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        c_int, // fmi2Status; an int in C, kept raw so a foreign value cannot be an invalid enum
        fmi2String,
        fmi2String,
        ...
    ),
>;
pub type fmi2CallbackAllocateMemory = Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>;
pub type fmi2CallbackFreeMemory = Option<unsafe extern "C" fn(*mut c_void)>;
pub type fmi2StepFinished = Option<unsafe extern "C" fn(fmi2ComponentEnvironment, c_int)>;

#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct fmi2CallbackFunctions {
    pub logger: fmi2CallbackLogger,
    pub allocateMemory: fmi2CallbackAllocateMemory,
    pub freeMemory: fmi2CallbackFreeMemory,
    pub stepFinished: fmi2StepFinished,
    pub componentEnvironment: fmi2ComponentEnvironment,
}

// Function pointer types of the 34 functions an FMI 2.0 co-simulation FMU exports.
// Status returns are declared as `c_int` so that the importer never materialises an
// out-of-range enum from a misbehaving binary; see `fmi2Status::from_raw`.
pub type fmi2GetTypesPlatformTYPE = unsafe extern "C" fn() -> *const c_char;
pub type fmi2GetVersionTYPE = unsafe extern "C" fn() -> *const c_char;
pub type fmi2SetDebugLoggingTYPE = unsafe extern "C" fn(fmi2Component, fmi2Boolean, usize, *const fmi2String) -> c_int;
pub type fmi2InstantiateTYPE = unsafe extern "C" fn(
    fmi2String,
    fmi2Type,
    fmi2String,
    fmi2String,
    *const fmi2CallbackFunctions,
    fmi2Boolean,
    fmi2Boolean,
) -> fmi2Component;
pub type fmi2FreeInstanceTYPE = unsafe extern "C" fn(fmi2Component);
pub type fmi2SetupExperimentTYPE = unsafe extern "C" fn(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real) -> c_int;
pub type fmi2EnterInitializationModeTYPE = unsafe extern "C" fn(fmi2Component) -> c_int;
pub type fmi2ExitInitializationModeTYPE = unsafe extern "C" fn(fmi2Component) -> c_int;
pub type fmi2TerminateTYPE = unsafe extern "C" fn(fmi2Component) -> c_int;
pub type fmi2ResetTYPE = unsafe extern "C" fn(fmi2Component) -> c_int;
pub type fmi2GetRealTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2Real) -> c_int;
pub type fmi2GetIntegerTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2Integer) -> c_int;
pub type fmi2GetBooleanTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2Boolean) -> c_int;
pub type fmi2GetStringTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *mut fmi2String) -> c_int;
pub type fmi2SetRealTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Real) -> c_int;
pub type fmi2SetIntegerTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer) -> c_int;
pub type fmi2SetBooleanTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Boolean) -> c_int;
pub type fmi2SetStringTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2String) -> c_int;
pub type fmi2GetFMUstateTYPE = unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> c_int;
pub type fmi2SetFMUstateTYPE = unsafe extern "C" fn(fmi2Component, fmi2FMUstate) -> c_int;
pub type fmi2FreeFMUstateTYPE = unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> c_int;
pub type fmi2SerializedFMUstateSizeTYPE = unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut usize) -> c_int;
pub type fmi2SerializeFMUstateTYPE = unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut fmi2Byte, usize) -> c_int;
pub type fmi2DeSerializeFMUstateTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2Byte, usize, *mut fmi2FMUstate) -> c_int;
pub type fmi2GetDirectionalDerivativeTYPE = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *const fmi2ValueReference,
    usize,
    *const fmi2Real,
    *mut fmi2Real,
) -> c_int;
pub type fmi2SetRealInputDerivativesTYPE =
    unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer, *const fmi2Real) -> c_int;
pub type fmi2GetRealOutputDerivativesTYPE =
    unsafe extern "C" fn(fmi2Component, *const fmi2ValueReference, usize, *const fmi2Integer, *mut fmi2Real) -> c_int;
pub type fmi2DoStepTYPE = unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> c_int;
pub type fmi2CancelStepTYPE = unsafe extern "C" fn(fmi2Component) -> c_int;
pub type fmi2GetStatusTYPE = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut c_int) -> c_int;
pub type fmi2GetRealStatusTYPE = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Real) -> c_int;
pub type fmi2GetIntegerStatusTYPE = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Integer) -> c_int;
pub type fmi2GetBooleanStatusTYPE = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Boolean) -> c_int;
pub type fmi2GetStringStatusTYPE = unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2String) -> c_int;

/// The names of the 34 functions of the FMI 2.0 common and co-simulation API, in the order
/// of the standard's header. The importer resolves each; tests check each is exported.
pub const FUNCTION_NAMES: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

// ---- Model Exchange (fmi2FunctionTypes.h, "Types for Functions for FMI2 for Model Exchange") ----

/// What `fmi2NewDiscreteStates` reports, filled by the FMU.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct fmi2EventInfo {
    pub newDiscreteStatesNeeded: fmi2Boolean,
    pub terminateSimulation: fmi2Boolean,
    pub nominalsOfContinuousStatesChanged: fmi2Boolean,
    pub valuesOfContinuousStatesChanged: fmi2Boolean,
    pub nextEventTimeDefined: fmi2Boolean,
    pub nextEventTime: fmi2Real,
}

pub type fmi2EnterEventModeTYPE = unsafe extern "C" fn(fmi2Component) -> c_int;
pub type fmi2NewDiscreteStatesTYPE = unsafe extern "C" fn(fmi2Component, *mut fmi2EventInfo) -> c_int;
pub type fmi2EnterContinuousTimeModeTYPE = unsafe extern "C" fn(fmi2Component) -> c_int;
/// `(c, noSetFMUStatePriorToCurrentPoint, *enterEventMode, *terminateSimulation)`.
pub type fmi2CompletedIntegratorStepTYPE = unsafe extern "C" fn(fmi2Component, fmi2Boolean, *mut fmi2Boolean, *mut fmi2Boolean) -> c_int;
pub type fmi2SetTimeTYPE = unsafe extern "C" fn(fmi2Component, fmi2Real) -> c_int;
pub type fmi2SetContinuousStatesTYPE = unsafe extern "C" fn(fmi2Component, *const fmi2Real, usize) -> c_int;
/// The type of `fmi2GetDerivatives`, `fmi2GetEventIndicators`, `fmi2GetContinuousStates` and
/// `fmi2GetNominalsOfContinuousStates`: a vector of `n` reals filled by the FMU.
pub type fmi2GetRealVectorTYPE = unsafe extern "C" fn(fmi2Component, *mut fmi2Real, usize) -> c_int;
pub type fmi2GetDerivativesTYPE = fmi2GetRealVectorTYPE;
pub type fmi2GetEventIndicatorsTYPE = fmi2GetRealVectorTYPE;
pub type fmi2GetContinuousStatesTYPE = fmi2GetRealVectorTYPE;
pub type fmi2GetNominalsOfContinuousStatesTYPE = fmi2GetRealVectorTYPE;

/// How many of [`FUNCTION_NAMES`] both interfaces share (the common API); the rest are
/// co-simulation's.
pub const COMMON_FUNCTION_COUNT: usize = 25;

/// The names of the FMI 2.0 functions of co-simulation only: the tail of [`FUNCTION_NAMES`].
pub const CO_SIMULATION_NAMES: &[&str] = FUNCTION_NAMES.as_slice().split_at(COMMON_FUNCTION_COUNT).1;

/// The names of the 10 functions of FMI 2.0 Model Exchange only, in the header's order.
pub const MODEL_EXCHANGE_NAMES: [&str; 10] = [
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
];
