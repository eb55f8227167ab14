//! The fmi crate (rust-fmi, an FMI 2.0 and FMI 3.0 importer this project did not write)
//! loads ServoPlant.fmu and ServoIdentifier.fmu and runs the identification experiment
//! (harness/experiments/identify.toml, 60 s at 1 ms) with the harness's calling sequence
//! (master/src/system.rs, module notes): the trajectories must be bit-identical to the
//! harness's, for each connection propagation of the master. The same loop runs the FMI 2.0
//! archives (`fmi2.rs` beside this file) and the FMI 3.0 ones of `fmi3/` (`fmi3.rs`); both are compared with
//! the harness's run of the FMI 2.0 archives, so the FMI 3.0 check is also "the FMI 3.0 and
//! FMI 2.0 versions of the experiment give the same trajectories".
//!
//! The FMUs are built from the current source and packaged once per run into the target
//! directory (what `servo-harness package` does), so the check never runs a stale build;
//! `SERVO_FMU_DIR` points at other copies of the two FMUs (and their `fmi3/` versions) instead.

mod fmi2;
mod fmi3;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use cosim_master::experiment::{Experiment, FmuCache};
use cosim_master::{Propagation, Recording, StepPlan};

use fmi::traits::FmiImport;
use fmi2::Unit2;
use fmi3::Unit3;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

fn fmu_dir() -> PathBuf {
    static FRESH: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    match std::env::var_os("SERVO_FMU_DIR") {
        Some(d) => PathBuf::from(d),
        None => FRESH
            .get_or_init(|| {
                let dist = harness::package::release_dir(&root()).join("test-fmus").join("rust-fmi");
                harness::package::package(&dist, true, true).unwrap_or_else(|e| panic!("building and packaging the FMUs failed: {e}"));
                dist
            })
            .clone(),
    }
}

/// Which of the two archives of each FMU a run loads.
#[derive(Clone, Copy, Debug)]
enum Version {
    Fmi2,
    Fmi3,
}

fn fmu(name: &str, version: Version) -> PathBuf {
    let folder = match version {
        Version::Fmi2 => fmu_dir(),
        Version::Fmi3 => fmu_dir().join("fmi3"),
    };
    let p = folder.join(format!("{name}.fmu"));
    assert!(p.is_file(), "{} is missing (SERVO_FMU_DIR names a folder without it)", p.display());
    p
}

/// The identification experiment with the FMUs of `fmu_dir()`, in one FMI version.
fn experiment(stop: f64, version: Version) -> Experiment {
    let file = root().join("harness/experiments/identify.toml");
    let mut exp = Experiment::from_file(&file).unwrap();
    exp.set_fmu_path("plant", fmu("ServoPlant", version)).unwrap();
    exp.set_fmu_path("ident", fmu("ServoIdentifier", version)).unwrap();
    exp.stop = stop;
    exp
}

/// The harness's run, always of the FMI 2.0 archives (the harness's importer reads FMI 2.0).
fn harness_run(exp: &Experiment, propagation: Propagation) -> Recording {
    let exp = retarget(exp, Version::Fmi2);
    let mut cache = FmuCache::new();
    let fmus = exp.load_fmus(&mut cache).unwrap();
    let mut sys = exp.build(&fmus).unwrap();
    sys.set_propagation(propagation);
    sys.run(exp.run_config()).unwrap()
}

/// `exp` with its two FMUs replaced by their archives of `version`.
fn retarget(exp: &Experiment, version: Version) -> Experiment {
    let mut exp = exp.clone();
    for (unit, name) in [("plant", "ServoPlant"), ("ident", "ServoIdentifier")] {
        exp.set_fmu_path(unit, fmu(name, version)).unwrap();
    }
    exp
}

/// How a variable is read and written: FMI 2.0 Real/Integer/Boolean, FMI 3.0 Float64/Int32/Boolean.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    Float,
    Int,
    Bool,
}

/// A value on its way into or out of an FMU.
#[derive(Clone, Copy, Debug)]
pub enum Scalar {
    Float(f64),
    Int(i32),
    Bool(bool),
}

#[derive(Clone, Copy, Debug)]
pub struct Variable {
    pub vr: u32,
    pub kind: Kind,
}

/// An FMU's scalar variables by name.
#[derive(Default)]
pub struct Variables(HashMap<String, Variable>);

impl Variables {
    pub fn insert(&mut self, name: &str, vr: u32, kind: Kind) {
        self.0.insert(name.to_string(), Variable { vr, kind });
    }

    fn get(&self, name: &str) -> Variable {
        *self.0.get(name).unwrap_or_else(|| panic!("no variable {name}"))
    }
}

/// One FMU instance, loaded by the fmi crate through one FMI version, as the loop drives it.
pub trait Slave {
    fn variables(&self) -> &Variables;
    fn read(&mut self, var: Variable) -> Scalar;
    fn write(&mut self, var: Variable, value: Scalar);
    /// FMI 2.0: fmi2SetupExperiment; FMI 3.0: kept for fmi3EnterInitializationMode.
    fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: f64);
    fn enter_initialization_mode(&mut self);
    fn exit_initialization_mode(&mut self);
    fn do_step(&mut self, t: f64, h: f64);
    fn terminate(&mut self);

    /// A variable's value as the recording holds it (Booleans as 0 and 1).
    fn get(&mut self, name: &str) -> f64 {
        match self.read(self.variables().get(name)) {
            Scalar::Float(x) => x,
            Scalar::Int(i) => i as f64,
            Scalar::Bool(b) => f64::from(u8::from(b)),
        }
    }

    /// Sets a start value of an experiment file, or a connected value.
    fn set(&mut self, name: &str, value: &toml::Value) {
        let var = self.variables().get(name);
        let scalar = match (var.kind, value) {
            (Kind::Float, toml::Value::Float(x)) => Scalar::Float(*x),
            (Kind::Float, toml::Value::Integer(i)) => Scalar::Float(*i as f64),
            (Kind::Int, toml::Value::Integer(i)) => Scalar::Int(*i as i32),
            (Kind::Bool, toml::Value::Boolean(b)) => Scalar::Bool(*b),
            (k, v) => panic!("{name}: cannot set {v} on a {k:?}"),
        };
        self.write(var, scalar);
    }
}

/// A connection `from -> to` as (unit index, variable) pairs.
type Link = ((usize, String), (usize, String));

/// The experiment's units, connections and probes, resolved to unit indices.
struct Wiring {
    links: Vec<Link>,
    probes: Vec<(usize, String)>,
}

impl Wiring {
    fn of(exp: &Experiment) -> Wiring {
        let index = |unit: &str| exp.fmus.iter().position(|f| f.name == unit).unwrap_or_else(|| panic!("no unit {unit}"));
        let port = |p: &str| {
            let (u, v) = p.split_once('.').unwrap();
            (index(u), v.to_string())
        };
        // identify.toml lists its connections in dependency order (x -> ident.x before
        // ident.u -> plant.u), which is the order the harness propagates them in.
        let links = exp.connections.iter().map(|(a, b, _)| (port(a), port(b))).collect();
        // One column per entry, as the harness gives a scalar: this loop does not expand
        // `unit.*` or an FMI 3.0 array into its elements.
        assert!(exp.record.iter().all(|(r, _)| !r.ends_with(".*")), "{}: a unit.* entry in record", exp.file.display());
        let probes = exp.record.iter().map(|(r, _)| port(r)).collect();
        Wiring { links, probes }
    }

    /// The connections at step `k` as the master's propagation passes them.
    fn propagate<S: Slave>(&self, units: &mut [S], propagation: Propagation, k: u64) {
        let jacobi = match (propagation, k) {
            (Propagation::Sequential, _) | (Propagation::Jacobi, 0) => false,
            (Propagation::JacobiStartValues, 0) => return,
            _ => true,
        };
        if jacobi {
            let held: Vec<f64> = self.links.iter().map(|((fu, fv), _)| units[*fu].get(fv)).collect();
            for ((_, (tu, tv)), v) in self.links.iter().zip(held) {
                units[*tu].set(tv, &toml::Value::Float(v));
            }
        } else {
            for ((fu, fv), (tu, tv)) in &self.links {
                let v = units[*fu].get(fv);
                units[*tu].set(tv, &toml::Value::Float(v));
            }
        }
    }
}

/// Setup, start values and initialization, each phase for all units in the harness's order.
fn initialize<S: Slave>(exp: &Experiment, units: &mut [S]) {
    for u in units.iter_mut() {
        u.setup_experiment(exp.tolerance, exp.start, exp.stop);
    }
    for (f, u) in exp.fmus.iter().zip(units.iter_mut()) {
        for (var, value, _) in &f.starts {
            u.set(var, value);
        }
    }
    for u in units.iter_mut() {
        u.enter_initialization_mode();
    }
    for u in units.iter_mut() {
        u.exit_initialization_mode();
    }
}

/// The harness's calling sequence and time grid, through the fmi crate; the units are
/// returned terminated, for what a check reads after the run.
fn fmi_crate_run<S: Slave>(exp: &Experiment, propagation: Propagation, load: fn(&str, &Path) -> S) -> (Recording, Vec<S>) {
    let mut units: Vec<S> = exp.fmus.iter().map(|f| load(&f.name, &f.path)).collect();
    let wiring = Wiring::of(exp);
    let StepPlan::Fixed(h) = exp.step else { panic!("fixed step expected") };
    initialize(exp, &mut units);

    let mut rec = Recording { names: exp.record.iter().map(|r| r.0.clone()).collect(), data: Vec::new() };
    let (start, stop) = (exp.start, exp.stop);
    let mut t = start;
    let mut k: u64 = 0;
    loop {
        wiring.propagate(&mut units, propagation, k);
        rec.data.push(t);
        for (u, v) in &wiring.probes {
            let x = units[*u].get(v);
            rec.data.push(x);
        }
        if t >= stop {
            break;
        }
        // t_k = start + k h from k, the last point clamped to the stop time.
        let next = start + (k + 1) as f64 * h;
        let next = if next >= stop || stop - next < 1e-9 * (next - t).abs().max(f64::MIN_POSITIVE) { stop } else { next };
        for u in &mut units {
            u.do_step(t, next - t);
        }
        t = next;
        k += 1;
    }
    for u in &mut units {
        u.terminate();
    }
    (rec, units)
}

/// Largest difference per column, and whether every value is bit-identical.
fn compare(a: &Recording, b: &Recording) -> (bool, Vec<(String, f64)>) {
    assert_eq!(a.names, b.names);
    assert_eq!(a.rows(), b.rows(), "row counts differ");
    let mut identical = true;
    let mut worst = Vec::new();
    for (i, name) in std::iter::once("time".to_string()).chain(a.names.iter().cloned()).enumerate() {
        let mut m = 0.0f64;
        for r in 0..a.rows() {
            let (x, y) = (a.row(r)[i], b.row(r)[i]);
            if x.to_bits() != y.to_bits() {
                identical = false;
                m = m.max((x - y).abs());
            }
        }
        worst.push((name, m));
    }
    (identical, worst)
}

/// The fmi crate's run of `version` against the harness's, bit for bit; the fmi crate's run.
fn check<S: Slave>(propagation: Propagation, version: Version, load: fn(&str, &Path) -> S) -> (Recording, Vec<S>) {
    let exp = experiment(60.0, version);
    let ours = harness_run(&exp, propagation);
    let (theirs, units) = fmi_crate_run(&exp, propagation, load);
    assert_eq!(ours.rows(), 60_001);
    let (identical, worst) = compare(&ours, &theirs);
    let differing: Vec<_> = worst.iter().filter(|w| w.1 != 0.0).collect();
    assert!(identical, "{version:?} {propagation:?}: the fmi crate's run differs from the harness's: {differing:?}");
    println!("{version:?} {propagation:?}: {} rows x {} columns bit-identical", ours.rows(), ours.width());
    (theirs, units)
}

#[test]
fn sequential_propagation_is_bit_identical() {
    check(Propagation::Sequential, Version::Fmi2, Unit2::load);
}

#[test]
fn jacobi_propagation_is_bit_identical() {
    check(Propagation::Jacobi, Version::Fmi2, Unit2::load);
}

#[test]
fn jacobi_from_start_values_is_bit_identical() {
    check(Propagation::JacobiStartValues, Version::Fmi2, Unit2::load);
}

/// The FMI 3.0 archives through the fmi crate's FMI 3.0 import: the harness's FMI 2.0
/// trajectories bit for bit, both estimators within 0.3 % of the plant's parameters at 60 s,
/// and the arrays `theta_hat`, `theta_ls` the scalars they view.
#[test]
fn fmi3_sequential_is_bit_identical_and_identifies_the_plant() {
    let (rec, mut units) = check(Propagation::Sequential, Version::Fmi3, Unit3::load);
    let ident = &mut units[1];
    assert_eq!(ident.version(), "3.0");
    let last = rec.row(rec.rows() - 1);
    let at_end = |name: &str| last[1 + rec.names.iter().position(|n| n == name).unwrap()];
    for (estimator, array) in [("hat", "theta_hat"), ("ls", "theta_ls")] {
        let elements = ident.array(array);
        for (i, (parameter, truth)) in [("gamma1", 26.0), ("gamma2", 10.0), ("b", 3.0)].into_iter().enumerate() {
            let name = format!("{parameter}_{estimator}");
            let estimate = at_end(&format!("ident.{name}"));
            let error = (estimate - truth) / truth;
            println!("fmi3 {name} at 60 s: {estimate:.6} ({:+.3} %)", 100.0 * error);
            assert!(error.abs() < 3e-3, "{name} = {estimate} at 60 s, {:.3} % from {truth}", 100.0 * error);
            assert_eq!(elements[i].to_bits(), estimate.to_bits(), "{array}[{i}] is not {name}");
        }
        assert_eq!(elements[3].to_bits(), ident.get(&format!("d_{estimator}")).to_bits(), "{array}[3] is not d_{estimator}");
    }
}

#[test]
fn fmi3_jacobi_propagation_is_bit_identical() {
    check(Propagation::Jacobi, Version::Fmi3, Unit3::load);
}

#[test]
fn fmi3_jacobi_from_start_values_is_bit_identical() {
    check(Propagation::JacobiStartValues, Version::Fmi3, Unit3::load);
}

/// fmi-schema 0.8.0 refuses our FMI 3.0 descriptions for each entry of
/// `fmi3::FMI_SCHEMA_0_8_GAPS` alone (so a release of the crate that reads one fails this
/// test, and that entry can go), and reads them with all of them, the volt's exponents right.
#[test]
fn each_schema_gap_alone_is_refused() {
    let paths = [fmu("ServoPlant", Version::Fmi3), fmu("ServoIdentifier", Version::Fmi3)];
    for (i, (element, attribute, _)) in fmi3::FMI_SCHEMA_0_8_GAPS.iter().enumerate() {
        let mut others = fmi3::FMI_SCHEMA_0_8_GAPS.to_vec();
        others.remove(i);
        let refusals: Vec<String> = paths.iter().filter_map(|p| fmi3::import_with(p, &others).err()).map(|e| e.to_string()).collect();
        let expected = format!("unknown field \"{attribute}\"");
        assert!(refusals.iter().any(|r| r.contains(&expected)), "{element} {attribute}: no refusal names it: {refusals:?}");
    }
    let import = fmi3::import_with(&paths[0], fmi3::FMI_SCHEMA_0_8_GAPS).unwrap();
    let units = &import.model_description().unit_definitions.as_ref().unwrap().units;
    let volt = units.iter().find(|u| u.name == "V").unwrap().base_unit.as_ref().unwrap();
    assert_eq!((volt.kg, volt.m, volt.s, volt.a, volt.rad), (Some(1), Some(2), Some(-3), Some(-1), None));
}

/// Control: the comparison sees a change of the calling sequence (here, the one-step delay
/// of Jacobi propagation, over 10 s, with the identifier's `u_delay = 0`: its default of 1
/// makes the two orders run the same loop).
#[test]
fn the_comparison_sees_a_different_calling_sequence() {
    let mut exp = experiment(10.0, Version::Fmi3);
    let ident = exp.fmus.iter_mut().find(|f| f.name == "ident").unwrap();
    ident.starts.push(("u_delay".into(), toml::Value::Integer(0), None));
    let a = harness_run(&exp, Propagation::Sequential);
    let (b, _) = fmi_crate_run(&exp, Propagation::Jacobi, Unit3::load);
    let (identical, worst) = compare(&a, &b);
    assert!(!identical);
    let x = worst.iter().find(|w| w.0 == "plant.x_true").unwrap().1;
    assert!(x > 1e-6, "sequential and Jacobi runs differ by only {x} rad");
}
