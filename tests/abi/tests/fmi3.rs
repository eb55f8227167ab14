//! The FMI 3.0 ABI of both real binaries, as tests/abi does for FMI 2.0: every one of the
//! 75 functions exported; every function called in every state of the FMI 3.0
//! co-simulation state machine (a legal call does its work, an illegal one returns
//! fmi3Error with a log message naming the function and leaves the state as it was); bad
//! arguments and corrupt states refused; nothing crashes.

use std::ffi::{c_char, c_int, c_void};

use fmu_abi_tests::fmi3::*;
use fmu_abi_tests::{ERROR, ME_STATES, Me, OK, assert_documented, blow_up_input, blow_up_parameters, grouped, me_index};

const FMUS: [&str; 2] = ["ServoPlant", "ServoIdentifier"];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum S {
    Instantiated,
    InitializationMode,
    StepMode,
    Terminated,
    Error,
}
use S::*;
const STATES: [S; 5] = [Instantiated, InitializationMode, StepMode, Terminated, Error];

/// An input, a fixed parameter and an output of each FMU.
fn names(fmu: &Fmu3) -> (&'static str, &'static str, &'static str) {
    match fmu.name {
        "ServoPlant" => ("u", "gamma1", "x"),
        _ => ("x", "kp", "u"),
    }
}

/// A model failure moves an instance into the error state: parameters that make the numbers
/// blow up within a few steps (as tests/abi/tests/state_machine.rs does through FMI 2.0).
fn drive_into_error(r: &Raw3<'_>) {
    for &(name, value) in blow_up_parameters(r.fmu.name) {
        assert_eq!(r.set(name, value), OK);
    }
    r.init();
    let mut t = 0.0;
    for _ in 0..10_000 {
        if r.fmu.name == "ServoIdentifier" {
            r.set("x", blow_up_input(t));
        }
        match r.step(t, 1e-3) {
            OK => t += 1e-3,
            status => {
                assert_eq!(status, ERROR);
                assert!(r.log.last_error().contains("error state"), "{}", r.log.last_error());
                return;
            }
        }
    }
    panic!("{}: did not fail within 10 s of blow-up parameters", r.fmu.name);
}

fn reach(fmu: &Fmu3, state: S) -> Raw3<'_> {
    let r = Raw3::new(fmu);
    match state {
        Instantiated => {}
        InitializationMode => assert_eq!(r.enter_init(), OK),
        StepMode => r.init(),
        Terminated => {
            r.init();
            assert_eq!(r.step(0.0, 1e-3), OK);
            assert_eq!(r.only("fmi3Terminate"), OK);
        }
        Error => drive_into_error(&r),
    }
    r
}

/// The state of an instance: from which calls are legal, and (to tell Terminated from
/// Error, which allow the same calls) from the state machine's byte in a serialized FMU
/// state (the first payload byte, after the 24-byte header, is the clock's state).
fn probe(r: &Raw3<'_>) -> S {
    let (input, parameter, output) = names(r.fmu);
    let start = r.fmu.md.variable(parameter).unwrap().real.as_ref().unwrap().start.unwrap();
    let signature = (r.get(output).is_ok(), r.set(parameter, start) == OK, r.set(input, 0.0) == OK);
    let by_calls = match signature {
        (false, true, true) => Instantiated,
        (true, true, true) => InitializationMode,
        (true, false, true) => StepMode,
        (true, false, false) => Terminated,
        other => panic!("unrecognised state signature {other:?}"),
    };
    let by_bytes = [Instantiated, InitializationMode, StepMode, Terminated, Error][r.serialize_state()[24] as usize];
    match (by_calls, by_bytes) {
        (Terminated, Error) => Error,
        (a, b) => {
            assert_eq!(a, b, "{}: the calls say {a:?}, the state bytes {b:?}", r.fmu.name);
            a
        }
    }
}

/// Which function may be called in which state (FMI 3.0 co-simulation without event mode),
/// and the state after a legal call; `None`: refused in every state (a feature or interface
/// the modelDescription does not declare, or a type no variable has).
fn expected(function: &str, s: S) -> Option<(bool, S)> {
    let get = matches!(s, InitializationMode | StepMode | Terminated | Error);
    let set = matches!(s, Instantiated | InitializationMode | StepMode);
    let legal = |ok: bool| (ok, s);
    Some(match function {
        "fmi3SetDebugLogging" => legal(true),
        "fmi3EnterInitializationMode" => (s == Instantiated, if s == Instantiated { InitializationMode } else { s }),
        "fmi3ExitInitializationMode" => (s == InitializationMode, if s == InitializationMode { StepMode } else { s }),
        "fmi3Terminate" => (s == StepMode, if s == StepMode { Terminated } else { s }),
        "fmi3Reset" => (true, Instantiated),
        "fmi3GetFloat64" | "fmi3GetInt32" | "fmi3GetBoolean" | "fmi3GetString" => legal(get),
        "fmi3SetFloat64" | "fmi3SetBoolean" | "fmi3SetString" => legal(set),
        // A fixed parameter: only before initialization ends.
        "fmi3SetInt32" => legal(matches!(s, Instantiated | InitializationMode)),
        "fmi3GetFMUState"
        | "fmi3SetFMUState"
        | "fmi3FreeFMUState"
        | "fmi3SerializedFMUStateSize"
        | "fmi3SerializeFMUState"
        | "fmi3DeserializeFMUState" => legal(true),
        "fmi3DoStep" => legal(s == StepMode),
        _ => return None,
    })
}

/// Buffers every call can write into.
#[derive(Default)]
struct Buffers {
    f64s: [f64; 8],
    u64s: [u64; 8],
    sizes: [usize; 8],
    i32s: [i32; 8],
    bytes: [u8; 8],
    strings: [*const c_char; 8],
    pointers: [*const u8; 8],
}

type F0 = unsafe extern "C" fn(fmi3Instance) -> c_int;
type Values = unsafe extern "C" fn(fmi3Instance, *const u32, usize, *mut c_void, usize) -> c_int;
type Binary = unsafe extern "C" fn(fmi3Instance, *const u32, usize, *mut usize, *mut c_void, usize) -> c_int;
type Vr1 = unsafe extern "C" fn(fmi3Instance, *const u32, usize, *mut c_void) -> c_int;
type Vr2 = unsafe extern "C" fn(fmi3Instance, *const u32, usize, *mut c_void, *mut c_void) -> c_int;
type Vr3 = unsafe extern "C" fn(fmi3Instance, *const u32, usize, *mut c_void, *mut c_void, *mut c_void) -> c_int;
type Array = unsafe extern "C" fn(fmi3Instance, *mut f64, usize) -> c_int;
type Count = unsafe extern "C" fn(fmi3Instance, *mut usize) -> c_int;
type Derivative = unsafe extern "C" fn(fmi3Instance, *const u32, usize, *const u32, usize, *const f64, usize, *mut f64, usize) -> c_int;

/// Makes one call of `function` on `r` with valid arguments: the value reference of a
/// variable of the function's type where the model has one (and of `x` where it has none).
fn call(r: &Raw3<'_>, function: &str, serialized: &[u8]) -> c_int {
    let fmu = r.fmu;
    let c = r.c;
    let (input, _, output) = names(fmu);
    let (in_vr, out_vr) = (fmu.vr(input), fmu.vr(output));
    let seed_vr = fmu.vr(if fmu.name == "ServoPlant" { "seed" } else { "ref_seed" });
    let bool_vr = fmu.md3.variable("adapt").map(|v| v.value_reference);
    let mut b = Buffers::default();
    b.i32s[0] =
        fmu.md.variable(if fmu.name == "ServoPlant" { "seed" } else { "ref_seed" }).unwrap().integer.as_ref().unwrap().start.unwrap();
    let p = |x: &mut [u8]| x.as_mut_ptr() as *mut c_void;
    // Room for one value of any type, for the functions of features the model lacks.
    let mut scratch = [0u64; 8];
    let any = scratch.as_mut_ptr() as *mut c_void;
    unsafe {
        let values = |f: &str, vr: &u32, n: usize, ptr: *mut c_void| fmu.f::<Values>(f)(c, vr, n, ptr, n);
        match function {
            "fmi3SetDebugLogging" => fmu.f::<fmi3SetDebugLoggingTYPE>(function)(c, fmi3False, 0, std::ptr::null()),
            "fmi3EnterInitializationMode" => r.enter_init(),
            "fmi3ExitInitializationMode"
            | "fmi3EnterEventMode"
            | "fmi3Terminate"
            | "fmi3Reset"
            | "fmi3EnterConfigurationMode"
            | "fmi3ExitConfigurationMode"
            | "fmi3EvaluateDiscreteStates"
            | "fmi3EnterContinuousTimeMode"
            | "fmi3EnterStepMode" => fmu.f::<F0>(function)(c),
            "fmi3GetFloat64" => values(function, &out_vr, 1, b.f64s.as_mut_ptr() as *mut c_void),
            "fmi3SetFloat64" => values(function, &in_vr, 1, b.f64s.as_mut_ptr() as *mut c_void),
            "fmi3GetInt32" | "fmi3SetInt32" => values(function, &seed_vr, 1, b.i32s.as_mut_ptr() as *mut c_void),
            "fmi3GetBoolean" | "fmi3SetBoolean" => match bool_vr {
                Some(vr) => values(function, &vr, 1, p(&mut b.bytes)),
                None => values(function, &0, 0, p(&mut b.bytes)),
            },
            "fmi3GetString" | "fmi3SetString" => values(function, &0, 0, b.strings.as_mut_ptr() as *mut c_void),
            f if f.starts_with("fmi3Get") || f.starts_with("fmi3Set") => match &f[7..] {
                "Float32" | "Int8" | "UInt8" | "Int16" | "UInt16" | "UInt32" | "Int64" | "UInt64" => {
                    values(f, &out_vr, 1, b.u64s.as_mut_ptr() as *mut c_void)
                }
                "Binary" => fmu.f::<Binary>(f)(c, &out_vr, 1, b.sizes.as_mut_ptr(), b.pointers.as_mut_ptr() as *mut c_void, 1),
                "Clock" | "ShiftDecimal" | "IntervalDecimal" if !f.starts_with("fmi3GetIntervalDecimal") => {
                    fmu.f::<Vr1>(f)(c, &out_vr, 1, any)
                }
                "IntervalDecimal" | "ShiftFraction" | "IntervalFraction" if f != "fmi3GetIntervalFraction" => {
                    fmu.f::<Vr2>(f)(c, &out_vr, 1, any, any)
                }
                "IntervalFraction" => fmu.f::<Vr3>(f)(c, &out_vr, 1, any, any, any),
                "FMUState"
                | "NumberOfVariableDependencies"
                | "VariableDependencies"
                | "DirectionalDerivative"
                | "AdjointDerivative"
                | "OutputDerivatives"
                | "Time"
                | "ContinuousStates"
                | "ContinuousStateDerivatives"
                | "EventIndicators"
                | "NominalsOfContinuousStates"
                | "NumberOfEventIndicators"
                | "NumberOfContinuousStates" => special(r, f, serialized, &mut b, out_vr, in_vr),
                other => panic!("no call for {other}"),
            },
            f => special(r, f, serialized, &mut b, out_vr, in_vr),
        }
    }
}

/// The functions with a signature of their own.
unsafe fn special(r: &Raw3<'_>, f: &str, serialized: &[u8], b: &mut Buffers, out_vr: u32, in_vr: u32) -> c_int {
    let (fmu, c) = (r.fmu, r.c);
    let flags = b.bytes.as_mut_ptr();
    unsafe {
        match f {
            "fmi3GetFMUState" | "fmi3SetFMUState" | "fmi3FreeFMUState" | "fmi3SerializedFMUStateSize" | "fmi3SerializeFMUState" => {
                fmu_state(r, f)
            }
            "fmi3DeserializeFMUState" => {
                let mut state: fmi3FMUState = std::ptr::null_mut();
                let status = fmu.f::<fmi3DeserializeFMUStateTYPE>(f)(c, serialized.as_ptr(), serialized.len(), &mut state);
                if status == OK {
                    assert_eq!(fmu.f::<fmi3FreeFMUStateTYPE>("fmi3FreeFMUState")(c, &mut state), OK);
                }
                status
            }
            "fmi3DoStep" => {
                let now = fmu.vr("time");
                let mut t = 0.0;
                fmu.f::<fmi3GetFloat64TYPE>("fmi3GetFloat64")(c, &now, 1, &mut t, 1);
                r.step(t, 1e-3)
            }
            "fmi3GetNumberOfVariableDependencies" => {
                fmu.f::<unsafe extern "C" fn(fmi3Instance, u32, *mut usize) -> c_int>(f)(c, out_vr, b.sizes.as_mut_ptr())
            }
            "fmi3GetVariableDependencies" => {
                fmu.f::<unsafe extern "C" fn(fmi3Instance, u32, *mut usize, *mut u32, *mut usize, *mut i32, usize) -> c_int>(f)(
                    c,
                    out_vr,
                    b.sizes.as_mut_ptr(),
                    b.u64s.as_mut_ptr() as *mut u32,
                    b.sizes.as_mut_ptr(),
                    b.i32s.as_mut_ptr(),
                    1,
                )
            }
            "fmi3GetDirectionalDerivative" | "fmi3GetAdjointDerivative" => {
                let seed = [1.0];
                fmu.f::<Derivative>(f)(c, &out_vr, 1, &in_vr, 1, seed.as_ptr(), 1, b.f64s.as_mut_ptr(), 1)
            }
            "fmi3GetOutputDerivatives" => fmu
                .f::<unsafe extern "C" fn(fmi3Instance, *const u32, usize, *const i32, *mut f64, usize) -> c_int>(f)(
                c,
                &out_vr,
                1,
                &1,
                b.f64s.as_mut_ptr(),
                1,
            ),
            "fmi3UpdateDiscreteStates" => fmu.f::<unsafe extern "C" fn(
                fmi3Instance,
                *mut u8,
                *mut u8,
                *mut u8,
                *mut u8,
                *mut u8,
                *mut f64,
            ) -> c_int>(f)(c, flags, flags, flags, flags, flags, b.f64s.as_mut_ptr()),
            "fmi3CompletedIntegratorStep" => {
                fmu.f::<unsafe extern "C" fn(fmi3Instance, u8, *mut u8, *mut u8) -> c_int>(f)(c, fmi3True, flags, flags)
            }
            "fmi3SetTime" => fmu.f::<unsafe extern "C" fn(fmi3Instance, f64) -> c_int>(f)(c, 0.0),
            // The model's own sizes (a co-simulation instance refuses them all the same).
            "fmi3SetContinuousStates"
            | "fmi3GetContinuousStateDerivatives"
            | "fmi3GetContinuousStates"
            | "fmi3GetNominalsOfContinuousStates" => fmu.f::<Array>(f)(c, b.f64s.as_mut_ptr(), fmu.md.continuous_states().len()),
            "fmi3GetEventIndicators" => fmu.f::<Array>(f)(c, b.f64s.as_mut_ptr(), fmu.md.number_of_event_indicators as usize),
            "fmi3GetNumberOfEventIndicators" | "fmi3GetNumberOfContinuousStates" => fmu.f::<Count>(f)(c, b.sizes.as_mut_ptr()),
            "fmi3ActivateModelPartition" => fmu.f::<unsafe extern "C" fn(fmi3Instance, u32, f64) -> c_int>(f)(c, out_vr, 0.0),
            other => panic!("no call for {other}"),
        }
    }
}

/// Get a state, use it as `function` says, free it; the status of `function`.
unsafe fn fmu_state(r: &Raw3<'_>, function: &str) -> c_int {
    let (fmu, c) = (r.fmu, r.c);
    unsafe {
        let mut state: fmi3FMUState = std::ptr::null_mut();
        let got = fmu.f::<fmi3GetFMUStateTYPE>("fmi3GetFMUState")(c, &mut state);
        if function == "fmi3GetFMUState" || got != OK {
            if got == OK {
                assert_eq!(fmu.f::<fmi3FreeFMUStateTYPE>("fmi3FreeFMUState")(c, &mut state), OK);
            }
            return got;
        }
        let mut size = 0usize;
        let status = match function {
            "fmi3SetFMUState" => fmu.f::<fmi3SetFMUStateTYPE>(function)(c, state),
            "fmi3SerializedFMUStateSize" => fmu.f::<fmi3SerializedFMUStateSizeTYPE>(function)(c, state, &mut size),
            "fmi3SerializeFMUState" => {
                fmu.f::<fmi3SerializedFMUStateSizeTYPE>("fmi3SerializedFMUStateSize")(c, state, &mut size);
                let mut buf = vec![0u8; size];
                fmu.f::<fmi3SerializeFMUStateTYPE>(function)(c, state, buf.as_mut_ptr(), size)
            }
            _ => OK,
        };
        let freed = fmu.f::<fmi3FreeFMUStateTYPE>("fmi3FreeFMUState")(c, &mut state);
        if function == "fmi3FreeFMUState" { freed } else { status }
    }
}

/// The functions called on an instance (all but the four that take none, tested apart).
fn instance_functions() -> impl Iterator<Item = &'static str> {
    FUNCTIONS.into_iter().filter(|f| {
        !matches!(
            *f,
            "fmi3GetVersion" | "fmi3InstantiateModelExchange" | "fmi3InstantiateCoSimulation" | "fmi3InstantiateScheduledExecution"
        )
    })
}

fn matrix(name: &'static str) -> usize {
    let fmu = Fmu3::load(name);
    let serialized = {
        let r = Raw3::new(&fmu);
        r.init();
        r.serialize_state()
    };
    let mut cells = 0;
    for &state in &STATES {
        assert_eq!(probe(&reach(&fmu, state)), state, "{name}: {state:?} reached");
        for function in instance_functions() {
            let r = reach(&fmu, state);
            r.log.clear();
            if function == "fmi3FreeInstance" {
                unsafe { fmu.f::<fmi3FreeInstanceTYPE>(function)(r.c) };
                r.forget();
                cells += 1;
                continue;
            }
            let (legal, next) = expected(function, state).unwrap_or((false, state));
            let status = call(&r, function, &serialized);
            assert_eq!(status, if legal { OK } else { ERROR }, "{name}: {function} in {state:?}; log {:?}", r.log.all());
            if !legal {
                let message = r.log.last_error();
                assert!(message.contains(function), "{name}: {function} in {state:?} refused without naming itself: {message:?}");
            }
            assert_eq!(probe(&r), next, "{name}: state after {function} in {state:?}");
            cells += 1;
        }
    }
    cells
}

#[test]
fn every_fmi3_function_is_exported_and_the_version_is_3_0() {
    for name in FMUS {
        let fmu = Fmu3::load(name);
        let missing: Vec<_> = FUNCTIONS.iter().filter(|f| !fmu.exports(f)).collect();
        assert!(missing.is_empty(), "{name} does not export {missing:?}");
        let version = unsafe { std::ffi::CStr::from_ptr(fmu.f::<fmi3GetVersionTYPE>("fmi3GetVersion")()) };
        assert_eq!(version.to_str().unwrap(), "3.0");
    }
    assert_eq!(FUNCTIONS.len(), 75);
}

/// The FMI 3.0 value references are the variables' 1-based positions in the document, as
/// the description writes them and as the export layer translates them: `time` first, then
/// the FMI 2.0 variables in their order, then the arrays. Each Float64 with a start value reads
/// that start through its FMI 3.0 reference (the translation lands on the right variable),
/// and `time` reads the clock.
#[test]
fn the_fmi3_value_references_are_positions_on_both_sides() {
    use fmi_description::fmi3::{self, Fmi3Ref};
    use fmi_exporter::refs3;
    assert_eq!(fmi_exporter::meta::TIME_VALUE_REFERENCE, fmi3::TIME_VALUE_REFERENCE);
    assert_eq!(refs3::TIME, fmi3::TIME_POSITION);
    for name in FMUS {
        let fmu = Fmu3::load(name);
        let (vars2, vars3) = (&fmu.md.model_variables.variables, &fmu.md3.model_variables.variables);
        for (position, v) in (1..).zip(vars3) {
            assert_eq!(v.value_reference, position, "{name}.{}", v.name);
        }
        assert_eq!(vars3[0].name, "time");
        for (i, v) in vars2.iter().enumerate() {
            assert_eq!(vars3[i + 1].name, v.name);
            assert_eq!(fmi3::value_reference(vars2.len(), Fmi3Ref::Scalar(i)), refs3::of_variable(i), "{name}.{}", v.name);
        }
        let r = Raw3::new(&fmu);
        r.init();
        for v in vars2 {
            if let Some(start) = v.real.as_ref().and_then(|r| r.start) {
                assert_eq!(r.get(&v.name), Ok(start), "{name}.{} through value reference {}", v.name, fmu.vr(&v.name));
            }
        }
        for k in 0..3 {
            assert_eq!(r.get("time"), Ok(k as f64 * 0.25));
            assert_eq!(r.step(k as f64 * 0.25, 0.25), OK);
        }
    }
}

fn documented_cells(cells: usize) -> String {
    format!("71 functions x {} states x 2 FMUs = **{} cells**", STATES.len(), grouped(2 * cells))
}

#[test]
fn every_fmi3_function_in_every_state() {
    for name in FMUS {
        let cells = matrix(name);
        assert_eq!(cells, 71 * STATES.len());
        assert_documented("docs/reliability.md", &documented_cells(cells));
    }
}

#[test]
fn instantiation_refuses_bad_arguments_with_a_message() {
    let mut cases = 0;
    for name in FMUS {
        let fmu = Fmu3::load(name);
        let log = Log3::default();
        let (ok, token) = (c"i".as_ptr(), fmu.token.as_ptr());
        let zero = c"{00000000-0000-0000-0000-000000000000}".as_ptr();
        let env = &log as *const Log3 as *mut c_void;
        type Case<'a> = (&'a str, Box<dyn Fn() -> fmi3Instance + 'a>, &'a str);
        let refused: Vec<Case> = vec![
            ("wrong token", Box::new(|| unsafe { instantiate(&fmu, &log, ok, zero, false) }), "instantiationToken mismatch"),
            ("NULL token", Box::new(|| unsafe { instantiate(&fmu, &log, ok, std::ptr::null(), false) }), "instantiationToken mismatch"),
            ("NULL name", Box::new(|| unsafe { instantiate(&fmu, &log, std::ptr::null(), token, false) }), "instanceName"),
            ("empty name", Box::new(|| unsafe { instantiate(&fmu, &log, c"".as_ptr(), token, false) }), "instanceName"),
            ("event mode", Box::new(|| unsafe { instantiate(&fmu, &log, ok, token, true) }), "hasEventMode"),
            (
                "intermediate variables",
                Box::new(|| unsafe {
                    fmu.f::<fmi3InstantiateCoSimulationTYPE>("fmi3InstantiateCoSimulation")(
                        ok,
                        token,
                        std::ptr::null(),
                        0,
                        0,
                        0,
                        0,
                        &0,
                        1,
                        env,
                        Some(log_message),
                        None,
                    )
                }),
                "providesIntermediateUpdate",
            ),
            // The plant offers Model Exchange (and checks its token there too); the identifier does not.
            (
                "model exchange",
                Box::new(|| unsafe {
                    fmu.f::<fmi3InstantiateModelExchangeTYPE>("fmi3InstantiateModelExchange")(
                        ok,
                        if name == "ServoPlant" { zero } else { token },
                        std::ptr::null(),
                        0,
                        0,
                        env,
                        Some(log_message),
                    )
                }),
                if name == "ServoPlant" { "instantiationToken mismatch" } else { "co-simulation FMU only" },
            ),
            (
                "scheduled execution",
                Box::new(|| unsafe {
                    fmu.f::<fmi3InstantiateScheduledExecutionTYPE>("fmi3InstantiateScheduledExecution")(
                        ok,
                        token,
                        std::ptr::null(),
                        0,
                        0,
                        env,
                        Some(log_message),
                        None,
                        None,
                        None,
                    )
                }),
                "co-simulation FMU only",
            ),
        ];
        for (what, make, message) in refused {
            log.clear();
            assert!(make().is_null(), "{name}: {what} was accepted");
            assert!(log.last_error().contains(message), "{name}: {what}: log {:?}", log.all());
            cases += 1;
        }
        // A relative resource path is ignored with a warning; no logger at all is accepted,
        // and the calls are still checked.
        log.clear();
        let make: fmi3InstantiateCoSimulationTYPE = unsafe { fmu.f("fmi3InstantiateCoSimulation") };
        let c = unsafe { make(ok, token, c"res".as_ptr(), 0, 0, 0, 0, std::ptr::null(), 0, env, Some(log_message), None) };
        assert!(!c.is_null() && log.all().iter().any(|m| m.0 == 1 && m.2.contains("not an absolute path")), "{:?}", log.all());
        unsafe { fmu.f::<fmi3FreeInstanceTYPE>("fmi3FreeInstance")(c) };
        let c = unsafe { make(ok, token, std::ptr::null(), 0, 1, 0, 0, std::ptr::null(), 0, env, None, None) };
        assert!(!c.is_null());
        let silent = Raw3 { fmu: &fmu, c, log: Box::default() };
        assert_eq!(silent.step(0.0, 1.0), ERROR, "still checked, just not logged");
        drop(silent);
        cases += 2;
    }
    assert_eq!(cases, 20);
    assert_documented("docs/reliability.md", &format!("{} per FMU, **{cases}**", cases / 2));
}

#[test]
fn a_null_or_foreign_instance_is_refused_by_every_function() {
    let (plant, ident) = (Fmu3::load("ServoPlant"), Fmu3::load("ServoIdentifier"));
    let mut cases = 0;
    for (fmu, other) in [(&plant, &ident), (&ident, &plant)] {
        let foreign = Raw3::new(other);
        foreign.init();
        let before = foreign.serialize_state();
        for function in instance_functions() {
            for c in [std::ptr::null_mut(), foreign.c] {
                let r = Raw3 { fmu, c, log: Box::default() };
                if function == "fmi3FreeInstance" {
                    unsafe { fmu.f::<fmi3FreeInstanceTYPE>(function)(c) };
                } else {
                    assert_eq!(call(&r, function, &[]), ERROR, "{}: {function} on {c:?}", fmu.name);
                }
                r.forget();
                cases += 1;
            }
        }
        assert_eq!(foreign.serialize_state(), before, "{}: calls on its instance changed it", other.name);
        assert_eq!(foreign.step(0.0, 1e-3), OK, "{} lives on", other.name);
    }
    assert_eq!(cases, 2 * 2 * 71);
    assert_documented("docs/reliability.md", &format!("71 functions x 2 pointers x 2 FMUs, **{cases}**"));
}

type Call<'a> = Box<dyn Fn() -> c_int + 'a>;

/// Every kind of refused call made at every step of a run: each is fmi3Error, and the run
/// ends bit-identical to one without them.
#[test]
fn refused_calls_in_a_run_change_nothing() {
    const STEPS: usize = 300;
    let mut refused = 0;
    for name in FMUS {
        let fmu = Fmu3::load(name);
        let (input, parameter, output) = names(&fmu);
        let (clean, dirty) = (Raw3::new(&fmu), Raw3::new(&fmu));
        clean.init();
        dirty.init();
        let get64: fmi3GetFloat64TYPE = unsafe { fmu.f("fmi3GetFloat64") };
        let set64: fmi3SetFloat64TYPE = unsafe { fmu.f("fmi3SetFloat64") };
        let get32: fmi3GetInt32TYPE = unsafe { fmu.f("fmi3GetInt32") };
        let do_step: fmi3DoStepTYPE = unsafe { fmu.f("fmi3DoStep") };
        let (in_vr, out_vr) = (fmu.vr(input), fmu.vr(output));
        for k in 0..STEPS {
            let t = k as f64 * 1e-3;
            let u = (k as f64 * 0.01).sin();
            let d = &dirty;
            let mut values = [0.0f64; 2];
            let (mut flag_slot, mut last_slot) = (0u8, 0.0);
            let (v, flag, last) = (values.as_mut_ptr(), &mut flag_slot as *mut u8, &mut last_slot as *mut f64);
            let kinds: [(&str, Call); 19] = unsafe {
                [
                    ("NaN", Box::new(|| d.set(input, f64::NAN))),
                    ("inf", Box::new(|| d.set(input, f64::INFINITY))),
                    ("fixed parameter", Box::new(|| d.set(parameter, 1.0))),
                    ("time", Box::new(|| d.set("time", 1.0))),
                    ("unknown Float64", Box::new(|| get64(d.c, &12345, 1, v, 1))),
                    ("Float64 as Int32", Box::new(|| get32(d.c, &out_vr, 1, &mut 0, 1))),
                    ("NULL vr", Box::new(|| get64(d.c, std::ptr::null(), 1, v, 1))),
                    ("NULL values", Box::new(|| set64(d.c, &in_vr, 1, std::ptr::null(), 1))),
                    ("nValues", Box::new(|| get64(d.c, &out_vr, 1, v, 2))),
                    ("h = 0", Box::new(|| d.step(t, 0.0))),
                    ("h < 0", Box::new(|| d.step(t, -1e-3))),
                    ("h NaN", Box::new(|| d.step(t, f64::NAN))),
                    ("h inf", Box::new(|| d.step(t, f64::INFINITY))),
                    ("h 1e12", Box::new(|| d.step(t, 1e12))),
                    ("wrong t", Box::new(|| d.step(t + 0.5, 1e-3))),
                    ("t NaN", Box::new(|| d.step(f64::NAN, 1e-3))),
                    ("NULL eventHandlingNeeded", Box::new(|| do_step(d.c, t, 1e-3, 1, std::ptr::null_mut(), flag, flag, last))),
                    ("NULL lastSuccessfulTime", Box::new(|| do_step(d.c, t, 1e-3, 1, flag, flag, flag, std::ptr::null_mut()))),
                    ("event mode", Box::new(|| d.only("fmi3EnterEventMode"))),
                ]
            };
            for (what, make) in kinds {
                dirty.log.clear();
                assert_eq!(make(), ERROR, "{name}: {what} at step {k}");
                assert!(!dirty.log.last_error().is_empty(), "{name}: {what} refused silently");
                refused += 1;
            }
            for r in [&clean, &dirty] {
                assert_eq!(r.set(input, u), OK);
                assert_eq!(r.step(t, 1e-3), OK, "{name}: {}", r.log.last_error());
            }
            assert_eq!(clean.get(output).unwrap().to_bits(), dirty.get(output).unwrap().to_bits());
        }
        assert_eq!(clean.serialize_state(), dirty.serialize_state(), "{name}: the refused calls changed the state");
    }
    assert_eq!(refused, 19 * 2 * STEPS);
    assert_documented("docs/reliability.md", &format!("19 kinds x 2 FMUs x {STEPS} steps = **{}**", grouped(refused)));
}

#[test]
fn corrupt_states_are_refused_and_good_ones_continue_bit_for_bit() {
    let mut cases = 0;
    for name in FMUS {
        let fmu = Fmu3::load(name);
        let (input, _, output) = names(&fmu);
        let r = Raw3::new(&fmu);
        r.init();
        let run = |r: &Raw3<'_>, k0: usize, k1: usize| -> Vec<u64> {
            (k0..k1)
                .map(|k| {
                    assert_eq!(r.set(input, (k as f64 * 0.003).sin()), OK);
                    assert_eq!(r.step(k as f64 * 1e-3, 1e-3), OK, "{}", r.log.last_error());
                    r.get(output).unwrap().to_bits()
                })
                .collect()
        };
        run(&r, 0, 500);
        let good = r.serialize_state();
        let reference = run(&r, 500, 1000);
        let after = r.serialize_state();
        let mut bad = good.clone();
        for at in 0..good.len() {
            assert_eq!(r.restore(&good[..at]), ERROR, "{name}: truncated to {at}");
            for bit in 0..8 {
                bad[at] ^= 1 << bit;
                assert_eq!(r.restore(&bad), ERROR, "{name}: bit {bit} of byte {at}");
                bad[at] ^= 1 << bit;
            }
            cases += 9;
        }
        assert_eq!(r.serialize_state(), after, "{name}: refused states changed the instance");
        assert_eq!(r.restore(&good), OK);
        assert_eq!(run(&r, 500, 1000), reference, "{name}: the restored state continued differently");
        // A fresh instance restored from the bytes continues the same.
        let fresh = Raw3::new(&fmu);
        assert_eq!(fresh.restore(&good), OK);
        assert_eq!(fresh.get("time"), Ok(0.5));
        assert_eq!(run(&fresh, 500, 1000), reference);
    }
    assert_documented("docs/reliability.md", &format!("**{}** refused through FMI 3.0", grouped(cases)));
}

/// The two ABIs share one instance type and one state format: a state serialized through
/// FMI 2.0 restores through FMI 3.0 in the same binary and continues the same run.
#[test]
fn a_state_saved_through_fmi2_continues_through_fmi3() {
    let fmu2 = fmu_abi_tests::Fmu::load("ServoPlant");
    let fmu3 = Fmu3::load("ServoPlant");
    let r2 = fmu_abi_tests::Raw::initialized(&fmu2);
    let r3 = Raw3::new(&fmu3);
    r3.init();
    for k in 0..300 {
        let u = (k as f64 * 0.01).cos();
        assert_eq!(r2.set("u", u), OK);
        assert_eq!(r3.set("u", u), OK);
        assert_eq!(r2.step(k as f64 * 1e-3, 1e-3), OK);
        assert_eq!(r3.step(k as f64 * 1e-3, 1e-3), OK);
    }
    let saved = r2.serialize_state();
    assert_eq!(saved, r3.serialize_state(), "the same run gives the same state bytes through both ABIs");
    let fresh = Raw3::new(&fmu3);
    assert_eq!(fresh.restore(&saved), OK);
    for k in 300..600 {
        assert_eq!(r2.set("u", 0.5), OK);
        assert_eq!(fresh.set("u", 0.5), OK);
        assert_eq!(r2.step(k as f64 * 1e-3, 1e-3), OK);
        assert_eq!(fresh.step(k as f64 * 1e-3, 1e-3), OK);
        assert_eq!(r2.get("x").to_bits(), fresh.get("x").unwrap().to_bits());
    }
}

/// The identifier's estimate vectors through the C ABI: `fmi3GetFloat64` of an array gives
/// its elements, bit for bit; a wrong `nValues` and a set are refused.
#[test]
fn the_estimate_arrays_read_as_their_elements() {
    let fmu = Fmu3::load("ServoIdentifier");
    // The value references are the positions in the document: after `time` and the 64 scalars.
    assert!(fmu.xml.contains(r#"name="theta_hat" valueReference="74""#) && fmu.xml.contains(r#"<Dimension start="4"/>"#));
    let r = Raw3::new(&fmu);
    r.init();
    for k in 0..1500 {
        assert_eq!(r.set("x", 0.3 * (k as f64 * 4e-3).sin()), OK);
        assert_eq!(r.step(k as f64 * 1e-3, 1e-3), OK);
    }
    let get: fmi3GetFloat64TYPE = unsafe { fmu.f("fmi3GetFloat64") };
    for (array, vr, elements) in
        [("theta_hat", 74, ["gamma1_hat", "gamma2_hat", "b_hat", "d_hat"]), ("theta_ls", 75, ["gamma1_ls", "gamma2_ls", "b_ls", "d_ls"])]
    {
        let mut whole = [f64::NAN; 4];
        assert_eq!(unsafe { get(r.c, &vr, 1, whole.as_mut_ptr(), 4) } as c_int, OK, "{}", r.log.last_error());
        let parts: Vec<u64> = elements.iter().map(|e| r.get(e).unwrap().to_bits()).collect();
        assert_eq!(whole.map(f64::to_bits).to_vec(), parts, "{array}");
        assert_eq!(unsafe { get(r.c, &vr, 1, whole.as_mut_ptr(), 1) } as c_int, ERROR);
        assert!(r.log.last_error().contains("name 4 values"), "{}", r.log.last_error());
        let set: fmi3SetFloat64TYPE = unsafe { fmu.f("fmi3SetFloat64") };
        assert_eq!(unsafe { set(r.c, &vr, 1, whole.as_ptr(), 4) } as c_int, ERROR);
        assert!(r.log.last_error().contains("array of outputs"), "{}", r.log.last_error());
    }
}

// ---- the FMI 3.0 Model Exchange state machine ----

/// A fresh Model Exchange instance driven into `state`; into the error state by a derivative
/// that is not finite (a velocity of 1e10 rad/s under gamma2 = -1e300).
fn reach_me(fmu: &Fmu3, state: Me) -> Raw3<'_> {
    let r = Raw3::new_me(fmu);
    let set_states: unsafe extern "C" fn(fmi3Instance, *const f64, usize) -> c_int = unsafe { fmu.f("fmi3SetContinuousStates") };
    let derivatives: Array = unsafe { fmu.f("fmi3GetContinuousStateDerivatives") };
    match state {
        Me::Instantiated => {}
        Me::InitializationMode => assert_eq!(r.enter_init(), OK),
        Me::EventMode => r.init(),
        Me::ContinuousTimeMode => {
            r.init();
            assert_eq!(r.only("fmi3EnterContinuousTimeMode"), OK);
        }
        Me::Terminated => {
            r.init();
            assert_eq!(r.only("fmi3Terminate"), OK);
        }
        Me::Error => {
            assert_eq!(r.set("gamma2", -1e300), OK);
            r.init();
            assert_eq!(r.only("fmi3EnterContinuousTimeMode"), OK);
            assert_eq!(unsafe { set_states(r.c, [0.0, 1e10].as_ptr(), 2) }, OK);
            assert_eq!(unsafe { derivatives(r.c, [0.0; 2].as_mut_ptr(), 2) }, ERROR);
            assert!(r.log.last_error().contains("not finite"), "{}", r.log.last_error());
        }
    }
    assert_eq!(r.serialize_state()[24], me_index(state), "{state:?} reached");
    r
}

/// Which function a Model Exchange instance allows in which state (FMI 3.0, section 3.2),
/// and the state after a legal call.
fn expected_me(function: &str, s: Me) -> (bool, Me) {
    use Me::*;
    let get = s != Instantiated;
    let set = matches!(s, Instantiated | InitializationMode | EventMode | ContinuousTimeMode);
    let evaluate = matches!(s, InitializationMode | EventMode | ContinuousTimeMode | Terminated);
    let event_or_ct = matches!(s, EventMode | ContinuousTimeMode);
    let to = |ok: bool, next: Me| (ok, if ok { next } else { s });
    match function {
        "fmi3SetDebugLogging" | "fmi3GetNumberOfEventIndicators" | "fmi3GetNumberOfContinuousStates" => (true, s),
        "fmi3GetFMUState" | "fmi3SetFMUState" | "fmi3FreeFMUState" | "fmi3SerializedFMUStateSize" | "fmi3SerializeFMUState" => (true, s),
        "fmi3DeserializeFMUState" => (true, s),
        "fmi3EnterInitializationMode" => to(s == Instantiated, InitializationMode),
        "fmi3ExitInitializationMode" => to(s == InitializationMode, EventMode),
        "fmi3Terminate" => to(event_or_ct, Terminated),
        "fmi3Reset" => (true, Instantiated),
        "fmi3GetFloat64" | "fmi3GetInt32" | "fmi3GetBoolean" | "fmi3GetString" => (get, s),
        "fmi3SetFloat64" | "fmi3SetBoolean" | "fmi3SetString" => (set, s),
        "fmi3SetInt32" => (matches!(s, Instantiated | InitializationMode), s),
        "fmi3EnterEventMode" => to(s == ContinuousTimeMode, EventMode),
        "fmi3UpdateDiscreteStates" => (s == EventMode, s),
        "fmi3EnterContinuousTimeMode" => to(s == EventMode, ContinuousTimeMode),
        "fmi3CompletedIntegratorStep" | "fmi3SetContinuousStates" => (s == ContinuousTimeMode, s),
        "fmi3SetTime" => (event_or_ct, s),
        "fmi3GetContinuousStateDerivatives"
        | "fmi3GetEventIndicators"
        | "fmi3GetContinuousStates"
        | "fmi3GetNominalsOfContinuousStates" => (evaluate, s),
        // Co-simulation, Scheduled Execution, and what the description does not declare.
        _ => (false, s),
    }
}

#[test]
fn every_fmi3_function_in_every_model_exchange_state() {
    let fmu = Fmu3::load("ServoPlant");
    let serialized = {
        let r = Raw3::new(&fmu);
        r.init();
        r.serialize_state()
    };
    let mut cells = 0;
    for &state in &ME_STATES {
        for function in instance_functions() {
            let r = reach_me(&fmu, state);
            r.log.clear();
            cells += 1;
            if function == "fmi3FreeInstance" {
                unsafe { fmu.f::<fmi3FreeInstanceTYPE>(function)(r.c) };
                r.forget();
                continue;
            }
            let (legal, next) = expected_me(function, state);
            let status = call(&r, function, &serialized);
            assert_eq!(status, if legal { OK } else { ERROR }, "ME: {function} in {state:?}; log {:?}", r.log.all());
            if !legal {
                let message = r.log.last_error();
                assert!(message.contains(function), "ME: {function} in {state:?} refused without naming itself: {message:?}");
            }
            assert_eq!(r.serialize_state()[24], me_index(next), "ME: state after {function} in {state:?}");
        }
    }
    assert_eq!(cells, 71 * ME_STATES.len());
    assert_documented("docs/reliability.md", &format!("71 functions x 6 states = **{cells} cells**"));
}

type SetStates = unsafe extern "C" fn(fmi3Instance, *const f64, usize) -> c_int;
type Update = unsafe extern "C" fn(fmi3Instance, *mut u8, *mut u8, *mut u8, *mut u8, *mut u8, *mut f64) -> c_int;
type Completed = unsafe extern "C" fn(fmi3Instance, u8, *mut u8, *mut u8) -> c_int;

/// One communication step of an FMI 3.0 Model Exchange instance in event mode at `t`: the
/// event update, the input, an explicit Euler step of `h` over its derivatives, back in event
/// mode at `t + h`.
fn me3_step(r: &Raw3<'_>, t: f64, h: f64, u: f64) {
    let f = r.fmu;
    unsafe {
        let set_time: unsafe extern "C" fn(fmi3Instance, f64) -> c_int = f.f("fmi3SetTime");
        let update: Update = f.f("fmi3UpdateDiscreteStates");
        let (set_states, get_states, derivatives): (SetStates, Array, Array) =
            (f.f("fmi3SetContinuousStates"), f.f("fmi3GetContinuousStates"), f.f("fmi3GetContinuousStateDerivatives"));
        let completed: Completed = f.f("fmi3CompletedIntegratorStep");
        let mut flags = [1u8; 5];
        let mut next = 0.0;
        assert_eq!(set_time(r.c, t), OK);
        let p = flags.as_mut_ptr();
        assert_eq!(update(r.c, p, p.add(1), p.add(2), p.add(3), p.add(4), &mut next), OK, "{}", r.log.last_error());
        assert_eq!((flags[0], flags[1], flags[4]), (0, 0, 1), "one update settles, no termination, the next sample is due");
        assert!((next - (t + 1e-3)).abs() < 1e-12, "next sample at {next}");
        assert_eq!(r.only("fmi3EnterContinuousTimeMode"), OK);
        assert_eq!(r.set("u", u), OK);
        let (mut x, mut dx) = ([0.0; 2], [0.0; 2]);
        assert_eq!(get_states(r.c, x.as_mut_ptr(), 2), OK);
        assert_eq!(derivatives(r.c, dx.as_mut_ptr(), 2), OK);
        let x1 = [x[0] + h * dx[0], x[1] + h * dx[1]];
        assert_eq!(set_time(r.c, t + h), OK);
        assert_eq!(set_states(r.c, x1.as_ptr(), 2), OK);
        assert_eq!(completed(r.c, 1, p, p.add(1)), OK);
        assert_eq!((flags[0], flags[1]), (0, 0));
        assert_eq!(r.only("fmi3EnterEventMode"), OK);
    }
}

/// Every kind of bad FMI 3.0 Model Exchange call at every step of a run: each fmi3Error with
/// a message saying why, and the run ends with the state bytes of one without them.
#[test]
fn bad_fmi3_model_exchange_calls_are_refused_and_change_nothing() {
    const STEPS: usize = 300;
    let fmu = Fmu3::load("ServoPlant");
    let (clean, dirty) = (Raw3::new_me(&fmu), Raw3::new_me(&fmu));
    clean.init();
    dirty.init();
    let (update, set_states, count): (Update, SetStates, Count) =
        unsafe { (fmu.f("fmi3UpdateDiscreteStates"), fmu.f("fmi3SetContinuousStates"), fmu.f("fmi3GetNumberOfContinuousStates")) };
    let (derivatives, indicators, nominals): (Array, Array, Array) = unsafe {
        (fmu.f("fmi3GetContinuousStateDerivatives"), fmu.f("fmi3GetEventIndicators"), fmu.f("fmi3GetNominalsOfContinuousStates"))
    };
    let completed: Completed = unsafe { fmu.f("fmi3CompletedIntegratorStep") };
    let set_time: unsafe extern "C" fn(fmi3Instance, f64) -> c_int = unsafe { fmu.f("fmi3SetTime") };
    let mut refused = 0;
    for k in 0..STEPS {
        let t = k as f64 * 1e-3;
        let u = (k as f64 * 0.01).sin();
        me3_step(&clean, t, 1e-3, u);
        let c = dirty.c;
        let mut flags = [0u8; 5];
        let (mut next_slot, mut x) = (0.0, [0.0f64; 4]);
        let (p, next) = (flags.as_mut_ptr(), &mut next_slot as *mut f64);
        let (xp, null_flag, null_f64) = (x.as_mut_ptr(), std::ptr::null_mut::<u8>(), std::ptr::null_mut::<f64>());
        let in_event: [(Call, &str); 6] = unsafe {
            [
                (Box::new(|| update(c, null_flag, p, p, p, p, next)), "discreteStatesNeedUpdate is NULL"),
                (Box::new(|| update(c, p, p, p, p, p, null_f64)), "nextEventTime is NULL"),
                (Box::new(|| set_states(c, xp, 2)), "not allowed in state event mode"),
                (Box::new(|| dirty.only("fmi3EnterEventMode")), "not allowed in state event mode"),
                (Box::new(|| dirty.step(t, 1e-3)), "not allowed in state event mode"),
                (Box::new(|| set_time(c, f64::INFINITY)), "not finite"),
            ]
        };
        let in_ct: [(Call, &str); 8] = unsafe {
            [
                (Box::new(|| set_states(c, xp, 1)), "x: 1 elements announced, but the model has 2"),
                (Box::new(|| set_states(c, [f64::NAN, 0.0].as_ptr(), 2)), "state 0 is NaN"),
                (Box::new(|| derivatives(c, null_f64, 2)), "derivatives is NULL"),
                (Box::new(|| indicators(c, xp, 0)), "eventIndicators: 0 elements announced, but the model has 1"),
                (Box::new(|| nominals(c, xp, 4)), "x_nominal: 4 elements announced"),
                (Box::new(|| count(c, std::ptr::null_mut())), "n is NULL"),
                (Box::new(|| completed(c, 1, null_flag, p)), "enterEventMode is NULL"),
                (Box::new(|| update(c, p, p, p, p, p, next)), "not allowed in state continuous-time mode"),
            ]
        };
        let mut check = |cases: &[(Call, &str)]| {
            for (i, (make, message)) in cases.iter().enumerate() {
                dirty.log.clear();
                assert_eq!(make(), ERROR, "case {i} at step {k}");
                assert!(dirty.log.last_error().contains(message), "case {i}: expected {message:?} in {:?}", dirty.log.last_error());
                refused += 1;
            }
        };
        check(&in_event);
        // Into continuous-time mode and back, as the clean run's step does, then its step.
        assert_eq!(unsafe { set_time(c, t) }, OK);
        assert_eq!(unsafe { update(c, p, p.wrapping_add(1), p.wrapping_add(2), p.wrapping_add(3), p.wrapping_add(4), next) }, OK);
        assert_eq!(dirty.only("fmi3EnterContinuousTimeMode"), OK);
        check(&in_ct);
        assert_eq!(dirty.only("fmi3EnterEventMode"), OK);
        me3_step(&dirty, t, 1e-3, u);
    }
    assert_eq!(clean.serialize_state(), dirty.serialize_state(), "the refused calls changed the instance");
    assert_eq!(refused, 14 * STEPS);
    assert_documented("docs/reliability.md", &format!("14 kinds x {STEPS} steps = **{}**", grouped(refused)));
}
