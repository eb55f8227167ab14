//! Model Exchange units in the master, against exact solutions and closed forms: the test
//! FMUs of `tests/test-fmus/me`, FMI 2.0 and FMI 3.0, alone and beside a co-simulation unit;
//! and the errors of bad Model Exchange units. Every bound here is the one the docs state;
//! each check has a control that fails it.

use std::sync::{Arc, Mutex};

use cosim_master::{EventKind, MasterError, MeFailure, RunConfig, Solver, StepPlan, System};
use fmi_importer::{Fmu, Value};
use test_fmus::me::{self, MeModel};

const VERSIONS: [bool; 2] = [false, true];

struct Loaded {
    _dir: tempfile::TempDir,
    fmu: Fmu,
}

fn load(m: &MeModel, fmi3: bool) -> Loaded {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("{}.fmu", m.name));
    me::me_fmu(&path, m, fmi3);
    Loaded { fmu: Fmu::load(&path).unwrap(), _dir: dir }
}

fn cfg(stop: f64, h: f64, solver: Solver, tolerance: f64) -> RunConfig<'static> {
    RunConfig { stop, step: StepPlan::Fixed(h), solver, tolerance: Some(tolerance), ..Default::default() }
}

/// One unit `m` of `fmu`, recording `vars`, with the given start values.
fn system(fmu: &Fmu, vars: &[&str], starts: &[(&str, f64)]) -> System {
    let mut sys = System::new();
    sys.add_unit("m", fmu).unwrap();
    for (v, x) in starts {
        sys.set_start(&format!("m.{v}"), Value::Real(*x)).unwrap();
    }
    for v in vars {
        sys.record(&format!("m.{v}")).unwrap();
    }
    sys
}

/// The largest error of column `name` against `exact(t)`.
fn max_error(rec: &cosim_master::Recording, name: &str, exact: impl Fn(f64) -> f64) -> f64 {
    let col = rec.column(name).unwrap();
    rec.time().iter().zip(&col).map(|(t, x)| (x - exact(*t)).abs()).fold(0.0, f64::max)
}

fn dahlquist_error(fmi3: bool, solver: Solver, tolerance: f64) -> f64 {
    let l = load(&me::DAHLQUIST, fmi3);
    let rec = system(&l.fmu, &["x"], &[]).run(cfg(10.0, 1.0, solver, tolerance)).unwrap();
    assert_eq!(rec.rows(), 11);
    max_error(&rec, "m.x", |t| (-t).exp())
}

/// Dahlquist's x' = -x over 10 s, communication step 1 s: the largest error at the points.
/// The error-controlled solver's global error stays within the tolerance (0.2 times it,
/// measured); the fixed-step ones within their step's truncation error.
#[test]
fn dahlquist_matches_its_exact_solution() {
    for fmi3 in VERSIONS {
        for tolerance in [1e-6, 1e-8, 1e-10] {
            let e = dahlquist_error(fmi3, Solver::Dopri5, tolerance);
            eprintln!("fmi3 {fmi3}: Dahlquist, dopri5 at {tolerance:e}: largest error {e:e}");
            assert!(e <= tolerance, "fmi3 {fmi3}: dopri5 at {tolerance:e}: error {e:e}");
        }
        // Control: a looser tolerance gives an error the tight bound refuses.
        assert!(dahlquist_error(fmi3, Solver::Dopri5, 1e-3) > 1e-6);
        // RK4 at 0.01 s: 3.1e-11; one RK4 step per second: 7.1e-3; Euler at 1 ms: 1.8e-4 (h/2 e^-1).
        assert!(dahlquist_error(fmi3, Solver::Rk4 { step: Some(0.01) }, 1e-6) < 1e-10);
        assert!(dahlquist_error(fmi3, Solver::Rk4 { step: None }, 1e-6) > 1e-3);
        let euler = dahlquist_error(fmi3, Solver::Euler { step: Some(1e-3) }, 1e-6);
        assert!((euler - 0.5e-3 * (-1.0f64).exp()).abs() < 1e-5, "{euler}");
    }
}

/// The events a run's units handled, as (unit, time, kind).
fn events(cfg: &mut RunConfig<'static>) -> Arc<Mutex<Vec<(usize, f64, EventKind)>>> {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let log = seen.clone();
    cfg.on_event = Some(Box::new(move |u, t, k| log.lock().unwrap().push((u, t, k))));
    seen
}

/// The bounce times of h(0) = 1, e = 0.7, g = 9.81 in closed form: t1 = sqrt(2 / g), then
/// 2 e^k sqrt(2 / g) apart.
fn bounce_times(n: usize) -> Vec<f64> {
    let t1 = (2.0f64 / 9.81).sqrt();
    let mut t = vec![t1];
    for k in 1..n {
        t.push(t[k - 1] + 2.0 * 0.7f64.powi(k as i32) * t1);
    }
    t
}

fn bounces(fmi3: bool, event_tolerance: f64) -> Vec<f64> {
    let l = load(&me::BOUNCING_BALL, fmi3);
    let mut c = RunConfig { event_tolerance, ..cfg(3.0, 0.1, Solver::Dopri5, 1e-6) };
    let seen = events(&mut c);
    let rec = system(&l.fmu, &["h", "v", "bounces"], &[]).run(c).unwrap();
    let times: Vec<f64> = seen.lock().unwrap().iter().filter(|e| e.2 == EventKind::State).map(|e| e.1).collect();
    assert_eq!(rec.column("m.bounces").unwrap().last(), Some(&(times.len() as f64)));
    times
}

/// The bounces are where the closed form puts them: the free fall between them is a
/// quadratic, which the solver's steps and the cubic interpolant hold exactly, so what is left
/// is the location (to the event tolerance, by default 1e-10 s) and rounding. The first
/// bounce is within the event tolerance (4.6e-11 s late, measured); each later one inherits
/// the lateness of those before (a bounce located late leaves a little faster), 3.3e-9 s by
/// the 11th.
#[test]
fn bounce_times_match_the_closed_form() {
    for fmi3 in VERSIONS {
        let times = bounces(fmi3, cosim_master::model_exchange::EVENT_TIME_TOLERANCE);
        // Bounces until v < v_min = 0.1: 0.7^k sqrt(2 g) < 0.1 from k = 11.
        assert_eq!(times.len(), 11, "{times:?}");
        let closed = bounce_times(11);
        let late: Vec<f64> = times.iter().zip(&closed).map(|(got, want)| got - want).collect();
        eprintln!("fmi3 {fmi3}: bounces late against the closed form [s]: {late:?}");
        assert!(late[0] >= 0.0 && late[0] <= 1e-10, "fmi3 {fmi3}: first bounce {} s late", late[0]);
        assert!(late.iter().all(|d| d.abs() < 5e-9), "fmi3 {fmi3}: {late:?}");
        // Control: located to 1e-4 s, the first bounce is off by more than 1e-10 s.
        let coarse = bounces(fmi3, 1e-4)[0] - closed[0];
        assert!(coarse > 1e-10 && coarse <= 1e-4, "{coarse}");
    }
}

/// Stair's steps are at its time events, exactly, though they fall between communication
/// points (0.3 s apart); x, the integral of the staircase, is exact to rounding.
#[test]
fn time_events_are_hit_exactly() {
    for fmi3 in VERSIONS {
        let l = load(&me::STAIR, fmi3);
        let mut c = cfg(3.0, 0.3, Solver::Dopri5, 1e-6);
        let seen = events(&mut c);
        let rec = system(&l.fmu, &["x", "y"], &[]).run(c).unwrap();
        let times: Vec<f64> = seen.lock().unwrap().iter().map(|e| e.1).collect();
        assert_eq!(times, [0.5, 1.0, 1.5, 2.0, 2.5, 3.0], "fmi3 {fmi3}");
        let stair = |t: f64| {
            let n = (t / 0.5).floor();
            0.5 * n * (n - 1.0) / 2.0 + n * (t - 0.5 * n)
        };
        assert!(max_error(&rec, "m.x", stair) < 1e-12);
        assert!(max_error(&rec, "m.y", |t| (t / 0.5).floor()) == 0.0);
    }
}

/// Ticker has no continuous state, and answers any call of a state vector with an error (as
/// the Reference FMUs without states do): the importer makes none, and its time events still
/// count, both versions, with each integrator.
#[test]
fn a_unit_without_continuous_states_runs_on_its_time_events() {
    for fmi3 in VERSIONS {
        let l = load(&me::TICKER, fmi3);
        for solver in [Solver::Dopri5, Solver::Rk4 { step: None }, Solver::Euler { step: None }] {
            let mut c = cfg(3.0, 0.3, solver, 1e-6);
            let seen = events(&mut c);
            let rec = system(&l.fmu, &["y"], &[]).run(c).unwrap_or_else(|e| panic!("fmi3 {fmi3}, {solver:?}: {e}"));
            let times: Vec<f64> = seen.lock().unwrap().iter().map(|e| e.1).collect();
            assert_eq!(times, [0.5, 1.0, 1.5, 2.0, 2.5, 3.0], "fmi3 {fmi3}, {solver:?}");
            assert!(max_error(&rec, "m.y", |t| (t / 0.5).floor()) == 0.0);
        }
    }
}

/// StepEvent asks for event mode after the first step that reaches each level (0.3, 0.6, ...):
/// with RK4 at 0.1 s the steps end on the grid k * 0.1, so the events are at 0.3, 0.6, 0.9, ...
/// (to rounding: x is summed step by step).
#[test]
fn step_events_follow_completed_integrator_step() {
    for fmi3 in VERSIONS {
        let l = load(&me::STEP_EVENT, fmi3);
        let mut c = cfg(2.0, 0.5, Solver::Rk4 { step: Some(0.1) }, 1e-6);
        let seen = events(&mut c);
        let rec = system(&l.fmu, &["x", "y"], &[]).run(c).unwrap();
        let got: Vec<(f64, EventKind)> = seen.lock().unwrap().iter().map(|e| (e.1, e.2)).collect();
        assert_eq!(got.len(), 6, "{got:?}");
        for (i, (t, kind)) in got.iter().enumerate() {
            assert_eq!(*kind, EventKind::Step);
            let want = 0.3 * (i + 1) as f64;
            // x at a step's end is k * 0.1 summed: the step that reaches the level is the one
            // ending at it or, where the sum falls just short, the next one.
            assert!((t - want).abs() < 1e-9 || (t - want - 0.1).abs() < 1e-9, "event {i} at {t}");
        }
        assert_eq!(rec.column("m.y").unwrap().last(), Some(&6.0));
    }
}

/// Van der Pol (mu = 1) over 20 s against a reference from the same solver at 1e-12: the run
/// at 1e-6 is within 1e-4 of it at every point, and a fixed RK4 step of 1 ms within 1e-9.
#[test]
fn van_der_pol_matches_a_high_accuracy_reference() {
    for fmi3 in VERSIONS {
        let l = load(&me::VAN_DER_POL, fmi3);
        let run = |solver, tol| system(&l.fmu, &["x0", "x1"], &[]).run(cfg(20.0, 0.1, solver, tol)).unwrap();
        let reference = run(Solver::Dopri5, 1e-12);
        let diff = |rec: &cosim_master::Recording| {
            ["m.x0", "m.x1"]
                .iter()
                .flat_map(|n| rec.column(n).unwrap().into_iter().zip(reference.column(n).unwrap()).map(|(a, b)| (a - b).abs()))
                .fold(0.0, f64::max)
        };
        let loose = diff(&run(Solver::Dopri5, 1e-6));
        eprintln!("fmi3 {fmi3}: Van der Pol, dopri5 at 1e-6 against 1e-12: {loose:e}");
        assert!(loose < 1e-4 && loose > 1e-9, "dopri5 at 1e-6: {loose:e}");
        let rk4 = diff(&run(Solver::Rk4 { step: Some(1e-3) }, 1e-6));
        assert!(rk4 < 1e-9, "rk4 at 1 ms: {rk4:e}");
    }
}

/// A Model Exchange unit beside a co-simulation one: the Gain FMU (co-simulation) reads
/// Dahlquist's x and feeds 2 x back into its input u, held over each step, so
/// x_{k+1} = x_k e^-h + 2 x_k (1 - e^-h) exactly.
#[test]
fn a_model_exchange_unit_runs_beside_co_simulation_units() {
    let gain_dir = tempfile::tempdir().unwrap();
    let gain_path = gain_dir.path().join("Gain.fmu");
    test_fmus::gain_fmu(&gain_path);
    let gain = Fmu::load(&gain_path).unwrap();
    for fmi3 in VERSIONS {
        let l = load(&me::DAHLQUIST, fmi3);
        let mut sys = System::new();
        sys.add_unit("plant", &l.fmu).unwrap();
        sys.add_unit("gain", &gain).unwrap();
        sys.connect("plant.x", "gain.u").unwrap();
        sys.connect("gain.y", "plant.u").unwrap();
        sys.record("plant.x").unwrap();
        sys.record("plant.u").unwrap();
        let h = 0.1;
        let rec = sys.run(cfg(2.0, h, Solver::Dopri5, 1e-10)).unwrap();
        let x = rec.column("plant.x").unwrap();
        let u = rec.column("plant.u").unwrap();
        let mut want = 1.0;
        for k in 0..x.len() {
            assert!((x[k] - want).abs() < 1e-9 * want, "fmi3 {fmi3}: step {k}: {} against {want}", x[k]);
            assert_eq!(u[k], 2.0 * x[k], "the input is the gain's output at the same point");
            want = want * (-h).exp() + 2.0 * want * (1.0 - (-h).exp());
        }
        // Control: the input changes the solution (without it x would decay).
        assert!(x.last().unwrap() > &1.0);
    }
}

/// Runs Faulty in `mode` (t_fail = 0.5) over 2 s at 0.1 s.
fn faulty(fmi3: bool, mode: f64) -> Result<cosim_master::Recording, MasterError> {
    let l = load(&me::FAULTY, fmi3);
    system(&l.fmu, &["x"], &[("mode", mode)]).run(cfg(2.0, 0.1, Solver::Dopri5, 1e-6))
}

/// The failure of a Model Exchange unit: its reason, time and the rows kept.
fn failure(r: Result<cosim_master::Recording, MasterError>) -> (MeFailure, f64, usize, String) {
    match r {
        Err(e @ MasterError::ModelExchange { .. }) => {
            let text = e.to_string();
            let MasterError::ModelExchange { unit, time, reason, rows, partial } = e else { unreachable!() };
            assert_eq!(unit, "m");
            assert_eq!(partial.rows(), rows);
            (reason, time, rows, text)
        }
        other => panic!("expected a Model Exchange failure, got {other:?}"),
    }
}

#[test]
fn bad_model_exchange_units_end_the_run_naming_unit_time_and_reason() {
    for fmi3 in VERSIONS {
        // Control: mode 0 runs to the end.
        assert_eq!(faulty(fmi3, 0.0).unwrap().rows(), 21);
        // A NaN derivative from t = 0.5: the step to 0.5 evaluates it there (its last stage),
        // so the rows to 0.4 are kept.
        let (reason, time, rows, text) = failure(faulty(fmi3, 1.0));
        assert!(matches!(&reason, MeFailure::NotFinite { name, value } if name == "der(x)" && value.is_nan()), "{reason}");
        assert_eq!((time, rows), (0.5, 5));
        assert_eq!(text, "m: at t = 0.5: the FMU returned NaN as the derivative der(x) (5 rows were recorded before)");
        // An event iteration that never settles (at the time event 0.5, the end of the step
        // from 0.4).
        let (reason, time, rows, _) = failure(faulty(fmi3, 2.0));
        assert_eq!((reason, time, rows), (MeFailure::EventIteration, 0.5, 5));
        // Chattering from t = 1, where x reaches 0 and its derivative switches at every crossing.
        let (reason, time, rows, text) = failure(faulty(fmi3, 3.0));
        assert!(matches!(reason, MeFailure::Chattering { since } if (since - 1.0).abs() < 1e-6), "{text}");
        assert!((time - 1.0).abs() < 1e-4 && rows == 11, "{text}");
        assert!(text.contains("state events chatter: 100 in a row, each within 1e-6 s of the one before"), "{text}");
    }
}

/// Faulty mode 5 asks for a time event at 0.5 three times (twice at the instant it is in):
/// three events at 0.5, and the trajectory is mode 0's, as x' = -x goes on unchanged.
#[test]
fn time_events_at_the_same_instant_are_handled_in_turn() {
    for fmi3 in VERSIONS {
        let l = load(&me::FAULTY, fmi3);
        let mut c = cfg(2.0, 0.1, Solver::Dopri5, 1e-6);
        let seen = events(&mut c);
        let rec = system(&l.fmu, &["x"], &[("mode", 5.0)]).run(c).unwrap();
        let got: Vec<(f64, EventKind)> = seen.lock().unwrap().iter().map(|e| (e.1, e.2)).collect();
        assert_eq!(got, [(0.5, EventKind::Time); 3]);
        assert_eq!(rec.column("m.x"), faulty(fmi3, 0.0).unwrap().column("m.x"));
    }
}

#[test]
fn terminate_simulation_ends_the_run_at_that_point() {
    for fmi3 in VERSIONS {
        let rec = faulty(fmi3, 4.0).unwrap();
        assert_eq!(rec.time().last(), Some(&0.5));
        assert_eq!(rec.rows(), 6);
        let x = rec.column("m.x").unwrap();
        assert!((x[5] - (-0.5f64).exp()).abs() < 1e-6, "the last row holds the state at 0.5");
    }
}

/// x' = -1e4 x: Euler at 1 ms multiplies x by -9 a step, and the run ends when x passes 1e150;
/// at 10 us Euler holds it (the control), and so does the error-controlled solver, by its
/// own small steps.
#[test]
fn a_step_the_explicit_solver_cannot_hold_is_refused() {
    for fmi3 in VERSIONS {
        let l = load(&me::DAHLQUIST, fmi3);
        let run = |solver| system(&l.fmu, &["x"], &[("k", 1e4)]).run(cfg(1.0, 0.01, solver, 1e-6));
        let (reason, time, rows, text) = failure(run(Solver::Euler { step: Some(1e-3) }));
        assert!(matches!(&reason, MeFailure::Diverged { name, solver: "euler", h } if name == "x" && (h - 1e-3).abs() < 1e-15), "{text}");
        // 9^n passes 1e150 after 158 steps: at 0.158 s.
        assert!((time - 0.158).abs() < 1e-9 && rows == 16, "{text}");
        assert!(run(Solver::Euler { step: Some(1e-5) }).unwrap().column("m.x").unwrap()[1].abs() < 1e-30);
        assert!(run(Solver::Dopri5).unwrap().column("m.x").unwrap()[1].abs() < 1e-6);
    }
}

/// `interface` per unit and `solver` in an experiment file; the errors name the file and line.
#[test]
fn experiment_files_choose_the_interface_and_the_solver() {
    use cosim_master::experiment::{Experiment, FmuCache};
    let dir = tempfile::tempdir().unwrap();
    me::me_fmu(&dir.path().join("Dahlquist.fmu"), &me::DAHLQUIST, false);
    let write = |solver: &str, interface: &str| {
        let text = format!(
            "stop = 1.0\nstep = 0.5\n{solver}\nrecord = [\"p.x\"]\n\n[[fmu]]\nname = \"p\"\npath = \"Dahlquist.fmu\"\n{interface}\n"
        );
        let file = dir.path().join("e.toml");
        std::fs::write(&file, text).unwrap();
        file
    };
    let exp = Experiment::from_file(&write("solver = { method = \"rk4\", step = 0.25 }", "interface = \"me\"")).unwrap();
    assert_eq!(exp.solver, Solver::Rk4 { step: Some(0.25) });
    let rec = exp.run(&mut FmuCache::new()).unwrap();
    // Two RK4 steps of 0.25 s per communication step: x(1) = (1 - 1/4 + 1/32 - 1/384 + 1/24576)^4.
    let r = 1.0 - 0.25 + 0.25f64.powi(2) / 2.0 - 0.25f64.powi(3) / 6.0 + 0.25f64.powi(4) / 24.0;
    assert!((rec.column("p.x").unwrap()[2] - r.powi(4)).abs() < 1e-15);
    assert_eq!(Experiment::from_file(&write("", "")).unwrap().solver, Solver::Dopri5, "the default");

    let err = |solver: &str, interface: &str| Experiment::from_file(&write(solver, interface)).map(drop).unwrap_err().to_string();
    let e = err("solver = \"cvode\"", "");
    assert!(e.ends_with("e.toml:3: solver: unknown solver \"cvode\" (euler, rk4 or dopri5)"), "{e}");
    let e = err("", "interface = \"model-exchange\"");
    assert!(e.ends_with("e.toml:9: interface \"model-exchange\" is neither \"cs\" (co-simulation) nor \"me\" (Model Exchange)"), "{e}");
    // The archive has no CoSimulation element: asked for it, loading fails at the [[fmu]]'s line.
    let exp = Experiment::from_file(&write("", "interface = \"cs\"")).unwrap();
    let e = exp.run(&mut FmuCache::new()).map(drop).unwrap_err().to_string();
    assert!(
        e.contains("e.toml:6: ") && e.ends_with("the FMU has no CoSimulation element, so it cannot be imported for co-simulation"),
        "{e}"
    );
}
