//! The fmi crate (rust-fmi, an FMI 2.0 importer this project did not write) loads
//! dist/ServoPlant.fmu and dist/ServoIdentifier.fmu and runs the identification experiment
//! (harness/experiments/identify.toml, 60 s at 1 ms) with the harness's calling sequence
//! (master/src/system.rs, module notes): the trajectories must be bit-identical to the
//! harness's, for each connection propagation of the master.
//!
//! The FMUs are built from the current source and packaged once per run into the target
//! directory (what `servo-harness package` does), so the check never runs a stale build;
//! `SERVO_FMU_DIR` points at other copies of the two FMUs instead.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use cosim_master::experiment::{Experiment, FmuCache};
use cosim_master::{Propagation, Recording, StepPlan};
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, Instance};
use fmi::traits::FmiImport;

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

fn fmu(name: &str) -> PathBuf {
    let p = fmu_dir().join(format!("{name}.fmu"));
    assert!(p.is_file(), "{} is missing (SERVO_FMU_DIR names a folder without it)", p.display());
    p
}

/// The identification experiment with the FMUs of `fmu_dir()`.
fn experiment(stop: f64) -> Experiment {
    let file = root().join("harness/experiments/identify.toml");
    let mut exp = Experiment::from_file(&file).unwrap();
    exp.set_fmu_path("plant", fmu("ServoPlant")).unwrap();
    exp.set_fmu_path("ident", fmu("ServoIdentifier")).unwrap();
    exp.stop = stop;
    exp
}

fn harness_run(exp: &Experiment, propagation: Propagation) -> Recording {
    let mut cache = FmuCache::new();
    let fmus = exp.load_fmus(&mut cache).unwrap();
    let mut sys = exp.build(&fmus).unwrap();
    sys.set_propagation(propagation);
    sys.run(exp.run_config()).unwrap()
}

/// One FMU loaded by the fmi crate, its value references by name.
struct Unit {
    _import: Fmi2Import,
    inst: Instance<fmi::CS>,
    vr: HashMap<String, u32>,
    types: HashMap<String, &'static str>,
}

impl Unit {
    fn load(name: &str, path: &Path) -> Unit {
        let import: Fmi2Import = fmi::import::from_path(path).unwrap_or_else(|e| panic!("fmi crate cannot import {}: {e}", path.display()));
        let md = import.model_description();
        let mut vr = HashMap::new();
        let mut types = HashMap::new();
        for v in md.get_model_variables() {
            vr.insert(v.name.clone(), v.value_reference);
            use fmi::schema::fmi2::ScalarVariableElement as E;
            let t = match v.elem {
                E::Real(_) => "Real",
                E::Integer(_) => "Integer",
                E::Boolean(_) => "Boolean",
                _ => "other",
            };
            types.insert(v.name.clone(), t);
        }
        let inst = import.instantiate_cs(name, false, false).unwrap_or_else(|e| panic!("instantiate {name}: {e}"));
        Unit { _import: import, inst, vr, types }
    }

    fn vr(&self, name: &str) -> u32 {
        *self.vr.get(name).unwrap_or_else(|| panic!("no variable {name}"))
    }

    fn get(&mut self, name: &str) -> f64 {
        let vr = [self.vr(name)];
        match self.types[name] {
            "Real" => {
                let mut v = [0.0];
                self.inst.get_real(&vr, &mut v).unwrap();
                v[0]
            }
            "Integer" => {
                let mut v = [0];
                self.inst.get_integer(&vr, &mut v).unwrap();
                v[0] as f64
            }
            "Boolean" => {
                let mut v = [0];
                self.inst.get_boolean(&vr, &mut v).unwrap();
                if v[0] != 0 { 1.0 } else { 0.0 }
            }
            t => panic!("{name}: {t} not recorded"),
        }
    }

    fn set(&mut self, name: &str, value: &toml::Value) {
        let vr = [self.vr(name)];
        match (self.types[name], value) {
            ("Real", toml::Value::Float(x)) => self.inst.set_real(&vr, &[*x]).map(|_| ()),
            ("Real", toml::Value::Integer(i)) => self.inst.set_real(&vr, &[*i as f64]).map(|_| ()),
            ("Integer", toml::Value::Integer(i)) => self.inst.set_integer(&vr, &[*i as i32]).map(|_| ()),
            ("Boolean", toml::Value::Boolean(b)) => self.inst.set_boolean(&vr, &[*b as i32]).map(|_| ()),
            (t, v) => panic!("{name}: cannot set {v} on a {t}"),
        }
        .unwrap_or_else(|e| panic!("set {name}: {e}"));
    }
}

/// The harness's calling sequence and time grid, through the fmi crate.
fn fmi_crate_run(exp: &Experiment, propagation: Propagation) -> Recording {
    let mut units: Vec<(String, Unit)> = exp.fmus.iter().map(|f| (f.name.clone(), Unit::load(&f.name, &f.path))).collect();
    let names: Vec<String> = units.iter().map(|(n, _)| n.clone()).collect();
    let index = |name: &str| names.iter().position(|n| n == name).unwrap();
    let port = |p: &str| {
        let (u, v) = p.split_once('.').unwrap();
        (u.to_string(), v.to_string())
    };
    let links: Vec<((usize, String), (usize, String))> = exp
        .connections
        .iter()
        .map(|(a, b, _)| {
            let (ua, va) = port(a);
            let (ub, vb) = port(b);
            ((index(&ua), va), (index(&ub), vb))
        })
        .collect();
    // identify.toml lists its connections in dependency order (x -> ident.x before ident.u ->
    // plant.u), which is the order the harness propagates them in.
    let probes: Vec<(usize, String)> = exp.record.iter().map(|(r, _)| port(r)).map(|(u, v)| (index(&u), v)).collect();
    let StepPlan::Fixed(h) = exp.step else { panic!("fixed step expected") };

    for (_, u) in &mut units {
        u.inst.setup_experiment(exp.tolerance, exp.start, Some(exp.stop)).unwrap();
    }
    for f in &exp.fmus {
        let i = index(&f.name);
        for (var, value, _) in &f.starts {
            units[i].1.set(var, value);
        }
    }
    for (_, u) in &mut units {
        u.inst.enter_initialization_mode().unwrap();
    }
    for (_, u) in &mut units {
        u.inst.exit_initialization_mode().unwrap();
    }

    let mut rec = Recording { names: exp.record.iter().map(|r| r.0.clone()).collect(), data: Vec::new() };
    let (start, stop) = (exp.start, exp.stop);
    let mut t = start;
    let mut k: u64 = 0;
    loop {
        let jacobi = match (propagation, k) {
            (Propagation::Sequential, _) | (Propagation::Jacobi, 0) => Some(false),
            (Propagation::JacobiStartValues, 0) => None,
            _ => Some(true),
        };
        match jacobi {
            Some(false) => {
                for ((fu, fv), (tu, tv)) in &links {
                    let v = units[*fu].1.get(fv);
                    units[*tu].1.set(tv, &toml::Value::Float(v));
                }
            }
            Some(true) => {
                let held: Vec<f64> = links.iter().map(|((fu, fv), _)| units[*fu].1.get(fv)).collect();
                for ((_, (tu, tv)), v) in links.iter().zip(held) {
                    units[*tu].1.set(tv, &toml::Value::Float(v));
                }
            }
            None => {}
        }
        rec.data.push(t);
        for (u, v) in &probes {
            let x = units[*u].1.get(v);
            rec.data.push(x);
        }
        if t >= stop {
            break;
        }
        // t_k = start + k h from k, the last point clamped to the stop time.
        let next = start + (k + 1) as f64 * h;
        let next = if next >= stop || stop - next < 1e-9 * (next - t).abs().max(f64::MIN_POSITIVE) { stop } else { next };
        for (_, u) in &mut units {
            u.inst.do_step(t, next - t, true).unwrap();
        }
        t = next;
        k += 1;
    }
    for (_, u) in &mut units {
        u.inst.terminate().unwrap();
    }
    rec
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

fn check(propagation: Propagation) {
    let exp = experiment(60.0);
    let ours = harness_run(&exp, propagation);
    let theirs = fmi_crate_run(&exp, propagation);
    assert_eq!(ours.rows(), 60_001);
    let (identical, worst) = compare(&ours, &theirs);
    let differing: Vec<_> = worst.iter().filter(|w| w.1 != 0.0).collect();
    assert!(identical, "{propagation:?}: the fmi crate's run differs from the harness's: {differing:?}");
    println!("{propagation:?}: {} rows x {} columns bit-identical", ours.rows(), ours.width());
}

#[test]
fn sequential_propagation_is_bit_identical() {
    check(Propagation::Sequential);
}

#[test]
fn jacobi_propagation_is_bit_identical() {
    check(Propagation::Jacobi);
}

#[test]
fn jacobi_from_start_values_is_bit_identical() {
    check(Propagation::JacobiStartValues);
}

/// Control: the comparison sees a change of the calling sequence (here, the one-step delay
/// of Jacobi propagation, over 10 s, with the identifier's `u_delay = 0`: its default of 1
/// makes the two orders run the same loop).
#[test]
fn the_comparison_sees_a_different_calling_sequence() {
    let mut exp = experiment(10.0);
    let ident = exp.fmus.iter_mut().find(|f| f.name == "ident").unwrap();
    ident.starts.push(("u_delay".into(), toml::Value::Integer(0), None));
    let a = harness_run(&exp, Propagation::Sequential);
    let b = fmi_crate_run(&exp, Propagation::Jacobi);
    let (identical, worst) = compare(&a, &b);
    assert!(!identical);
    let x = worst.iter().find(|w| w.0 == "plant.x_true").unwrap().1;
    assert!(x > 1e-6, "sequential and Jacobi runs differ by only {x} rad");
}
