//! The co-simulation master on hand-made FMUs: ordering by direct feedthrough, algebraic
//! loops, start values, recording, variable steps, failures and hangs.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use cosim_master::{HangReport, MasterError, Propagation, RunConfig, StepPlan, System};
use fmi_importer::{Fmu, Value};
use test_fmus::*;

fn gain() -> (tempfile::TempDir, Fmu) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("Gain.fmu");
    gain_fmu(&path);
    let fmu = Fmu::load(&path).unwrap();
    (dir, fmu)
}

fn cfg(stop: f64, h: f64) -> RunConfig<'static> {
    RunConfig { start: 0.0, stop, step: StepPlan::Fixed(h), ..Default::default() }
}

/// a integrates a constant input (a.x = t); b multiplies a.x by k = 2 (b.y = 2 t, direct
/// feedthrough) and feeds it back into a's flag-less loop through c.
fn chain(fmu: &Fmu) -> System {
    let mut sys = System::new();
    sys.add_unit("a", fmu).unwrap();
    sys.add_unit("b", fmu).unwrap();
    sys.add_unit("c", fmu).unwrap();
    // Declared against the dependency order on purpose.
    sys.connect("b.y", "c.u").unwrap();
    sys.connect("a.x", "b.u").unwrap();
    sys.set_start("a.u", Value::Real(1.0)).unwrap();
    sys.set_start("b.k", Value::Integer(2)).unwrap();
    sys
}

#[test]
fn connections_are_propagated_in_feedthrough_order() {
    let (_d, fmu) = gain();
    let mut sys = chain(&fmu);
    assert_eq!(sys.propagation_order().unwrap(), vec!["a.x -> b.u", "b.y -> c.u"]);
    for r in ["a.x", "b.y", "c.u", "c.x", "c.count"] {
        sys.record(r).unwrap();
    }
    let rec = sys.run(cfg(1.0, 0.1)).unwrap();
    assert_eq!(rec.rows(), 11);
    assert_eq!(rec.names, vec!["a.x", "b.y", "c.u", "c.x", "c.count"]);
    for i in 0..rec.rows() {
        let r = rec.row(i);
        let t = i as f64 * 0.1;
        assert!((r[0] - t).abs() < 1e-12);
        assert!((r[1] - t).abs() < 1e-12, "a.x = t");
        // Same communication point: b.y reflects a.x of this point, c.u too (no lag).
        assert_eq!(r[2], 2.0 * r[1]);
        assert_eq!(r[3], r[2]);
        assert_eq!(r[5], i as f64, "steps counted");
    }
    // c.x = sum of c.u h over the previous points: 2 h^2 (0 + 1 + ... + 9) = 0.9.
    assert!((rec.row(10)[4] - 0.9).abs() < 1e-12);
}

#[test]
fn algebraic_loops_are_refused() {
    let (_d, fmu) = gain();
    let mut sys = System::new();
    sys.add_unit("a", &fmu).unwrap();
    sys.add_unit("b", &fmu).unwrap();
    sys.connect("a.y", "b.u").unwrap();
    sys.connect("b.y", "a.u").unwrap();
    let e = sys.propagation_order().unwrap_err().to_string();
    assert!(e.starts_with("algebraic loop of direct feedthrough:"), "{e}");
    assert!(e.contains("a.y -> b.u") && e.contains("b.y -> a.u"), "{e}");
    // Through a state (x has no feedthrough) the same loop is fine.
    let mut sys = System::new();
    sys.add_unit("a", &fmu).unwrap();
    sys.add_unit("b", &fmu).unwrap();
    sys.connect("a.x", "b.u").unwrap();
    sys.connect("b.y", "a.u").unwrap();
    assert_eq!(sys.propagation_order().unwrap(), vec!["a.x -> b.u", "b.y -> a.u"]);
}

#[test]
fn bad_connections_and_starts_are_refused_by_name() {
    let (_d, fmu) = gain();
    let mut sys = System::new();
    sys.add_unit("a", &fmu).unwrap();
    sys.add_unit("b", &fmu).unwrap();
    let msg = |r: Result<(), MasterError>| r.unwrap_err().to_string();
    assert_eq!(msg(sys.connect("a.u", "b.u")), "a.u: causality is input, a connection needs output here");
    assert_eq!(msg(sys.connect("a.y", "b.y")), "b.y: causality is output, a connection needs input here");
    assert_eq!(msg(sys.connect("a.count", "b.u")), "a.count -> b.u: cannot connect Integer to Real");
    assert_eq!(msg(sys.connect("z.y", "b.u")), "no unit named \"z\" (units: a, b)");
    assert_eq!(msg(sys.connect("a.yy", "b.u")), "a: no variable named \"yy\" (did you mean \"y\"?)");
    assert_eq!(msg(sys.connect("ay", "b.u")), "\"ay\" is not of the form unit.variable");
    sys.connect("a.y", "b.u").unwrap();
    assert_eq!(msg(sys.connect("a.x", "b.u")), "b.u is set by two connections (from a.y and from a.x)");
    assert_eq!(
        msg(sys.set_start("a.y", Value::Real(1.0))),
        "a.y: cannot set a variable of causality output (only parameters, inputs and variables with initial exact or approx)"
    );
    assert_eq!(msg(sys.set_start("a.mode", Value::Real(1.5))), "a.mode: 1.5 is not a valid Integer value");
    assert_eq!(msg(sys.set_start("a.flag", Value::Integer(1))), "a.flag: 1 is not a valid Boolean value");
    sys.set_start("a.label", Value::String("x".into())).unwrap();
    assert!(matches!(sys.add_unit("a", &fmu), Err(MasterError::DuplicateUnit(_))));
}

#[test]
fn record_every_n_steps_keeps_the_last_point() {
    let (_d, fmu) = gain();
    let mut sys = chain(&fmu);
    sys.record("a.x").unwrap();
    let mut c = cfg(1.0, 0.01);
    c.record_every = 30;
    let rec = sys.run(c).unwrap();
    let t = rec.time();
    assert_eq!(t.len(), 5);
    for (got, want) in t.iter().zip([0.0, 0.3, 0.6, 0.9, 1.0]) {
        assert!((got - want).abs() < 1e-12, "{t:?}");
    }
}

/// A unit's Real columns that do not follow one another are read into a buffer and
/// scattered; the row holds the same values as when they do.
#[test]
fn interleaved_columns_record_the_same_values() {
    let (_d, fmu) = gain();
    let record = |names: &[&str]| {
        let mut sys = chain(&fmu);
        for r in names {
            sys.record(r).unwrap();
        }
        sys.run(cfg(1.0, 0.1)).unwrap()
    };
    let grouped = record(&["a.x", "a.u", "c.count", "b.y", "b.u"]);
    let interleaved = record(&["a.x", "b.y", "c.count", "a.u", "b.u"]);
    assert_eq!(grouped.rows(), 11);
    for name in ["time", "a.x", "a.u", "b.y", "b.u", "c.count"] {
        assert_eq!(grouped.column(name), interleaved.column(name), "{name}");
    }
    assert_eq!(interleaved.column("c.count").unwrap()[10], 10.0);
    assert!(interleaved.column("b.y").unwrap()[10] > 1.9);
}

/// Every recorded value is the one after the exchange of its point, whichever way the master
/// reads it. `a` is read (its state `x`) before its input is set (from `c.x`), so `a.u` and
/// `a.y` (feedthrough of `u`) must be recorded after that set; `c` is read last and never set,
/// so its recorded Reals are read together with its connected output. Columns in three
/// orders (read straight into the row after the time or after another unit's, or scattered),
/// and both propagations.
#[test]
fn recorded_values_are_those_after_the_exchange() {
    let (_d, fmu) = gain();
    for propagation in [Propagation::Sequential, Propagation::Jacobi] {
        let orders = [
            ["c.x", "c.y", "a.x", "a.u", "a.y", "b.u"],
            ["a.x", "a.u", "a.y", "b.u", "c.x", "c.y"],
            ["c.y", "a.u", "b.u", "c.x", "a.x", "a.y"],
        ];
        for names in orders {
            let mut sys = System::new();
            for unit in ["a", "b", "c"] {
                sys.add_unit(unit, &fmu).unwrap();
            }
            sys.connect("a.x", "b.u").unwrap();
            sys.connect("c.x", "a.u").unwrap();
            sys.set_start("c.u", Value::Real(3.0)).unwrap();
            sys.set_propagation(propagation);
            assert_eq!(sys.propagation_order().unwrap(), vec!["a.x -> b.u", "c.x -> a.u"]);
            for r in names {
                sys.record(r).unwrap();
            }
            let rec = sys.run(cfg(1.0, 0.1)).unwrap();
            let col = |name: &str| rec.column(name).unwrap();
            let (ax, au, ay, bu, cx, cy) = (col("a.x"), col("a.u"), col("a.y"), col("b.u"), col("c.x"), col("c.y"));
            assert_eq!(rec.rows(), 11);
            let time = rec.time();
            for i in 0..rec.rows() {
                let t = i as f64 * 0.1;
                assert!((time[i] - t).abs() < 1e-12, "{propagation:?} {names:?} row {i}: time {}", time[i]);
                assert!((cx[i] - 3.0 * t).abs() < 1e-12, "{propagation:?} {names:?} row {i}: c.x = 3 t");
                assert_eq!(cy[i], 6.0, "c.y = k c.u");
                // Jacobi reads every output before it sets any input: the same values here,
                // since no connected output has feedthrough.
                assert_eq!((au[i], ay[i]), (cx[i], 2.0 * cx[i]), "{propagation:?} {names:?} row {i}: a after its input was set");
                assert_eq!(bu[i], ax[i], "{propagation:?} {names:?} row {i}");
            }
            assert!(ax[10] > 1.2, "a.x integrates c.x: {}", ax[10]);
        }
    }
}

#[test]
fn variable_steps_reach_the_stop_time() {
    let (_d, fmu) = gain();
    for plan in [StepPlan::Jitter { h: 0.01, rel: 0.5, seed: 7 }, StepPlan::Schedule(vec![(0.0, 0.01), (0.5, 0.05)]), StepPlan::Fixed(0.3)]
    {
        let mut sys = chain(&fmu);
        sys.record("a.x").unwrap();
        sys.record("b.y").unwrap();
        let rec = sys.run(RunConfig { stop: 1.0, step: plan.clone(), ..Default::default() }).unwrap();
        let last = rec.row(rec.rows() - 1);
        assert_eq!(last[0], 1.0, "{plan:?}");
        assert!((last[1] - 1.0).abs() < 1e-12, "{plan:?}: a.x = t");
        let t = rec.time();
        assert!(t.windows(2).all(|w| w[1] > w[0]));
        if let StepPlan::Jitter { .. } = plan {
            let h: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
            let (lo, hi) = h[..h.len() - 1].iter().fold((f64::MAX, 0.0f64), |(a, b), x| (a.min(*x), b.max(*x)));
            assert!(lo >= 0.005 - 1e-12 && hi <= 0.015 + 1e-12 && hi - lo > 0.005, "{lo} {hi}");
        }
        if let StepPlan::Fixed(_) = plan {
            assert_eq!(t, vec![0.0, 0.3, 0.6, 0.8999999999999999, 1.0]);
        }
    }
}

#[test]
fn an_error_names_the_fmu_time_and_status_and_keeps_what_was_recorded() {
    let (_d, fmu) = gain();
    let mut sys = chain(&fmu);
    sys.set_start("b.mode", Value::Integer(1)).unwrap();
    sys.record("a.x").unwrap();
    let err = sys.run(cfg(1.0, 0.1)).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("b: fmi2DoStep returned fmi2Error at t = 0.5"), "{text}");
    assert!(text.contains("mode 1: failing at t = 0.5"), "{text}");
    assert!(text.contains("6 rows were recorded before the failure"), "{text}");
    match err {
        MasterError::Failed { partial, .. } => {
            assert_eq!(partial.rows(), 6);
            assert!((partial.row(5)[0] - 0.5).abs() < 1e-12);
        }
        e => panic!("unexpected {e}"),
    }
}

#[test]
fn a_discarded_step_is_reported_with_the_last_successful_time() {
    let (_d, fmu) = gain();
    let mut sys = chain(&fmu);
    sys.set_start("a.mode", Value::Integer(2)).unwrap();
    sys.record("a.x").unwrap();
    let err = sys.run(cfg(1.0, 0.1)).unwrap_err();
    let text = err.to_string();
    assert!(text.starts_with("a: fmi2DoStep discarded the step from t = 0.5 by 0.1"), "{text}");
    assert!(text.contains("last successful time 0.5"), "{text}");
}

/// A co-simulation unit that asks to end the simulation (gain mode 11 from t = 0.5: FMI 2.0
/// `fmi2Discard` with `fmi2Terminated` true, FMI 3.0 `terminateSimulation` on an OK step)
/// ends the run there, as fmpy does: no error, the other units take the step too, and the
/// point stepped to (0.6) is the last row. Without the request (mode 2, a plain discard) the
/// same step is an error.
#[test]
fn a_unit_that_asks_to_terminate_ends_the_run_at_that_point() {
    let dir = tempfile::tempdir().unwrap();
    for fmi3 in [false, true] {
        let path = dir.path().join(format!("Gain{}.fmu", if fmi3 { 3 } else { 2 }));
        if fmi3 {
            gain_fmu3(&path)
        } else {
            gain_fmu(&path)
        };
        let fmu = Fmu::load(&path).unwrap();
        let mut sys = chain(&fmu);
        sys.set_start("a.mode", Value::Integer(11)).unwrap();
        sys.record("a.x").unwrap();
        sys.record("c.count").unwrap();
        let rec = sys.run(cfg(1.0, 0.1)).unwrap_or_else(|e| panic!("fmi3 {fmi3}: {e}"));
        assert_eq!(rec.rows(), 7, "fmi3 {fmi3}");
        let last = rec.row(6);
        assert!((last[0] - 0.6).abs() < 1e-12 && (last[1] - 0.6).abs() < 1e-12, "fmi3 {fmi3}: {last:?}");
        assert_eq!(last[2], 6.0, "fmi3 {fmi3}: c took the step too");
    }
    let (_d, fmu) = gain();
    let mut sys = chain(&fmu);
    sys.set_start("a.mode", Value::Integer(2)).unwrap();
    assert!(matches!(sys.run(cfg(1.0, 0.1)), Err(MasterError::Discarded { .. })));
}

#[test]
fn a_hanging_step_is_reported_by_the_watchdog() {
    let (_d, fmu) = gain();
    let mut sys = chain(&fmu);
    sys.set_start("c.mode", Value::Integer(3)).unwrap();
    let seen: Arc<Mutex<Vec<HangReport>>> = Arc::default();
    let s = seen.clone();
    let mut c = cfg(0.7, 0.1);
    c.step_time_limit = Some(Duration::from_millis(400));
    c.on_hang = Some(Arc::new(move |r: &HangReport| s.lock().unwrap().push(r.clone())));
    let t0 = std::time::Instant::now();
    sys.run(c).unwrap();
    assert!(t0.elapsed() >= Duration::from_secs(3), "the step really slept");
    let reports = seen.lock().unwrap();
    assert_eq!(reports.len(), 1);
    assert_eq!(reports[0].unit, "c");
    assert!((reports[0].time - 0.5).abs() < 1e-12, "{:?}", reports[0]);
}

#[test]
fn recording_is_written_as_round_trip_csv() {
    let (_d, fmu) = gain();
    let mut sys = chain(&fmu);
    sys.record("a.x").unwrap();
    sys.record("a.flag").unwrap();
    let rec = sys.run(cfg(0.3, 0.1)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.csv");
    rec.write_csv(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert_eq!(text, "time,a.x,a.flag\n0.0,0.0,0.0\n0.1,0.1,0.0\n0.2,0.2,0.0\n0.3,0.3,0.0\n", "the last point is the stop time itself");
    assert_eq!(tree(dir.path()), vec!["r.csv"], "no temporary file left behind");
}
