//! Two parts of `servo-harness bench` beyond the mean cost per step:
//!
//! - **step latency**: the distribution of the wall time of each unit's `fmi2DoStep` and of a
//!   whole communication step over a long run (a million steps by default), as a real-time
//!   host would see it: median, p99, p99.9, p99.99 and maximum;
//! - **master overhead**: the master stepping two trivial FMUs (the `Gain` model of the
//!   project's C test FMU, compiled with the system C compiler), so that what the master itself
//!   costs per communication step is visible apart from the models' work.
//!
//! The latency loop makes, per communication step, the calls the master makes for a system of
//! two units `a` and `b` with the connections `a.out -> b.in` and `b.out -> a.in` (the identify
//! experiment's shape: the plant's `x` has no direct feedthrough, the identifier's `u` has):
//! `fmi2GetReal` on `a`, `fmi2SetReal` on `b`, `fmi2GetReal` on `b`, `fmi2SetReal` on `a`, then
//! `fmi2DoStep` on `a` and on `b`, over the master's time grid `t_k = k h`. It is written out
//! here, with a clock read between the calls, rather than timed inside [`cosim_master::System`],
//! whose mean cost per step the other figures give. Every sample goes into a buffer allocated
//! and written once before the loop, so the loop itself neither allocates nor faults in pages.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use serde::Serialize;

use cosim_master::{RunConfig, StepPlan, System};
use fmi_importer::{Fmu, Instance, RealRef, StepStatus};

use crate::error::CliError;

/// Percentiles of a latency distribution, nanoseconds (nearest rank).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Latency {
    pub p50: u64,
    pub p99: u64,
    pub p999: u64,
    pub p9999: u64,
    pub max: u64,
}

impl Latency {
    /// From unsorted samples (sorted in place).
    pub fn of(samples: &mut [u32]) -> Latency {
        samples.sort_unstable();
        let rank = |q: f64| -> u64 {
            if samples.is_empty() {
                return 0;
            }
            let i = ((q * samples.len() as f64).ceil() as usize).clamp(1, samples.len()) - 1;
            samples[i] as u64
        };
        Latency { p50: rank(0.5), p99: rank(0.99), p999: rank(0.999), p9999: rank(0.9999), max: rank(1.0) }
    }
}

/// `step_latency_ns` of the bench report.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct StepLatency {
    pub plant: Latency,
    pub identifier: Latency,
    /// A whole communication step: the four value transfers and both `fmi2DoStep`.
    #[serde(rename = "loop")]
    pub whole_step: Latency,
}

/// One unit of the latency loop: its instance, and the output it sends and the input it gets.
pub struct LoopUnit {
    pub inst: Instance,
    pub output: RealRef,
    pub input: RealRef,
}

/// Distributions of one latency run: unit `a`'s step, unit `b`'s step, the whole step.
pub struct LoopLatency {
    pub a: Latency,
    pub b: Latency,
    pub whole_step: Latency,
    /// The median of two consecutive clock reads: included once in every figure above.
    pub clock_ns: u64,
}

fn nanos(from: Instant, to: Instant) -> u32 {
    u32::try_from(to.duration_since(from).as_nanos()).unwrap_or(u32::MAX)
}

fn step(inst: &mut Instance, t: f64, h: f64) -> Result<(), CliError> {
    match inst.do_step(t, h, true)? {
        StepStatus::Ok | StepStatus::Warning => Ok(()),
        StepStatus::Discard => Err(CliError::Other(format!("{} discarded the step at t = {t}", inst.name()))),
        StepStatus::Terminate => Err(CliError::Other(format!("{} asked to end the simulation at t = {t}", inst.name()))),
    }
}

/// Runs `warmup` untimed and then `steps` timed communication steps of `h` from `t = 0` on two
/// initialized units; the per-step path only reads the clock and stores into preallocated
/// buffers.
pub fn loop_latency(a: &mut LoopUnit, b: &mut LoopUnit, h: f64, warmup: u64, steps: u64) -> Result<LoopLatency, CliError> {
    let n = usize::try_from(steps).map_err(|_| CliError::Other(format!("{steps} latency steps do not fit in memory")))?;
    // Written now, so that the pages are mapped before the loop touches them.
    let (mut da, mut db, mut dw) = (vec![u32::MAX; n], vec![u32::MAX; n], vec![u32::MAX; n]);
    let mut comm_step = |k: u64| -> Result<(u32, u32, u32), CliError> {
        let (t, next) = (k as f64 * h, (k + 1) as f64 * h);
        let t0 = Instant::now();
        let x = a.inst.get_real(a.output)?;
        b.inst.set_real(b.input, x)?;
        let u = b.inst.get_real(b.output)?;
        a.inst.set_real(a.input, u)?;
        let t1 = Instant::now();
        step(&mut a.inst, t, next - t)?;
        let t2 = Instant::now();
        step(&mut b.inst, t, next - t)?;
        let t3 = Instant::now();
        Ok((nanos(t1, t2), nanos(t2, t3), nanos(t0, t3)))
    };
    for k in 0..warmup {
        comm_step(k)?;
    }
    for i in 0..n {
        (da[i], db[i], dw[i]) = comm_step(warmup + i as u64)?;
    }
    let mut clock: Vec<u32> = (0..10_001).map(|_| nanos(Instant::now(), Instant::now())).collect();
    Ok(LoopLatency {
        a: Latency::of(&mut da),
        b: Latency::of(&mut db),
        whole_step: Latency::of(&mut dw),
        clock_ns: Latency::of(&mut clock).p50,
    })
}

/// The trivial unit: `x' = u` (output `x`, no direct feedthrough), `y = k u` (output `y`).
const GAIN_XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Gain" guid="{gain-test-guid}" generationTool="servo-harness bench">
  <CoSimulation modelIdentifier="Gain" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="x" valueReference="2" causality="output"><Real/></ScalarVariable>
    <ScalarVariable name="k" valueReference="3" causality="parameter" variability="fixed"><Real start="2"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1"/>
      <Unknown index="3" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"#;

/// The C source of the trivial FMU: the project's test FMU (tests/test-fmus).
pub fn gain_source() -> PathBuf {
    crate::package::workspace_root().join("tests").join("test-fmus").join("gain_fmu.c")
}

fn other(what: &str, path: &Path, e: impl std::fmt::Display) -> CliError {
    CliError::Other(format!("{what} {}: {e}", path.display()))
}

/// Compiles the trivial FMU with `$CC` (default `cc`) and packages it as `<dir>/Gain.fmu`.
pub fn build_gain_fmu(dir: &Path) -> Result<PathBuf, CliError> {
    let src = gain_source();
    let so = dir.join("Gain.so");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(&cc)
        .args(["-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-o"])
        .arg(&so)
        .arg(&src)
        .output()
        .map_err(|e| other(&format!("cannot run the C compiler {cc} on"), &src, e))?;
    if !out.status.success() {
        return Err(other("compiling", &src, String::from_utf8_lossy(&out.stderr).trim()));
    }
    let lib = std::fs::read(&so).map_err(|e| other("cannot read", &so, e))?;
    let archive = dir.join("Gain.fmu");
    let file = std::fs::File::create(&archive).map_err(|e| other("cannot create", &archive, e))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default();
    let entries =
        [("modelDescription.xml".to_string(), GAIN_XML.as_bytes()), (format!("binaries/{}/Gain.so", fmi_importer::PLATFORM), &lib[..])];
    for (name, bytes) in entries {
        zip.start_file(name, opts).map_err(|e| other("cannot write", &archive, e))?;
        zip.write_all(bytes).map_err(|e| other("cannot write", &archive, e))?;
    }
    zip.finish().map_err(|e| other("cannot write", &archive, e))?;
    Ok(archive)
}

/// Two trivial units connected as the identify experiment's plant and identifier are:
/// `a.x -> b.u` (no direct feedthrough), `b.y -> a.u` (direct feedthrough), all values 0.
pub fn trivial_system(gain: &Fmu) -> Result<System, CliError> {
    let mut sys = System::new();
    sys.add_unit("a", gain)?;
    sys.add_unit("b", gain)?;
    sys.connect("a.x", "b.u")?;
    sys.connect("b.y", "a.u")?;
    sys.record("a.x")?;
    Ok(sys)
}

/// Wall seconds of `System::run` over `duration` in steps of `h`, recording only the first and
/// the last point.
pub fn run_unrecorded(sys: System, duration: f64, h: f64) -> Result<f64, CliError> {
    let cfg = RunConfig { start: 0.0, stop: duration, step: StepPlan::Fixed(h), record_every: u64::MAX, ..RunConfig::default() };
    let t0 = Instant::now();
    sys.run(cfg)?;
    Ok(t0.elapsed().as_secs_f64())
}

/// Instantiates `fmu` as `name`, applies `starts`, and initializes it for a run from 0.
pub fn initialized(fmu: &Fmu, name: &str, starts: &[(&str, f64)], ints: &[(&str, i32)]) -> Result<Instance, CliError> {
    let mut inst = fmu.instantiate(name)?;
    inst.setup_experiment(None, 0.0, None)?;
    for (var, v) in starts {
        inst.set_real(fmu.real(var)?, *v)?;
    }
    for (var, v) in ints {
        inst.set_integer(fmu.integer(var)?, *v)?;
    }
    inst.enter_initialization_mode()?;
    inst.exit_initialization_mode()?;
    Ok(inst)
}

/// The latency loop for units `a` and `b` of `fmus`, connected `a.out -> b.in`, `b.out -> a.in`.
pub fn latency_of(a: (Instance, &Fmu, &str, &str), b: (Instance, &Fmu, &str, &str), h: f64, steps: u64) -> Result<LoopLatency, CliError> {
    let unit = |(inst, fmu, output, input): (Instance, &Fmu, &str, &str)| -> Result<LoopUnit, CliError> {
        Ok(LoopUnit { output: fmu.real(output)?, input: fmu.real(input)?, inst })
    };
    let (mut a, mut b) = (unit(a)?, unit(b)?);
    let figures = loop_latency(&mut a, &mut b, h, (steps / 100).max(1000), steps)?;
    a.inst.terminate()?;
    b.inst.terminate()?;
    Ok(figures)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let mut v: Vec<u32> = (1..=10_000).rev().collect();
        let l = Latency::of(&mut v);
        assert_eq!(l, Latency { p50: 5000, p99: 9900, p999: 9990, p9999: 9999, max: 10_000 });
        assert_eq!(Latency::of(&mut [7]), Latency { p50: 7, p99: 7, p999: 7, p9999: 7, max: 7 });
        assert_eq!(Latency::of(&mut []), Latency::default());
    }
}
