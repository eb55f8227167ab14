//! The FMI 3.0 functions a co-simulation importer calls, resolved up front.
//!
//! The types are `fmi3-types`' with one difference: statuses, returned and passed to the log
//! callback, are the C `int` they are in memory. An FMU may hand back any `int`; a Rust enum
//! holding a value outside its variants is undefined behaviour, so the importer reads the
//! number and checks it (as it does for FMI 2.0).

use std::ffi::{c_char, c_int};

use fmi3_types::{
    fmi3Boolean, fmi3Byte, fmi3FMUState, fmi3Float64, fmi3Instance, fmi3InstanceEnvironment, fmi3Int32, fmi3IntermediateUpdateCallback,
    fmi3String, fmi3ValueReference,
};

use super::library::functions;

/// An `fmi3Status`, as the `int` the FMU returned.
pub type Status = c_int;
type Vr = *const fmi3ValueReference;

/// `fmi3LogMessageCallback` with the status as an `int`.
pub type LogMessage = Option<unsafe extern "C" fn(fmi3InstanceEnvironment, Status, fmi3String, fmi3String)>;

pub type GetVersion = unsafe extern "C" fn() -> *const c_char;
pub type SetDebugLogging = unsafe extern "C" fn(fmi3Instance, fmi3Boolean, usize, *const fmi3String) -> Status;
pub type InstantiateCoSimulation = unsafe extern "C" fn(
    fmi3String,
    fmi3String,
    fmi3String,
    fmi3Boolean,
    fmi3Boolean,
    fmi3Boolean,
    fmi3Boolean,
    *const fmi3ValueReference,
    usize,
    fmi3InstanceEnvironment,
    LogMessage,
    fmi3IntermediateUpdateCallback,
) -> fmi3Instance;
pub type FreeInstance = unsafe extern "C" fn(fmi3Instance);
pub type EnterInitializationMode =
    unsafe extern "C" fn(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64, fmi3Boolean, fmi3Float64) -> Status;
pub type InstanceOnly = unsafe extern "C" fn(fmi3Instance) -> Status;
pub type Get<T> = unsafe extern "C" fn(fmi3Instance, Vr, usize, *mut T, usize) -> Status;
pub type Set<T> = unsafe extern "C" fn(fmi3Instance, Vr, usize, *const T, usize) -> Status;
pub type GetFmuState = unsafe extern "C" fn(fmi3Instance, *mut fmi3FMUState) -> Status;
pub type SetFmuState = unsafe extern "C" fn(fmi3Instance, fmi3FMUState) -> Status;
pub type FreeFmuState = unsafe extern "C" fn(fmi3Instance, *mut fmi3FMUState) -> Status;
pub type SerializedFmuStateSize = unsafe extern "C" fn(fmi3Instance, fmi3FMUState, *mut usize) -> Status;
pub type SerializeFmuState = unsafe extern "C" fn(fmi3Instance, fmi3FMUState, *mut fmi3Byte, usize) -> Status;
pub type DeserializeFmuState = unsafe extern "C" fn(fmi3Instance, *const fmi3Byte, usize, *mut fmi3FMUState) -> Status;
pub type DoStep = unsafe extern "C" fn(
    fmi3Instance,
    fmi3Float64,
    fmi3Float64,
    fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Float64,
) -> Status;

functions! {
    /// The FMI 3.0 functions of one binary that a co-simulation importer calls (the 75 of
    /// `fmi3Functions.h` less Model Exchange, Scheduled Execution, clocks, derivatives and
    /// the types this importer does not read), every pointer resolved.
    Functions3 {
        get_version: GetVersion = "fmi3GetVersion",
        set_debug_logging: SetDebugLogging = "fmi3SetDebugLogging",
        instantiate_co_simulation: InstantiateCoSimulation = "fmi3InstantiateCoSimulation",
        free_instance: FreeInstance = "fmi3FreeInstance",
        enter_initialization_mode: EnterInitializationMode = "fmi3EnterInitializationMode",
        exit_initialization_mode: InstanceOnly = "fmi3ExitInitializationMode",
        enter_configuration_mode: InstanceOnly = "fmi3EnterConfigurationMode",
        exit_configuration_mode: InstanceOnly = "fmi3ExitConfigurationMode",
        terminate: InstanceOnly = "fmi3Terminate",
        reset: InstanceOnly = "fmi3Reset",
        get_float64: Get<fmi3Float64> = "fmi3GetFloat64",
        get_int32: Get<fmi3Int32> = "fmi3GetInt32",
        get_boolean: Get<fmi3Boolean> = "fmi3GetBoolean",
        get_string: Get<fmi3String> = "fmi3GetString",
        set_float64: Set<fmi3Float64> = "fmi3SetFloat64",
        set_int32: Set<fmi3Int32> = "fmi3SetInt32",
        set_boolean: Set<fmi3Boolean> = "fmi3SetBoolean",
        set_string: Set<fmi3String> = "fmi3SetString",
        get_fmu_state: GetFmuState = "fmi3GetFMUState",
        set_fmu_state: SetFmuState = "fmi3SetFMUState",
        free_fmu_state: FreeFmuState = "fmi3FreeFMUState",
        serialized_fmu_state_size: SerializedFmuStateSize = "fmi3SerializedFMUStateSize",
        serialize_fmu_state: SerializeFmuState = "fmi3SerializeFMUState",
        deserialize_fmu_state: DeserializeFmuState = "fmi3DeserializeFMUState",
        do_step: DoStep = "fmi3DoStep",
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_resolved_name_is_an_fmi3_function() {
        for name in super::Functions3::NAMES {
            assert!(fmi3_types::FUNCTIONS.contains(name), "{name}");
        }
        assert_eq!(super::Functions3::NAMES.len(), 25);
    }
}
