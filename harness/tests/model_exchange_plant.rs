//! ServoPlant taken as Model Exchange under the co-simulation identifier
//! (`harness/experiments/identify_me.toml`): the master integrates the plant's states between
//! the communication points, the encoder reads at the plant's time events, and the identifier
//! identifies the servo within 0.3 % of the truth, FMI 2.0 and 3.0, with the error-controlled
//! and the fixed-step RK4 integrator. The trajectory stays within 1e-9 rad of the co-simulation
//! plant's (the same model code stepped by its own RK4 at 1 ms) and the encoder reads the same
//! counts at every point, so the estimates are those of `identify.toml` to the last bit. Control: explicit Euler at 1 ms, an integrator these bounds catch.

mod common;

use std::path::{Path, PathBuf};

use cosim_master::Recording;
use cosim_master::Solver;
use cosim_master::experiment::{Experiment, FmuCache};

const TRUTH: [(&str, f64); 3] = [("gamma1", 26.0), ("gamma2", 10.0), ("b", 3.0)];
/// The bound on every estimate, relative to the truth.
const ESTIMATE_BOUND: f64 = 3e-3;
/// The true angle against the co-simulation plant's, in rad.
const TRAJECTORY_BOUND: f64 = 1e-9;

fn experiment_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments").join(format!("{name}.toml"))
}

/// An experiment with its FMUs taken from the freshly packaged `dist`; `plant` replaces the
/// plant's archive (a path inside `dist`).
fn experiment(name: &str, plant: &str) -> Experiment {
    let mut exp = Experiment::from_file(&experiment_file(name)).unwrap();
    exp.set_fmu_path("plant", common::servo_fmus().join(plant)).unwrap();
    exp.set_fmu_path("ident", common::servo_fmus().join("ServoIdentifier.fmu")).unwrap();
    exp
}

fn column(rec: &Recording, name: &str) -> Vec<f64> {
    rec.column(name).unwrap_or_else(|| panic!("{name} was not recorded"))
}

/// The worst relative error of the six final estimates, and which one.
fn worst_estimate(rec: &Recording) -> (String, f64) {
    let mut worst = (String::new(), 0.0);
    for (p, truth) in TRUTH {
        for m in ["hat", "ls"] {
            let name = format!("ident.{p}_{m}");
            let value = *column(rec, &name).last().unwrap();
            // A NaN estimate counts as the worst.
            let error = (value / truth - 1.0).abs();
            if error.is_nan() || error > worst.1 {
                worst = (format!("{name} = {value}"), error);
            }
        }
    }
    worst
}

/// The worst |x_true| difference and the share of points where the encoder reads differently.
fn against(rec: &Recording, reference: &Recording) -> (f64, f64) {
    assert_eq!(rec.rows(), reference.rows());
    let (a, b) = (column(rec, "plant.x_true"), column(reference, "plant.x_true"));
    let worst = a.iter().zip(&b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
    let (a, b) = (column(rec, "plant.x"), column(reference, "plant.x"));
    let differ = a.iter().zip(&b).filter(|(p, q)| p != q).count() as f64 / a.len() as f64;
    (worst, differ)
}

#[test]
fn the_model_exchange_plant_under_the_identifier_identifies_the_servo() {
    let cs = experiment("identify", "ServoPlant.fmu").run(&mut FmuCache::new()).unwrap();
    let runs: [(&str, &str, Option<Solver>); 3] = [
        ("FMI 2.0, dopri5 (identify_me.toml)", "ServoPlant.fmu", None),
        ("FMI 3.0, dopri5", "fmi3/ServoPlant.fmu", None),
        ("FMI 2.0, rk4 at 1 ms", "ServoPlant.fmu", Some(Solver::Rk4 { step: None })),
    ];
    for (what, plant, solver) in runs {
        let mut exp = experiment("identify_me", plant);
        if let Some(s) = solver {
            exp.solver = s;
        }
        let rec = exp.run(&mut FmuCache::new()).unwrap();
        let (name, error) = worst_estimate(&rec);
        assert!(error < ESTIMATE_BOUND, "{what}: {name} is {:.3} % off", 100.0 * error);
        let (worst, differ) = against(&rec, &cs);
        assert!(worst < TRAJECTORY_BOUND && differ == 0.0, "{what}: x_true {worst:e} rad from the CS plant's, encoder differs at {differ}");
        // The identifier sees only the encoder's readings: with the same readings, it computes
        // what it computes beside the co-simulation plant, to the last bit.
        for (p, _) in TRUTH {
            for name in [format!("ident.{p}_hat"), format!("ident.{p}_ls")] {
                let bits = |r: &Recording| column(r, &name).iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert!(bits(&rec) == bits(&cs), "{what}: {name} differs from the co-simulation run's");
            }
        }
    }
    // Control: explicit Euler at the communication step is 7e-4 rad off and moves the proposed
    // gamma1 by 1.6 %: the bounds above are not met by any integrator at all.
    let mut euler = experiment("identify_me", "ServoPlant.fmu");
    euler.solver = Solver::Euler { step: None };
    let rec = euler.run(&mut FmuCache::new()).unwrap();
    let (worst, differ) = against(&rec, &cs);
    assert!(worst > 1e5 * TRAJECTORY_BOUND && differ > 0.01, "{worst:e}, {differ}");
    assert!(worst_estimate(&rec).1 > ESTIMATE_BOUND, "{:?}", worst_estimate(&rec));
}

/// identify_me.toml is identify.toml but for its name, the plant's interface, the solver and
/// the tolerance.
#[test]
fn the_model_exchange_experiment_is_identify_but_for_the_interface() {
    let base = Experiment::from_file(&experiment_file("identify")).unwrap();
    let me = Experiment::from_file(&experiment_file("identify_me")).unwrap();
    assert_eq!((me.start, me.stop, me.record_every), (base.start, base.stop, base.record_every));
    assert_eq!(format!("{:?}", me.step), format!("{:?}", base.step));
    assert_eq!((me.solver, me.tolerance), (Solver::Dopri5, Some(1e-8)));
    let pairs = |e: &Experiment| e.connections.iter().map(|c| (c.0.clone(), c.1.clone())).collect::<Vec<_>>();
    assert_eq!(pairs(&me), pairs(&base));
    let recorded = |e: &Experiment| e.record.iter().map(|r| r.0.clone()).collect::<Vec<_>>();
    assert_eq!(recorded(&me), recorded(&base));
    for (a, b) in me.fmus.iter().zip(&base.fmus) {
        let starts = |f: &cosim_master::experiment::FmuEntry| f.starts.iter().map(|s| format!("{} = {}", s.0, s.1)).collect::<Vec<_>>();
        assert_eq!((&a.name, &a.path, starts(a)), (&b.name, &b.path, starts(b)));
        let expected = if a.name == "plant" { Some(fmi_importer::Interface::ModelExchange) } else { None };
        assert_eq!(a.interface, expected, "{}", a.name);
    }
}
