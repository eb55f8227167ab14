//! `bench`'s Model Exchange figures (`model_exchange` in `bench --json`): ServoPlant.fmu taken
//! as Model Exchange and integrated by the master with each of its integrators, beside the
//! same archive as co-simulation, and fmpy's own Model Exchange simulation of it, measured in
//! the same run:
//!
//! - **plant alone**: from x0 = 1 rad under u = 0.5 V, `x`, `x_true`, `v_true` recorded at every
//!   communication point, timed from instantiation to termination. fmpy does the same in
//!   `simulate_fmu(..., fmi_type="ModelExchange")` with CVODE and with its fixed-step Euler
//!   (`scripts/bench_fmpy_me.py`), one output point per communication step.
//! - **identification**: the bench's harness path (the paper's 60 s run under the identifier,
//!   nothing recorded) with the plant taken each way.
//!
//! The error-controlled paths (dopri5, CVODE) run at the relative tolerance [`TOLERANCE`]; the
//! fixed-step ones take one step per communication step. Repeats are interleaved over the
//! paths; figures are medians, in nanoseconds of wall time per communication point.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::bench_setup::{self as bench, BenchOptions};
use crate::error::CliError;
use crate::stats::median;
use cosim_master::{RunConfig, Solver, StepPlan, System};
use fmi_importer::{Fmu, Interface, LoadOptions, Value};

/// The relative tolerance of dopri5 and CVODE here.
pub const TOLERANCE: f64 = 1e-6;

/// The harness's paths: co-simulation, then the Model Exchange plant with each integrator.
const PATHS: [(&str, Option<Solver>); 4] = [
    ("co-simulation", None),
    ("me euler", Some(Solver::Euler { step: None })),
    ("me rk4", Some(Solver::Rk4 { step: None })),
    ("me dopri5", Some(Solver::Dopri5)),
];

/// One path's figure.
#[derive(Debug, Clone, Serialize)]
pub struct MePath {
    pub path: String,
    /// Median wall time per communication point [ns].
    pub ns_per_point: f64,
    /// This path's figure over the co-simulation plant's of the same kind of run.
    pub over_co_simulation: f64,
    /// The plant's x_true at the end (the paths integrate the same plant).
    pub final_x_true: f64,
    pub samples: Vec<f64>,
}

/// fmpy's Model Exchange simulation of the plant alone.
#[derive(Debug, Clone, Serialize)]
pub struct FmpyMePath {
    /// `cvode` or `euler`.
    pub solver: String,
    pub ns_per_point: f64,
    /// fmpy's figure over the harness's with the matching integrator (dopri5 for CVODE).
    pub over_harness: f64,
    pub final_x_true: f64,
    pub samples: Vec<f64>,
}

/// Everything `model_exchange` in `bench --json` holds.
#[derive(Debug, Clone, Serialize)]
pub struct MeReport {
    pub tolerance: f64,
    pub plant_alone: Vec<MePath>,
    pub identification: Vec<MePath>,
    pub fmpy: Vec<FmpyMePath>,
    /// Why fmpy was not measured.
    pub fmpy_note: Option<String>,
}

/// The samples of one path: per repeat, ns per point; and the final x_true.
#[derive(Default)]
struct PathSamples {
    alone: Vec<f64>,
    identification: Vec<f64>,
    final_alone: f64,
    final_identification: f64,
}

/// Measures every path, the harness's `repeats` times interleaved, then fmpy's.
pub fn measure(opts: &BenchOptions, ident: &Fmu, progress: &mut impl FnMut(&str)) -> Result<MeReport, CliError> {
    let archive = opts.dist.join("ServoPlant.fmu");
    let plants = [Fmu::load(&archive)?, load_as_model_exchange(&archive)?];
    progress("Model Exchange plant");
    let points = bench::time_grid(opts.duration, opts.step).len() as f64;
    let mut samples: Vec<PathSamples> = PATHS.iter().map(|_| PathSamples::default()).collect();
    for _ in 0..opts.repeats.max(1) {
        for ((_, solver), s) in PATHS.iter().zip(&mut samples) {
            let plant = &plants[solver.is_some() as usize];
            let solver = solver.unwrap_or_default();
            let (wall, x) = run_plant_alone(plant, solver, opts)?;
            s.alone.push(wall * 1e9 / points);
            s.final_alone = x;
            let (wall, x) = run_identification(plant, ident, solver, opts)?;
            s.identification.push(wall * 1e9 / points);
            s.final_identification = x;
        }
    }
    let (plant_alone, identification) = figures(&samples);
    let (fmpy, fmpy_note) = measure_fmpy(opts, &plant_alone, progress);
    Ok(MeReport { tolerance: TOLERANCE, plant_alone, identification, fmpy, fmpy_note })
}

fn load_as_model_exchange(archive: &Path) -> Result<Fmu, CliError> {
    Ok(Fmu::load_with(archive, &LoadOptions { interface: Some(Interface::ModelExchange), ..LoadOptions::default() })?)
}

/// The medians of the plant-alone and identification runs, each against co-simulation's.
fn figures(samples: &[PathSamples]) -> (Vec<MePath>, Vec<MePath>) {
    let path = |i: usize, xs: &[f64], x: f64, cs: f64| {
        let ns = median(xs);
        MePath { path: PATHS[i].0.into(), ns_per_point: ns, over_co_simulation: ns / cs, final_x_true: x, samples: xs.to_vec() }
    };
    let (cs_alone, cs_ident) = (median(&samples[0].alone), median(&samples[0].identification));
    let alone = samples.iter().enumerate().map(|(i, s)| path(i, &s.alone, s.final_alone, cs_alone)).collect();
    let ident = samples.iter().enumerate().map(|(i, s)| path(i, &s.identification, s.final_identification, cs_ident)).collect();
    (alone, ident)
}

fn run_config(opts: &BenchOptions, solver: Solver, record_every: u64) -> RunConfig<'static> {
    RunConfig {
        start: 0.0,
        stop: opts.duration,
        step: StepPlan::Fixed(opts.step),
        tolerance: Some(TOLERANCE),
        solver,
        record_every,
        ..RunConfig::default()
    }
}

/// The plant alone, three columns recorded at every point; (wall seconds from instantiation
/// to termination, final x_true).
fn run_plant_alone(plant: &Fmu, solver: Solver, opts: &BenchOptions) -> Result<(f64, f64), CliError> {
    let t0 = Instant::now();
    let mut sys = System::new();
    sys.add_unit("plant", plant)?;
    sys.set_start("plant.x0", Value::Real(1.0))?;
    sys.set_start("plant.u", Value::Real(0.5))?;
    for c in ["plant.x", "plant.x_true", "plant.v_true"] {
        sys.record(c)?;
    }
    let rec = sys.run(run_config(opts, solver, 1))?;
    let wall = t0.elapsed().as_secs_f64();
    Ok((wall, final_x_true(&rec)?))
}

/// The bench's identification run (nothing recorded but the final values); (wall seconds of
/// the run, final x_true).
fn run_identification(plant: &Fmu, ident: &Fmu, solver: Solver, opts: &BenchOptions) -> Result<(f64, f64), CliError> {
    let sys = bench::identify_system(plant, ident, &[])?;
    let t0 = Instant::now();
    let rec = sys.run(run_config(opts, solver, u64::MAX))?;
    let wall = t0.elapsed().as_secs_f64();
    Ok((wall, final_x_true(&rec)?))
}

fn final_x_true(rec: &cosim_master::Recording) -> Result<f64, CliError> {
    let last = rec.rows().checked_sub(1).ok_or_else(|| CliError::Other("nothing was recorded".into()))?;
    let i = rec.index("plant.x_true").ok_or_else(|| CliError::Other("plant.x_true was not recorded".into()))?;
    Ok(rec.row(last)[i])
}

#[derive(serde::Deserialize)]
struct FmpySolverOutput {
    samples_ns_per_point: Vec<f64>,
    final_x_true: f64,
}

/// fmpy's runs, each against the harness path with the matching integrator; or why not.
fn measure_fmpy(opts: &BenchOptions, harness: &[MePath], progress: &mut impl FnMut(&str)) -> (Vec<FmpyMePath>, Option<String>) {
    let python = match bench::find_python(&opts.fmpy) {
        Ok(p) => p,
        Err(e) => return (Vec::new(), Some(e)),
    };
    progress(&format!("fmpy's Model Exchange simulation ({})", python.display()));
    let parsed = match run_fmpy(&python, opts) {
        Ok(p) => p,
        Err(e) => return (Vec::new(), Some(e)),
    };
    let ns = |name: &str| harness.iter().find(|p| p.path == name).map_or(f64::NAN, |p| p.ns_per_point);
    let paths = [("cvode", "me dopri5"), ("euler", "me euler")]
        .into_iter()
        .filter_map(|(solver, ours)| {
            let s = parsed.get(solver)?;
            let fmpy = median(&s.samples_ns_per_point);
            Some(FmpyMePath {
                solver: solver.into(),
                ns_per_point: fmpy,
                over_harness: fmpy / ns(ours),
                final_x_true: s.final_x_true,
                samples: s.samples_ns_per_point.clone(),
            })
        })
        .collect();
    (paths, None)
}

fn run_fmpy(python: &Path, opts: &BenchOptions) -> Result<std::collections::HashMap<String, FmpySolverOutput>, String> {
    let args = [
        "--plant".into(),
        opts.dist.join("ServoPlant.fmu").into_os_string(),
        "--duration".into(),
        opts.duration.to_string().into(),
        "--step".into(),
        opts.step.to_string().into(),
        "--tolerance".into(),
        TOLERANCE.to_string().into(),
        "--repeats".into(),
        opts.fmpy_repeats.max(1).to_string().into(),
    ];
    bench::run_python_script(python, "bench_fmpy_me.py", &args)
}

/// The lines `bench` prints for these figures.
pub fn report_text(r: &MeReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(s, "Model Exchange, ServoPlant (tolerance {:e}), ns per communication point:", r.tolerance);
    let _ = writeln!(s, "{:<28} {:>12} {:>9} {:>15} {:>9}", "path", "plant alone", "/ CS", "identification", "/ CS");
    for (a, i) in r.plant_alone.iter().zip(&r.identification) {
        let _ = writeln!(
            s,
            "{:<28} {:>12.0} {:>9.2} {:>15.0} {:>9.2}",
            a.path, a.ns_per_point, a.over_co_simulation, i.ns_per_point, i.over_co_simulation
        );
    }
    for f in &r.fmpy {
        let ours = if f.solver == "cvode" { "dopri5" } else { "euler" };
        let _ = writeln!(
            s,
            "{:<28} {:>12.0}   ({:.1} times the harness's me {ours})",
            format!("fmpy simulate_fmu, {}", f.solver),
            f.ns_per_point,
            f.over_harness
        );
    }
    if let Some(n) = &r.fmpy_note {
        let _ = writeln!(s, "fmpy (Model Exchange): {n}");
    }
    s
}
