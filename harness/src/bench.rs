//! `servo-harness bench`: the cost of the paper's identification run (ServoPlant and
//! ServoIdentifier in closed loop, 1 ms communication step) measured three ways in one
//! process run:
//!
//! 1. **direct**: `servo_models::ClosedLoop`, the model code called from Rust with no FMI in
//!    between (the limit for this computation);
//! 2. **harness**: the packaged FMUs loaded by this crate's importer and stepped by its
//!    master ([`System`]) through the C ABI;
//! 3. **fmpy**: the same FMUs driven from Python by fmpy's `FMU2Slave`
//!    (`scripts/bench_fmpy.py`), when a Python with fmpy can be found.
//!
//! All three do the same work per communication point, in the master's order: read the
//! plant's `x`, set the identifier's `x`, read its `u`, set the plant's `u`, then `doStep`
//! the plant and the identifier. The direct path uses the master's time grid
//! (`t_k = start + k h`, so `h_k = t_{k+1} - t_k` carries the same rounding), and the bench
//! checks that its final state equals the harness's bit for bit: both paths computed the same
//! thing.
//!
//! Two further figures: the same run with the identify experiment's 15 columns recorded at
//! every step (`*_recorded_*`: that adds one batched `fmi2GetReal` per unit per step and the
//! excitation monitor's eigenvalue per step), and `identify_60s_wall_ms`, the wall time of
//! that recorded 60 s run from instantiation to `fmi2Terminate` (loading the archives, which
//! happens once per process, is reported separately as `load_ms`).
//!
//! And `logging_on`: the unrecorded harness run again with both units instantiated with
//! `loggingOn = fmi2True` (as system-level masters instantiate every FMU) and every message
//! counted, beside the same run with logging off: the cost of logging on, and how many
//! messages a host gets over the run.
//!
//! Repeats are interleaved (direct, harness, direct, harness, ...) so that load from other
//! processes hits all paths alike; every figure is the median over the repeats.
//!
//! Then `step_latency_ns`, the distribution of the wall time of each unit's `fmi2DoStep` and of
//! a whole communication step over `latency_steps` steps, and `master_overhead`: the master
//! with two trivial FMUs, its own cost per step (both in [`crate::bench_latency`]).
//!
//! Last, `model_exchange`: the plant taken as Model Exchange with each of the master's
//! integrators, beside co-simulation and fmpy's Model Exchange simulation ([`crate::bench_me`]).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use serde::Serialize;
use servo_models::{ClosedLoop, IdentifierParams, PlantParams};

use crate::bench_latency::{self, Latency, StepLatency};
pub use crate::bench_setup::{
    BenchOptions, FINAL, FmpyMode, IDENTIFY_RECORD, find_python, identify_system, identify_system_with, time_grid,
};
use crate::error::CliError;
use crate::stats;
use cosim_master::{Recording, RunConfig, StepPlan};
use fmi_importer::{Fmu, InstanceOptions, LogRecord, LogSink};

/// Everything `bench --json` prints. Times per step are nanoseconds of wall time per
/// communication step (one step of both units); per simulated second, milliseconds.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub duration_s: f64,
    pub step_s: f64,
    pub steps: u64,
    pub repeats: usize,
    pub direct_ns_per_step: f64,
    pub harness_ns_per_step: f64,
    pub fmpy_ns_per_step: Option<f64>,
    pub harness_over_direct: f64,
    pub fmpy_over_harness: Option<f64>,
    pub direct_ms_per_sim_s: f64,
    pub harness_ms_per_sim_s: f64,
    pub fmpy_ms_per_sim_s: Option<f64>,
    /// With the identify experiment's 15 columns read at every step.
    pub direct_recorded_ns_per_step: f64,
    pub harness_recorded_ns_per_step: f64,
    pub harness_over_direct_recorded: f64,
    /// The recorded identification run of 60 s on one core: instantiation to terminate.
    pub identify_60s_wall_ms: f64,
    /// True when `duration_s` is not 60 and the figure above is scaled from the shorter run.
    pub identify_60s_extrapolated: bool,
    /// Real-time factor of the recorded harness run (simulated / wall time).
    pub realtime_factor: f64,
    /// Loading (extracting, parsing, dlopen) both FMUs, once.
    pub load_ms: f64,
    /// The direct and harness runs ended in bit-identical states.
    pub direct_equals_harness: bool,
    /// The unrecorded harness run with `loggingOn = fmi2True` against logging off.
    pub logging_on: LoggingFigures,
    /// The fastest repeat of each path (ns per step): less sensitive than the median to other
    /// processes competing for the cores.
    pub min_ns_per_step: MinSamples,
    /// Every repeat, ns per step.
    pub samples: Samples,
    /// Wall time of `fmi2DoStep` of each unit and of a whole communication step, over
    /// `latency_steps` steps of one run, ns.
    pub step_latency_ns: StepLatency,
    pub latency_steps: u64,
    /// Median of two consecutive clock reads, ns: contained once in each latency sample.
    pub latency_clock_ns: u64,
    /// The master with two trivial FMUs; `None` when the C test FMU could not be built.
    pub master_overhead: Option<MasterOverhead>,
    pub master_overhead_note: Option<String>,
    pub fmpy_python: Option<String>,
    /// Why fmpy was not measured, or what it reported as unusual.
    pub fmpy_note: Option<String>,
    /// What the figures were measured on: they move with the processor and the load.
    pub machine: Machine,
    /// The plant as Model Exchange with each integrator, beside co-simulation and fmpy
    /// ([`crate::bench_me`]).
    pub model_exchange: Option<crate::bench_me::MeReport>,
}

/// The processor, its cores and how busy the machine was when the bench started.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Machine {
    /// `model name` of `/proc/cpuinfo` (else the architecture).
    pub cpu: String,
    /// Cores this process may use.
    pub cores: usize,
    /// The 1-minute load average when the bench started (`/proc/loadavg`), if known.
    pub load_1min_at_start: Option<f64>,
}

impl Machine {
    /// Read now, from `/proc` where there is one.
    pub fn now() -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|info| {
                let line = info.lines().find(|l| l.starts_with("model name"))?;
                Some(line.split_once(':')?.1.trim().to_string())
            })
            .unwrap_or_else(|| std::env::consts::ARCH.to_string());
        let load_1min_at_start =
            std::fs::read_to_string("/proc/loadavg").ok().and_then(|l| l.split_whitespace().next().and_then(|x| x.parse().ok()));
        Machine { cpu, cores: std::thread::available_parallelism().map_or(1, |n| n.get()), load_1min_at_start }
    }
}

/// The master's own cost: the same system shape (two units, two connections, two steps per
/// communication step) with two trivial FMUs.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MasterOverhead {
    /// `System::run` (setup, initialization, the steps, terminate) per step: median of the
    /// repeats, interleaved with the other paths.
    pub ns_per_step: f64,
    pub min_ns_per_step: f64,
    pub samples: Vec<f64>,
    /// `ns_per_step` over the direct path's: what the master and the importer alone (with FMUs
    /// that do almost nothing) add to the models' own cost. harness / direct cannot come
    /// closer to 1 than about this, whatever the FMUs' own layers cost.
    pub over_direct: f64,
    /// The latency loop on the trivial pair, over `latency_steps` steps: a whole step, and
    /// each unit's `fmi2DoStep`.
    pub loop_latency_ns: Latency,
    pub do_step_latency_ns: [Latency; 2],
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct LoggingFigures {
    /// Medians of interleaved repeats, ns per step.
    pub off_ns_per_step: f64,
    pub on_ns_per_step: f64,
    pub on_over_off: f64,
    /// Messages both units sent over one run with logging on.
    pub messages_per_run: u64,
}

/// Counts the messages of the instances it is given to.
#[derive(Default)]
struct CountingSink(AtomicU64);

impl LogSink for CountingSink {
    fn log(&self, _record: &LogRecord<'_>) {
        self.0.fetch_add(1, Ordering::Relaxed);
    }
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct Samples {
    pub direct: Vec<f64>,
    pub harness: Vec<f64>,
    pub direct_recorded: Vec<f64>,
    pub harness_recorded: Vec<f64>,
    pub fmpy: Vec<f64>,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct MinSamples {
    pub direct: f64,
    pub harness: f64,
    pub direct_recorded: f64,
    pub harness_recorded: f64,
    pub fmpy: Option<f64>,
    pub harness_over_direct: f64,
    pub harness_over_direct_recorded: f64,
}

fn min_of(xs: &[f64]) -> f64 {
    stats::min(xs.iter().copied())
}

pub use crate::stats::median;

/// The paper's identification setup on the direct path.
pub fn direct_loop() -> Result<ClosedLoop, String> {
    let plant = PlantParams { gamma1: 26.0, gamma2: 10.0, b: 3.0, ..PlantParams::default() };
    let ident = IdentifierParams { reference: 1, track: 0, ..IdentifierParams::default() };
    ClosedLoop::new(plant, ident)
}

/// Runs the direct path over `hs`; returns (wall seconds, final values in [`FINAL`] order).
/// Recorded: the 15 identify columns are read at every point, as the master records them
/// (after propagating the connections, before stepping).
pub fn run_direct(hs: &[f64], recorded: bool) -> Result<(f64, [f64; 8]), CliError> {
    let mut cl = direct_loop().map_err(CliError::Other)?;
    let mut rows: Vec<f64> = Vec::with_capacity(if recorded { (hs.len() + 1) * 16 } else { 0 });
    fn point(cl: &mut ClosedLoop, t: f64, recorded: bool, rows: &mut Vec<f64>) {
        cl.ident.set_x(cl.plant.x_measured());
        let o = *cl.ident.outputs();
        cl.plant.set_u(o.u);
        if recorded {
            let e = cl.ident.excitation();
            let p = &cl.plant;
            rows.extend_from_slice(&[
                t,
                p.x_measured(),
                p.x_true(),
                p.v_true(),
                p.u_applied(),
                o.xd,
                o.u,
                o.xe,
                o.eps,
                o.gamma1_hat,
                o.gamma2_hat,
                o.b_hat,
                o.gamma1_ls,
                o.gamma2_ls,
                o.b_ls,
                e,
            ]);
        }
    }
    let t0 = Instant::now();
    let mut t = 0.0;
    for &h in hs {
        point(&mut cl, t, recorded, &mut rows);
        cl.plant.set_d(cl.d);
        cl.plant.step(h).map_err(CliError::Other)?;
        cl.ident.step(h).map_err(CliError::Other)?;
        t += h;
    }
    point(&mut cl, t, recorded, &mut rows);
    let wall = t0.elapsed().as_secs_f64();
    std::hint::black_box(&rows);
    let o = *cl.ident.outputs();
    let p = &cl.plant;
    Ok((wall, [p.x_true(), p.v_true(), o.gamma1_hat, o.gamma2_hat, o.b_hat, o.gamma1_ls, o.gamma2_ls, o.b_ls]))
}

fn final_values(rec: &Recording) -> Result<[f64; 8], CliError> {
    let last = rec.rows().checked_sub(1).ok_or_else(|| CliError::Other("nothing was recorded".into()))?;
    let row = rec.row(last);
    let mut out = [0.0; 8];
    for (o, name) in out.iter_mut().zip(FINAL) {
        let i = rec.index(name).ok_or_else(|| CliError::Other(format!("{name} was not recorded")))?;
        *o = row[i];
    }
    Ok(out)
}

/// Runs the harness path; returns (wall seconds of the run, wall seconds including building
/// the system, final values).
pub fn run_harness(plant: &Fmu, ident: &Fmu, duration: f64, h: f64, recorded: bool) -> Result<(f64, f64, [f64; 8]), CliError> {
    run_harness_with(plant, ident, duration, h, recorded, &InstanceOptions::default())
}

fn run_harness_with(
    plant: &Fmu,
    ident: &Fmu,
    duration: f64,
    h: f64,
    recorded: bool,
    opts: &InstanceOptions,
) -> Result<(f64, f64, [f64; 8]), CliError> {
    let t_build = Instant::now();
    let sys = identify_system_with(plant, ident, if recorded { &IDENTIFY_RECORD } else { &[] }, opts)?;
    let cfg = RunConfig {
        start: 0.0,
        stop: duration,
        step: StepPlan::Fixed(h),
        record_every: if recorded { 1 } else { u64::MAX },
        ..RunConfig::default()
    };
    let t_run = Instant::now();
    let rec = sys.run(cfg)?;
    let run = t_run.elapsed().as_secs_f64();
    let total = t_build.elapsed().as_secs_f64();
    Ok((run, total, final_values(&rec)?))
}

/// The unrecorded harness run with logging off and on, interleaved; figures per step as
/// medians over `repeats`, and the messages of one run with logging on.
fn measure_logging_on(plant: &Fmu, ident: &Fmu, duration: f64, h: f64, repeats: usize) -> Result<LoggingFigures, CliError> {
    let per_step = |wall: f64| wall * 1e9 / time_grid(duration, h).len() as f64;
    let (mut off, mut on, mut messages) = (Vec::new(), Vec::new(), 0);
    for _ in 0..repeats {
        off.push(per_step(run_harness(plant, ident, duration, h, false)?.0));
        let sink = Arc::new(CountingSink::default());
        let opts = InstanceOptions { logging_on: true, sink: sink.clone(), ..InstanceOptions::default() };
        on.push(per_step(run_harness_with(plant, ident, duration, h, false, &opts)?.0));
        messages = sink.0.load(Ordering::Relaxed);
    }
    let (off, on) = (median(&off), median(&on));
    Ok(LoggingFigures { off_ns_per_step: off, on_ns_per_step: on, on_over_off: on / off, messages_per_run: messages })
}

/// Loads the two packaged FMUs from `dist` (packaging them first if `build`).
pub fn load_fmus(dist: &Path, build: bool) -> Result<(Fmu, Fmu, f64), CliError> {
    if build {
        crate::package::package(dist, true, false)?;
    }
    let t0 = Instant::now();
    let plant = Fmu::load(dist.join("ServoPlant.fmu"))?;
    let ident = Fmu::load(dist.join("ServoIdentifier.fmu"))?;
    Ok((plant, ident, t0.elapsed().as_secs_f64()))
}

#[derive(serde::Deserialize)]
struct FmpyOutput {
    samples_ns_per_step: Vec<f64>,
    /// The final values as IEEE bits (JSON decimal text does not round-trip exactly here).
    final_bits: Vec<u64>,
}

/// Runs `scripts/bench_fmpy.py`; returns ns per step of every repeat and the final values.
fn run_fmpy(python: &Path, dist: &Path, duration: f64, h: f64, repeats: usize) -> Result<(Vec<f64>, Vec<f64>), String> {
    let args = [
        "--plant".into(),
        dist.join("ServoPlant.fmu").into_os_string(),
        "--ident".into(),
        dist.join("ServoIdentifier.fmu").into_os_string(),
        "--duration".into(),
        duration.to_string().into(),
        "--step".into(),
        h.to_string().into(),
        "--repeats".into(),
        repeats.to_string().into(),
    ];
    let parsed: FmpyOutput = crate::bench_setup::run_python_script(python, "bench_fmpy.py", &args)?;
    Ok((parsed.samples_ns_per_step, parsed.final_bits.into_iter().map(f64::from_bits).collect()))
}

/// Runs the fmpy path if a Python with fmpy is found; stores its samples in `s` and returns
/// (the interpreter, a note on why it was not measured or what was unusual).
fn measure_fmpy(
    opts: &BenchOptions,
    hs: &[f64],
    s: &mut Samples,
    progress: &mut impl FnMut(&str),
) -> Result<(Option<String>, Option<String>), CliError> {
    let py = match find_python(&opts.fmpy) {
        Ok(py) => py,
        Err(e) => return Ok((None, Some(e))),
    };
    progress(&format!("fmpy ({})", py.display()));
    let note = match run_fmpy(&py, &opts.dist, opts.duration, opts.step, opts.fmpy_repeats.max(1)) {
        Ok((samples, finals)) => {
            s.fmpy = samples;
            let reference = run_direct(hs, false)?.1;
            let same = finals.len() == 8 && finals.iter().zip(reference).all(|(a, b)| a.to_bits() == b.to_bits());
            (!same).then(|| format!("fmpy's final state differs from the harness's: {finals:?} vs {reference:?}"))
        }
        Err(e) => Some(e),
    };
    Ok((Some(py.display().to_string()), note))
}

/// The trivial FMU, compiled and loaded; the error says why it could not be.
fn load_gain_fmu() -> Result<Fmu, String> {
    let dir = tempfile::tempdir().map_err(|e| format!("no temporary folder: {e}"))?;
    let archive = bench_latency::build_gain_fmu(dir.path()).map_err(|e| e.to_string())?;
    Fmu::load(&archive).map_err(|e| e.to_string())
}

/// The latency loop on the identify system: plant `x -> ident.x`, `ident.u -> plant.u`.
fn servo_latency(plant: &Fmu, ident: &Fmu, h: f64, steps: u64) -> Result<(StepLatency, u64), CliError> {
    let p = bench_latency::initialized(plant, "plant", &[("gamma1", 26.0), ("gamma2", 10.0), ("b", 3.0)], &[])?;
    let i = bench_latency::initialized(ident, "ident", &[], &[("reference", 1), ("track", 0)])?;
    let l = bench_latency::latency_of((p, plant, "x", "u"), (i, ident, "u", "x"), h, steps)?;
    Ok((StepLatency { plant: l.a, identifier: l.b, whole_step: l.whole_step }, l.clock_ns))
}

/// The latency loop on the trivial pair: `a.x -> b.u`, `b.y -> a.u`; `samples` are the
/// trivial runs' ns per step, compared with the direct path's median.
fn trivial_latency(gain: &Fmu, h: f64, steps: u64, samples: Vec<f64>, direct_ns_per_step: f64) -> Result<MasterOverhead, CliError> {
    let a = bench_latency::initialized(gain, "a", &[], &[])?;
    let b = bench_latency::initialized(gain, "b", &[], &[])?;
    let l = bench_latency::latency_of((a, gain, "x", "u"), (b, gain, "y", "u"), h, steps)?;
    Ok(MasterOverhead {
        ns_per_step: median(&samples),
        min_ns_per_step: min_of(&samples),
        over_direct: median(&samples) / direct_ns_per_step,
        samples,
        loop_latency_ns: l.whole_step,
        do_step_latency_ns: [l.a, l.b],
    })
}

/// The interleaved repeats of the direct, harness and trivial-master runs: (samples, wall
/// seconds of each recorded run from instantiation, trivial-master samples, all final states
/// bit-identical).
fn interleaved_repeats(
    opts: &BenchOptions,
    fmus: (&Fmu, &Fmu, Option<&Fmu>),
    hs: &[f64],
    progress: &mut impl FnMut(&str),
) -> Result<(Samples, Vec<f64>, Vec<f64>, bool), CliError> {
    let (plant, ident, gain) = fmus;
    let repeats = opts.repeats.max(1);
    let per = |s: f64| s * 1e9 / hs.len() as f64;
    let mut s = Samples::default();
    let (mut wall_recorded, mut trivial, mut identical) = (Vec::new(), Vec::new(), true);
    for r in 0..repeats {
        progress(&format!("repeat {}/{repeats}", r + 1));
        let (wd, fd) = run_direct(hs, false)?;
        let (wh, _, fh) = run_harness(plant, ident, opts.duration, opts.step, false)?;
        let (wdr, fdr) = run_direct(hs, true)?;
        let (whr, total, fhr) = run_harness(plant, ident, opts.duration, opts.step, true)?;
        if let Some(g) = gain {
            trivial.push(per(bench_latency::run_unrecorded(bench_latency::trivial_system(g)?, opts.duration, opts.step)?));
        }
        let bits = |a: &[f64; 8], b: &[f64; 8]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        identical &= bits(&fd, &fh) && bits(&fdr, &fhr) && bits(&fd, &fdr);
        s.direct.push(per(wd));
        s.harness.push(per(wh));
        s.direct_recorded.push(per(wdr));
        s.harness_recorded.push(per(whr));
        wall_recorded.push(total);
    }
    Ok((s, wall_recorded, trivial, identical))
}

/// Runs the whole bench.
pub fn bench(opts: &BenchOptions, mut progress: impl FnMut(&str)) -> Result<BenchReport, CliError> {
    if !(opts.duration.is_finite() && opts.duration > 0.0 && opts.step.is_finite() && opts.step > 0.0) {
        return Err(CliError::Other(format!("duration {} and step {} must be positive", opts.duration, opts.step)));
    }
    let machine = Machine::now();
    let repeats = opts.repeats.max(1);
    let (plant, ident, load) = load_fmus(&opts.dist, opts.build)?;
    let (gain, master_overhead_note) = match load_gain_fmu() {
        Ok(g) => (Some(g), None),
        Err(e) => (None, Some(format!("the trivial FMU ({}) was not measured: {e}", bench_latency::gain_source().display()))),
    };
    let hs = time_grid(opts.duration, opts.step);
    let steps = hs.len() as u64;

    // Warm up caches, the page cache and the CPU's frequency once, untimed.
    run_direct(&hs, false)?;
    run_harness(&plant, &ident, opts.duration, opts.step, false)?;

    let (mut s, wall_recorded, trivial, identical) = interleaved_repeats(opts, (&plant, &ident, gain.as_ref()), &hs, &mut progress)?;

    progress("logging on");
    let logging_on = measure_logging_on(&plant, &ident, opts.duration, opts.step, repeats)?;

    progress(&format!("step latency ({} steps per system)", opts.latency_steps));
    let (step_latency_ns, latency_clock_ns) = servo_latency(&plant, &ident, opts.step, opts.latency_steps)?;
    let master_overhead = match &gain {
        Some(g) => Some(trivial_latency(g, opts.step, opts.latency_steps, trivial, median(&s.direct))?),
        None => None,
    };
    let (fmpy_python, fmpy_note) = measure_fmpy(opts, &hs, &mut s, &mut progress)?;
    let model_exchange = crate::bench_me::measure(opts, &ident, &mut progress)?;

    let figures = Figures { steps, load, wall_recorded, identical, logging_on };
    let mut report = report_from(opts, s, figures);
    report.step_latency_ns = step_latency_ns;
    report.latency_clock_ns = latency_clock_ns;
    report.master_overhead = master_overhead;
    report.master_overhead_note = master_overhead_note;
    report.fmpy_python = fmpy_python;
    report.fmpy_note = fmpy_note;
    report.machine = machine;
    report.model_exchange = Some(model_exchange);
    Ok(report)
}

/// What [`report_from`] needs beside the samples.
struct Figures {
    steps: u64,
    load: f64,
    wall_recorded: Vec<f64>,
    identical: bool,
    logging_on: LoggingFigures,
}

/// The medians, ratios and fastest repeats of the interleaved runs (latency, master overhead and
/// fmpy's interpreter are left empty for the caller).
fn report_from(opts: &BenchOptions, s: Samples, f: Figures) -> BenchReport {
    let direct = median(&s.direct);
    let harness = median(&s.harness);
    let fmpy = (!s.fmpy.is_empty()).then(|| median(&s.fmpy));
    let direct_rec = median(&s.direct_recorded);
    let harness_rec = median(&s.harness_recorded);
    let steps_per_s = 1.0 / opts.step;
    let ms_per_sim_s = |ns: f64| ns * steps_per_s * 1e-6;
    let wall = median(&f.wall_recorded);
    let extrapolated = (opts.duration - 60.0).abs() > 1e-12;
    let wall60 = if extrapolated { wall * 60.0 / opts.duration } else { wall };
    BenchReport {
        duration_s: opts.duration,
        step_s: opts.step,
        steps: f.steps,
        repeats: opts.repeats.max(1),
        direct_ns_per_step: direct,
        harness_ns_per_step: harness,
        fmpy_ns_per_step: fmpy,
        harness_over_direct: harness / direct,
        fmpy_over_harness: fmpy.map(|f| f / harness),
        direct_ms_per_sim_s: ms_per_sim_s(direct),
        harness_ms_per_sim_s: ms_per_sim_s(harness),
        fmpy_ms_per_sim_s: fmpy.map(ms_per_sim_s),
        direct_recorded_ns_per_step: direct_rec,
        harness_recorded_ns_per_step: harness_rec,
        harness_over_direct_recorded: harness_rec / direct_rec,
        identify_60s_wall_ms: wall60 * 1e3,
        identify_60s_extrapolated: extrapolated,
        realtime_factor: opts.duration / wall,
        load_ms: f.load * 1e3,
        direct_equals_harness: f.identical,
        logging_on: f.logging_on,
        min_ns_per_step: MinSamples {
            direct: min_of(&s.direct),
            harness: min_of(&s.harness),
            direct_recorded: min_of(&s.direct_recorded),
            harness_recorded: min_of(&s.harness_recorded),
            fmpy: (!s.fmpy.is_empty()).then(|| min_of(&s.fmpy)),
            harness_over_direct: min_of(&s.harness) / min_of(&s.direct),
            harness_over_direct_recorded: min_of(&s.harness_recorded) / min_of(&s.direct_recorded),
        },
        samples: s,
        step_latency_ns: StepLatency::default(),
        latency_steps: opts.latency_steps,
        latency_clock_ns: 0,
        master_overhead: None,
        master_overhead_note: None,
        fmpy_python: None,
        fmpy_note: None,
        machine: Machine::default(),
        model_exchange: None,
    }
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}")).unwrap_or_else(|| "n/a".into())
}

/// The table `bench` prints without `--json`.
pub fn report_text(r: &BenchReport) -> String {
    use std::fmt::Write;
    let mut s = paths_text(r);
    s.push_str(&ratios_text(r));
    s.push_str(&latency_text(r));
    if let Some(me) = &r.model_exchange {
        s.push_str(&crate::bench_me::report_text(me));
    }
    if let Some(n) = &r.fmpy_note {
        let _ = writeln!(s, "fmpy: {n}");
    }
    s
}

/// The table of the paths' costs per step, under the run's heading.
fn paths_text(r: &BenchReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let spread = |xs: &[f64]| {
        if xs.is_empty() {
            "".to_string()
        } else {
            let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            format!("{lo:.0}..{hi:.0}")
        }
    };
    let m = &r.machine;
    let load = m.load_1min_at_start.map(|l| format!(", 1-minute load {l:.2} at the start")).unwrap_or_default();
    let _ = writeln!(s, "machine: {}, {} cores{load}", m.cpu, m.cores);
    let _ = writeln!(
        s,
        "identification run: {} s simulated, step {} s ({} steps), median of {} repeats (fmpy: {})",
        r.duration_s,
        r.step_s,
        r.steps,
        r.repeats,
        r.samples.fmpy.len()
    );
    let _ = writeln!(s, "{:<28} {:>12} {:>16} {:>14}", "path", "ns/step", "ms/simulated s", "range ns/step");
    let rows: [(&str, Option<f64>, &[f64]); 5] = [
        ("direct (servo_models)", Some(r.direct_ns_per_step), &r.samples.direct),
        ("harness (FMI, C ABI)", Some(r.harness_ns_per_step), &r.samples.harness),
        ("fmpy (FMU2Slave)", r.fmpy_ns_per_step, &r.samples.fmpy),
        ("direct, 15 cols recorded", Some(r.direct_recorded_ns_per_step), &r.samples.direct_recorded),
        ("harness, 15 cols recorded", Some(r.harness_recorded_ns_per_step), &r.samples.harness_recorded),
    ];
    for (name, ns, samples) in rows {
        let _ =
            writeln!(s, "{:<28} {:>12} {:>16} {:>14}", name, fmt_opt(ns, 0), fmt_opt(ns.map(|x| x / r.step_s * 1e-6), 3), spread(samples));
    }
    s
}

/// The ratios, the 60 s run, the bit-for-bit check and the cost of logging.
fn ratios_text(r: &BenchReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "harness / direct:            {:.3} (fastest repeats: {:.3})",
        r.harness_over_direct, r.min_ns_per_step.harness_over_direct
    );
    let _ = writeln!(
        s,
        "harness / direct (recorded): {:.3} (fastest repeats: {:.3})",
        r.harness_over_direct_recorded, r.min_ns_per_step.harness_over_direct_recorded
    );
    let _ = writeln!(s, "fmpy / harness:              {}", fmt_opt(r.fmpy_over_harness, 1));
    let _ = writeln!(
        s,
        "identify 60 s (recorded, instantiate..terminate): {:.1} ms wall{}, {:.0}x real time; loading both FMUs: {:.1} ms",
        r.identify_60s_wall_ms,
        if r.identify_60s_extrapolated { " (scaled from the shorter run)" } else { "" },
        r.realtime_factor,
        r.load_ms
    );
    let _ = writeln!(s, "direct and harness end in bit-identical states: {}", r.direct_equals_harness);
    let l = &r.logging_on;
    let _ = writeln!(
        s,
        "loggingOn = fmi2True: {:.0} ns per step against {:.0} off ({:.3}), {} messages per run",
        l.on_ns_per_step, l.off_ns_per_step, l.on_over_off, l.messages_per_run
    );
    s
}

/// The latency and master-overhead lines of [`report_text`].
fn latency_text(r: &BenchReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "step latency over {} steps, ns (each sample includes one clock read pair, median {} ns):",
        r.latency_steps, r.latency_clock_ns
    );
    let _ = writeln!(s, "{:<34} {:>7} {:>7} {:>7} {:>7} {:>9}", "", "p50", "p99", "p99.9", "p99.99", "max");
    let mut row = |name: &str, l: &Latency| {
        let _ = writeln!(s, "{name:<34} {:>7} {:>7} {:>7} {:>7} {:>9}", l.p50, l.p99, l.p999, l.p9999, l.max);
    };
    let l = &r.step_latency_ns;
    row("ServoPlant fmi2DoStep", &l.plant);
    row("ServoIdentifier fmi2DoStep", &l.identifier);
    row("whole communication step", &l.whole_step);
    if let Some(m) = &r.master_overhead {
        row("trivial pair: whole step", &m.loop_latency_ns);
        let _ = writeln!(
            s,
            "master with two trivial FMUs (System::run): {:.0} ns per step (fastest repeat {:.0}), {:.3} of the direct path",
            m.ns_per_step, m.min_ns_per_step, m.over_direct
        );
    }
    if let Some(n) = &r.master_overhead_note {
        let _ = writeln!(s, "master overhead: {n}");
    }
    s
}

/// `servo-harness bench` options.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Where the FMUs are packaged.
    #[arg(long, default_value = "dist")]
    pub dist: PathBuf,
    /// Use the FMUs already in --dist instead of building and packaging them.
    #[arg(long)]
    pub no_build: bool,
    /// Simulated seconds per run.
    #[arg(long, default_value_t = 60.0)]
    pub duration: f64,
    /// Communication step [s].
    #[arg(long, default_value_t = 1e-3)]
    pub step: f64,
    /// Runs per path (medians are reported).
    #[arg(long, default_value_t = 7)]
    pub repeats: usize,
    /// Runs of the fmpy path.
    #[arg(long, default_value_t = 1)]
    pub fmpy_repeats: usize,
    /// Communication steps timed one by one for `step_latency_ns`, per system.
    #[arg(long, default_value_t = 1_000_000)]
    pub latency_steps: u64,
    /// Python interpreter with fmpy (default: .venv/bin/python, then python3).
    #[arg(long, conflicts_with = "no_fmpy")]
    pub python: Option<PathBuf>,
    /// Skip the fmpy measurement.
    #[arg(long)]
    pub no_fmpy: bool,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

impl BenchArgs {
    pub fn options(&self) -> BenchOptions {
        BenchOptions {
            dist: self.dist.clone(),
            build: !self.no_build,
            duration: self.duration,
            step: self.step,
            repeats: self.repeats,
            fmpy: match (&self.python, self.no_fmpy) {
                (_, true) => FmpyMode::Off,
                (Some(p), false) => FmpyMode::Python(p.clone()),
                (None, false) => FmpyMode::Auto,
            },
            fmpy_repeats: self.fmpy_repeats,
            latency_steps: self.latency_steps,
        }
    }
}

/// The `bench` command.
pub fn main(args: &BenchArgs) -> Result<(), CliError> {
    let report = bench(&args.options(), |m| eprintln!("bench: {m}"))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report).map_err(|e| CliError::Other(e.to_string()))?);
    } else {
        print!("{}", report_text(&report));
    }
    Ok(())
}
