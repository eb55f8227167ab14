//! Every one of the 44 functions called in every state of the FMI 2.0 co-simulation state
//! machine, on both real binaries: a legal call does its work, an illegal one (the 10 Model
//! Exchange functions on a co-simulation instance among them) returns fmi2Error with a log
//! message and leaves the state as it was; nothing crashes. The Model Exchange state machine
//! is `model_exchange.rs`'s.

use std::ffi::{CStr, c_char, c_int};

use fmu_abi_tests::*;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum S {
    Instantiated,
    InitializationMode,
    StepComplete,
    Terminated,
    Error,
}
use S::*;
const STATES: [S; 5] = [Instantiated, InitializationMode, StepComplete, Terminated, Error];

/// Names of an input, a parameter and an output of each FMU, for the calls and the probe.
struct Names {
    input: &'static str,
    parameter: &'static str,
    output: &'static str,
}

fn names(fmu: &Fmu) -> Names {
    match fmu.name {
        "ServoPlant" => Names { input: "u", parameter: "gamma1", output: "x" },
        _ => Names { input: "x", parameter: "kp", output: "u" },
    }
}

/// Drives a fresh instance into `state`.
fn reach(fmu: &Fmu, state: S) -> Raw<'_> {
    let r = Raw::new(fmu);
    let a = &fmu.api;
    unsafe {
        match state {
            Instantiated => {}
            InitializationMode => {
                assert_eq!((a.fmi2SetupExperiment)(r.c, 0, 0.0, 0.0, 0, 0.0), OK);
                assert_eq!((a.fmi2EnterInitializationMode)(r.c), OK);
            }
            StepComplete => r.init(),
            Terminated => {
                r.init();
                assert_eq!(r.step(0.0, 1e-3), OK);
                assert_eq!((a.fmi2Terminate)(r.c), OK);
            }
            Error => {
                drive_into_error(&r);
            }
        }
    }
    r
}

/// A model failure (not a refused call) is what moves an instance into the error state:
/// parameters that make the numbers blow up within a few steps.
fn drive_into_error(r: &Raw<'_>) {
    for &(name, value) in blow_up_parameters(r.fmu.name) {
        assert_eq!(r.set(name, value), OK);
    }
    r.init();
    let mut t = 0.0;
    for _ in 0..10_000 {
        if r.fmu.name == "ServoIdentifier" {
            r.set("x", blow_up_input(t));
        }
        let status = r.step(t, 1e-3);
        if status == ERROR {
            assert!(r.last_error().contains("error state"), "{}", r.last_error());
            return;
        }
        assert_eq!(status, OK);
        t += 1e-3;
    }
    panic!("{}: did not fail within 10 s of blow-up parameters", r.fmu.name);
}

/// Identifies the state of an instance by calls whose legality differs between states.
fn probe(r: &Raw<'_>) -> S {
    let n = names(r.fmu);
    let a = &r.fmu.api;
    let mut value = 0.0;
    let out_vr = r.fmu.vr(n.output);
    let par_vr = r.fmu.vr(n.parameter);
    let par_start = r.fmu.md.variable(n.parameter).unwrap().real.as_ref().unwrap().start.unwrap();
    let in_vr = r.fmu.vr(n.input);
    let signature = unsafe {
        (
            (a.fmi2GetReal)(r.c, &out_vr, 1, &mut value) == OK,
            (a.fmi2SetReal)(r.c, &par_vr, 1, &par_start) == OK,
            (a.fmi2SetReal)(r.c, &in_vr, 1, &0.0) == OK,
            (a.fmi2GetRealStatus)(r.c, fmi2LastSuccessfulTime, &mut value) == OK,
        )
    };
    match signature {
        (false, true, true, false) => Instantiated,
        (true, true, true, false) => InitializationMode,
        (true, false, true, true) => StepComplete,
        (true, false, false, true) => Terminated,
        (true, false, false, false) => Error,
        other => panic!("unrecognised state signature {other:?}"),
    }
}

#[derive(Debug, PartialEq, Clone, Copy)]
enum Expect {
    Ok,
    Discard,
    Refused,
}

/// The FMI 2.0 co-simulation table of which function may be called in which state
/// (standard, section 4.2.4), and what this FMU answers to a legal call.
fn expected(function: &str, s: S) -> (Expect, Option<S>) {
    use Expect::*;
    let any = true;
    let get = matches!(s, InitializationMode | StepComplete | Terminated | Error);
    let set = matches!(s, Instantiated | InitializationMode | StepComplete);
    let status = matches!(s, StepComplete | Terminated);
    let legal = |ok: bool, e: Expect| if ok { (e, Some(s)) } else { (Refused, Some(s)) };
    match function {
        "fmi2SetDebugLogging" => legal(any, Ok),
        "fmi2SetupExperiment" => legal(s == Instantiated, Ok),
        "fmi2EnterInitializationMode" => {
            if s == Instantiated {
                (Ok, Some(InitializationMode))
            } else {
                (Refused, Some(s))
            }
        }
        "fmi2ExitInitializationMode" => {
            if s == InitializationMode {
                (Ok, Some(StepComplete))
            } else {
                (Refused, Some(s))
            }
        }
        "fmi2Terminate" => {
            if s == StepComplete {
                (Ok, Some(Terminated))
            } else {
                (Refused, Some(s))
            }
        }
        "fmi2Reset" => (Ok, Some(Instantiated)),
        "fmi2FreeInstance" => (Ok, None),
        "fmi2GetReal" | "fmi2GetInteger" | "fmi2GetBoolean" | "fmi2GetString" => legal(get, Ok),
        "fmi2SetReal" | "fmi2SetInteger" | "fmi2SetBoolean" | "fmi2SetString" => legal(set, Ok),
        "fmi2GetFMUstate"
        | "fmi2SetFMUstate"
        | "fmi2FreeFMUstate"
        | "fmi2SerializedFMUstateSize"
        | "fmi2SerializeFMUstate"
        | "fmi2DeSerializeFMUstate" => legal(any, Ok),
        // Declared unsupported in the modelDescription: refused in every state.
        "fmi2GetDirectionalDerivative"
        | "fmi2SetRealInputDerivatives"
        | "fmi2GetRealOutputDerivatives"
        | "fmi2CancelStep"
        | "fmi2GetIntegerStatus" => (Refused, Some(s)),
        "fmi2DoStep" => legal(s == StepComplete, Ok),
        "fmi2GetStatus" | "fmi2GetStringStatus" => legal(status, Discard),
        "fmi2GetRealStatus" | "fmi2GetBooleanStatus" => legal(status, Ok),
        // Model Exchange functions: never on a co-simulation instance.
        f if MODEL_EXCHANGE_NAMES.contains(&f) => (Refused, Some(s)),
        other => panic!("no expectation for {other}"),
    }
}

/// Makes one call of `function` on `r` with valid arguments.
fn call(r: &Raw<'_>, function: &str, serialized: &[c_char]) -> c_int {
    let a = &r.fmu.api;
    let n = names(r.fmu);
    let c = r.c;
    let out_vr = r.fmu.vr(n.output);
    let in_vr = r.fmu.vr(n.input);
    let bool_in = r.fmu.md.variable("adapt").map(|v| v.value_reference);
    let mut real = 0.0;
    let mut int = 0;
    let mut boolean = 0;
    let mut string: fmi2String = std::ptr::null();
    let null_vr: *const u32 = std::ptr::null();
    unsafe {
        match function {
            "fmi2SetDebugLogging" => (a.fmi2SetDebugLogging)(c, fmi2False, 0, std::ptr::null()),
            "fmi2SetupExperiment" => (a.fmi2SetupExperiment)(c, 0, 0.0, 0.0, 1, 100.0),
            "fmi2EnterInitializationMode" => (a.fmi2EnterInitializationMode)(c),
            "fmi2ExitInitializationMode" => (a.fmi2ExitInitializationMode)(c),
            "fmi2Terminate" => (a.fmi2Terminate)(c),
            "fmi2Reset" => (a.fmi2Reset)(c),
            "fmi2GetReal" => (a.fmi2GetReal)(c, &out_vr, 1, &mut real),
            "fmi2GetInteger" => (a.fmi2GetInteger)(c, null_vr, 0, &mut int),
            "fmi2GetBoolean" => (a.fmi2GetBoolean)(c, null_vr, 0, &mut boolean),
            "fmi2GetString" => (a.fmi2GetString)(c, null_vr, 0, &mut string),
            "fmi2SetReal" => (a.fmi2SetReal)(c, &in_vr, 1, &0.0),
            "fmi2SetInteger" => (a.fmi2SetInteger)(c, null_vr, 0, &int),
            "fmi2SetBoolean" => match bool_in {
                Some(vr) => (a.fmi2SetBoolean)(c, &vr, 1, &fmi2True),
                None => (a.fmi2SetBoolean)(c, null_vr, 0, &boolean),
            },
            "fmi2SetString" => (a.fmi2SetString)(c, null_vr, 0, &string),
            "fmi2GetFMUstate" | "fmi2SetFMUstate" | "fmi2FreeFMUstate" | "fmi2SerializedFMUstateSize" | "fmi2SerializeFMUstate" => {
                let mut state: fmi2FMUstate = std::ptr::null_mut();
                let got = (a.fmi2GetFMUstate)(c, &mut state);
                if function == "fmi2GetFMUstate" || got != OK {
                    return got;
                }
                let mut size = 0usize;
                let status = match function {
                    "fmi2SetFMUstate" => (a.fmi2SetFMUstate)(c, state),
                    "fmi2SerializedFMUstateSize" => (a.fmi2SerializedFMUstateSize)(c, state, &mut size),
                    "fmi2SerializeFMUstate" => {
                        assert_eq!((a.fmi2SerializedFMUstateSize)(c, state, &mut size), OK);
                        let mut buf = vec![0 as c_char; size];
                        (a.fmi2SerializeFMUstate)(c, state, buf.as_mut_ptr(), size)
                    }
                    _ => OK,
                };
                let freed = (a.fmi2FreeFMUstate)(c, &mut state);
                if function == "fmi2FreeFMUstate" { freed } else { status }
            }
            "fmi2DeSerializeFMUstate" => {
                let mut state: fmi2FMUstate = std::ptr::null_mut();
                let status = (a.fmi2DeSerializeFMUstate)(c, serialized.as_ptr(), serialized.len(), &mut state);
                if status == OK {
                    assert_eq!((a.fmi2FreeFMUstate)(c, &mut state), OK);
                }
                status
            }
            "fmi2GetDirectionalDerivative" => (a.fmi2GetDirectionalDerivative)(c, &out_vr, 1, &in_vr, 1, &1.0, &mut real),
            "fmi2SetRealInputDerivatives" => (a.fmi2SetRealInputDerivatives)(c, &in_vr, 1, &1, &0.0),
            "fmi2GetRealOutputDerivatives" => (a.fmi2GetRealOutputDerivatives)(c, &out_vr, 1, &1, &mut real),
            "fmi2DoStep" => {
                let mut now = 0.0;
                (a.fmi2GetRealStatus)(c, fmi2LastSuccessfulTime, &mut now);
                (a.fmi2DoStep)(c, now, 1e-3, fmi2True)
            }
            "fmi2CancelStep" => (a.fmi2CancelStep)(c),
            "fmi2GetStatus" => (a.fmi2GetStatus)(c, fmi2DoStepStatus, &mut int),
            "fmi2GetRealStatus" => (a.fmi2GetRealStatus)(c, fmi2LastSuccessfulTime, &mut real),
            "fmi2GetIntegerStatus" => (a.fmi2GetIntegerStatus)(c, fmi2DoStepStatus, &mut int),
            "fmi2GetBooleanStatus" => (a.fmi2GetBooleanStatus)(c, fmi2Terminated, &mut boolean),
            "fmi2GetStringStatus" => (a.fmi2GetStringStatus)(c, fmi2PendingStatus, &mut string),
            other => call_me(r, other).unwrap_or_else(|| panic!("no call for {other}")),
        }
    }
}

fn matrix(name: &'static str) -> usize {
    let fmu = Fmu::load(name);
    // Bytes of a valid state of this FMU, for fmi2DeSerializeFMUstate.
    let serialized: Vec<c_char> = Raw::initialized(&fmu).serialize_state().into_iter().map(|b| b as c_char).collect();
    let mut cells = 0;
    for &state in &STATES {
        // The three functions that take no instance: answers do not depend on any state.
        let r = reach(&fmu, state);
        unsafe {
            assert_eq!(CStr::from_ptr((fmu.api.fmi2GetTypesPlatform)()).to_str().unwrap(), "default");
            assert_eq!(CStr::from_ptr((fmu.api.fmi2GetVersion)()).to_str().unwrap(), "2.0");
        }
        let other = Raw::initialized(&fmu);
        assert_eq!(probe(&other), StepComplete, "a second instance is independent of one in {state:?}");
        drop(other);
        assert_eq!(probe(&r), state, "{name}: {state:?} reached");
        cells += 3;

        let functions = FUNCTION_NAMES.iter().chain(&MODEL_EXCHANGE_NAMES);
        for function in functions.filter(|f| !matches!(**f, "fmi2GetTypesPlatform" | "fmi2GetVersion" | "fmi2Instantiate")) {
            let r = reach(&fmu, state);
            r.callbacks.log.clear();
            let (expect, next) = expected(function, state);
            if *function == "fmi2FreeInstance" {
                unsafe { (fmu.api.fmi2FreeInstance)(r.c) };
                r.forget();
                cells += 1;
                continue;
            }
            let status = call(&r, function, &serialized);
            let want = match expect {
                Expect::Ok => OK,
                Expect::Discard => DISCARD,
                Expect::Refused => ERROR,
            };
            assert_eq!(status, want, "{name}: {function} in {state:?}; log: {:?}", r.callbacks.log.all());
            if expect == Expect::Refused {
                let message = r.last_error();
                assert!(message.contains(function), "{name}: {function} in {state:?} refused without naming itself: {message:?}");
            }
            let after = probe(&r);
            assert_eq!(Some(after), next, "{name}: state after {function} in {state:?}");
            cells += 1;
        }
    }
    cells
}

/// How docs/reliability.md counts the cells of both FMUs.
fn documented_cells(cells_per_fmu: usize) -> String {
    format!("44 functions x {} states x 2 FMUs = **{} cells**", STATES.len(), 2 * cells_per_fmu)
}

#[test]
fn every_function_in_every_state_servo_plant() {
    let cells = matrix("ServoPlant");
    assert_eq!(cells, 44 * STATES.len());
    println!("ServoPlant: {cells} (function, state) cells checked");
    assert_documented("docs/reliability.md", &documented_cells(cells));
}

#[test]
fn every_function_in_every_state_servo_identifier() {
    let cells = matrix("ServoIdentifier");
    assert_eq!(cells, 44 * STATES.len());
    println!("ServoIdentifier: {cells} (function, state) cells checked");
    assert_documented("docs/reliability.md", &documented_cells(cells));
}

// ---- the Model Exchange state machine (FMI 2.0, section 3.2.3) ----

/// Drives a fresh Model Exchange instance into `state`; into the error state by a
/// derivative that is not finite (a state of 1e10 rad/s under gamma2 = -1e300).
fn reach_me(fmu: &Fmu, state: Me) -> Raw<'_> {
    let r = Raw::new_me(fmu);
    let (a, m) = (&fmu.api, &fmu.me);
    unsafe {
        match state {
            Me::Instantiated => {}
            Me::InitializationMode => {
                assert_eq!((a.fmi2SetupExperiment)(r.c, 0, 0.0, 0.0, 0, 0.0), OK);
                assert_eq!((a.fmi2EnterInitializationMode)(r.c), OK);
            }
            Me::EventMode => r.init(),
            Me::ContinuousTimeMode => {
                r.init();
                assert_eq!((m.fmi2EnterContinuousTimeMode)(r.c), OK);
            }
            Me::Terminated => {
                r.init();
                assert_eq!((a.fmi2Terminate)(r.c), OK);
            }
            Me::Error => {
                assert_eq!(r.set("gamma2", -1e300), OK);
                r.init();
                assert_eq!((m.fmi2EnterContinuousTimeMode)(r.c), OK);
                assert_eq!((m.fmi2SetContinuousStates)(r.c, [0.0, 1e10].as_ptr(), 2), OK);
                let mut dx = [0.0; 2];
                assert_eq!((m.fmi2GetDerivatives)(r.c, dx.as_mut_ptr(), 2), ERROR);
                assert!(r.last_error().contains("not finite") && r.last_error().contains("error state"), "{}", r.last_error());
            }
        }
    }
    assert_eq!(r.state_index(), me_index(state), "{state:?} reached");
    r
}

/// What a Model Exchange instance answers to `function` in `s` (FMI 2.0, section 3.2.3), and
/// the state after it.
fn expected_me(function: &str, s: Me) -> (c_int, Me) {
    use Me::*;
    let get = !matches!(s, Instantiated);
    let set = matches!(s, Instantiated | InitializationMode | EventMode | ContinuousTimeMode);
    let event_or_ct = matches!(s, EventMode | ContinuousTimeMode);
    let legal = |ok: bool| (if ok { OK } else { ERROR }, s);
    let to = |ok: bool, next: Me| if ok { (OK, next) } else { (ERROR, s) };
    match function {
        "fmi2SetDebugLogging" | "fmi2GetFMUstate" | "fmi2SetFMUstate" | "fmi2FreeFMUstate" => legal(true),
        "fmi2SerializedFMUstateSize" | "fmi2SerializeFMUstate" | "fmi2DeSerializeFMUstate" => legal(true),
        "fmi2SetupExperiment" => legal(s == Instantiated),
        "fmi2EnterInitializationMode" => to(s == Instantiated, InitializationMode),
        "fmi2ExitInitializationMode" => to(s == InitializationMode, EventMode),
        "fmi2Terminate" => to(event_or_ct, Terminated),
        "fmi2Reset" => (OK, Instantiated),
        "fmi2GetReal" | "fmi2GetInteger" | "fmi2GetBoolean" | "fmi2GetString" => legal(get),
        "fmi2SetReal" | "fmi2SetInteger" | "fmi2SetBoolean" | "fmi2SetString" => legal(set),
        "fmi2EnterEventMode" => to(event_or_ct, EventMode),
        "fmi2NewDiscreteStates" => legal(s == EventMode),
        "fmi2EnterContinuousTimeMode" => to(s == EventMode, ContinuousTimeMode),
        "fmi2CompletedIntegratorStep" | "fmi2SetContinuousStates" => legal(s == ContinuousTimeMode),
        "fmi2SetTime" => legal(event_or_ct),
        "fmi2GetEventIndicators" | "fmi2GetContinuousStates" => legal(get),
        // Legal in the error state, where the model's numbers are not finite (how it got there).
        "fmi2GetDerivatives" => legal(event_or_ct || s == Terminated),
        "fmi2GetNominalsOfContinuousStates" => legal(s != InitializationMode),
        // Co-simulation functions, and what the description does not declare.
        _ => (ERROR, s),
    }
}

#[test]
fn every_function_in_every_model_exchange_state_servo_plant() {
    let fmu = Fmu::load("ServoPlant");
    let serialized: Vec<c_char> = Raw::initialized(&fmu).serialize_state().into_iter().map(|b| b as c_char).collect();
    let mut cells = 0;
    for &state in &ME_STATES {
        let functions = FUNCTION_NAMES.iter().chain(&MODEL_EXCHANGE_NAMES);
        for function in functions.filter(|f| !matches!(**f, "fmi2GetTypesPlatform" | "fmi2GetVersion" | "fmi2Instantiate")) {
            let r = reach_me(&fmu, state);
            r.callbacks.log.clear();
            cells += 1;
            if *function == "fmi2FreeInstance" {
                unsafe { (fmu.api.fmi2FreeInstance)(r.c) };
                r.forget();
                continue;
            }
            let (want, next) = expected_me(function, state);
            let status = call(&r, function, &serialized);
            assert_eq!(status, want, "ServoPlant ME: {function} in {state:?}; log: {:?}", r.callbacks.log.all());
            if want == ERROR {
                let message = r.last_error();
                assert!(message.contains(function), "{function} in {state:?} refused without naming itself: {message:?}");
            }
            assert_eq!(r.state_index(), me_index(next), "ServoPlant ME: state after {function} in {state:?}");
        }
    }
    assert_eq!(cells, 41 * ME_STATES.len());
    assert_documented("docs/reliability.md", &format!("41 functions x 6 states = **{cells} cells**"));
}
