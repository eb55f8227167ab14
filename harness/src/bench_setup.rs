//! What every path of `servo-harness bench` shares: the options, the master's time grid, the
//! identify experiment's system and finding a Python with fmpy ([`crate::bench`] measures
//! the co-simulation paths with them, [`crate::bench_me`] the Model Exchange ones).

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::CliError;
use cosim_master::System;
use fmi_importer::{Fmu, InstanceOptions, Value};

/// The columns the identify experiment records (harness/experiments/identify.toml).
pub const IDENTIFY_RECORD: [&str; 15] = [
    "plant.x",
    "plant.x_true",
    "plant.v_true",
    "plant.u_applied",
    "ident.xd",
    "ident.u",
    "ident.xe",
    "ident.eps",
    "ident.gamma1_hat",
    "ident.gamma2_hat",
    "ident.b_hat",
    "ident.gamma1_ls",
    "ident.gamma2_ls",
    "ident.b_ls",
    "ident.excitation",
];

/// What the bench compares at the end of a run, in this order.
pub const FINAL: [&str; 8] = [
    "plant.x_true",
    "plant.v_true",
    "ident.gamma1_hat",
    "ident.gamma2_hat",
    "ident.b_hat",
    "ident.gamma1_ls",
    "ident.gamma2_ls",
    "ident.b_ls",
];

/// How to find Python for the fmpy measurement.
#[derive(Debug, Clone, PartialEq)]
pub enum FmpyMode {
    /// `.venv/bin/python` at the workspace root, then `python3`; skipped if neither imports fmpy.
    Auto,
    /// This interpreter.
    Python(PathBuf),
    /// Do not measure fmpy.
    Off,
}

#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Where `ServoPlant.fmu` and `ServoIdentifier.fmu` are (and are packaged to).
    pub dist: PathBuf,
    /// Build and package the FMUs first (`servo-harness package`).
    pub build: bool,
    /// Simulated time per run [s].
    pub duration: f64,
    /// Communication step [s].
    pub step: f64,
    /// Runs per path; figures are medians.
    pub repeats: usize,
    pub fmpy: FmpyMode,
    /// Runs of the (slow) fmpy path.
    pub fmpy_repeats: usize,
    /// Communication steps of the latency runs (timed after 1 % more untimed).
    pub latency_steps: u64,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            dist: PathBuf::from("dist"),
            build: true,
            duration: 60.0,
            step: 1e-3,
            repeats: 7,
            fmpy: FmpyMode::Auto,
            fmpy_repeats: 1,
            latency_steps: 1_000_000,
        }
    }
}

/// The master's communication points for a fixed step: `t_k = start + k h`, the last one
/// clamped to the stop time (see `master::Stepper`). Returns the step sizes.
pub fn time_grid(duration: f64, h: f64) -> Vec<f64> {
    let mut hs = Vec::with_capacity((duration / h).ceil() as usize + 1);
    let mut t = 0.0;
    let mut k: u64 = 0;
    while t < duration {
        let next = (k + 1) as f64 * h;
        let next = if next >= duration || duration - next < 1e-9 * h { duration } else { next };
        hs.push(next - t);
        t = next;
        k += 1;
    }
    hs
}

/// The two units connected as in the identify experiment, with its start values; records
/// `record` (at every step) or, if empty, only the final values (first and last point).
pub fn identify_system(plant: &Fmu, ident: &Fmu, record: &[&str]) -> Result<System, CliError> {
    identify_system_with(plant, ident, record, &InstanceOptions::default())
}

/// [`identify_system`] with both units instantiated with `opts`.
pub fn identify_system_with(plant: &Fmu, ident: &Fmu, record: &[&str], opts: &InstanceOptions) -> Result<System, CliError> {
    let mut sys = System::new();
    sys.add_unit_with("plant", plant, opts)?;
    sys.add_unit_with("ident", ident, opts)?;
    for (name, v) in [("gamma1", 26.0), ("gamma2", 10.0), ("b", 3.0)] {
        sys.set_start(&format!("plant.{name}"), Value::Real(v))?;
    }
    sys.set_start("ident.reference", Value::Integer(1))?;
    sys.set_start("ident.track", Value::Integer(0))?;
    sys.connect("plant.x", "ident.x")?;
    sys.connect("ident.u", "plant.u")?;
    let cols: &[&str] = if record.is_empty() { &FINAL } else { record };
    for c in cols {
        sys.record(c)?;
    }
    Ok(sys)
}

fn python_has_fmpy(python: &Path) -> bool {
    Command::new(python)
        .args(["-c", "import fmpy, fmpy.fmi2"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// The interpreter to use, or why there is none.
pub fn find_python(mode: &FmpyMode) -> Result<PathBuf, String> {
    match mode {
        FmpyMode::Off => Err("fmpy measurement switched off (--no-fmpy)".into()),
        FmpyMode::Python(p) => {
            if python_has_fmpy(p) {
                Ok(p.clone())
            } else {
                Err(format!("{} cannot import fmpy", p.display()))
            }
        }
        FmpyMode::Auto => {
            let venv = crate::package::workspace_root().join(".venv").join("bin").join("python");
            for p in [venv, PathBuf::from("python3")] {
                if python_has_fmpy(&p) {
                    return Ok(p);
                }
            }
            Err("no Python with fmpy found (tried .venv/bin/python and python3)".into())
        }
    }
}

/// Runs a script of `scripts/` with `python` and reads the JSON object on the last line that
/// starts with `{` (what the fmpy sides of the bench print); the error says which script failed
/// and why.
pub fn run_python_script<T: serde::de::DeserializeOwned>(python: &Path, script: &str, args: &[std::ffi::OsString]) -> Result<T, String> {
    let path = crate::package::workspace_root().join("scripts").join(script);
    let out = Command::new(python).arg(&path).args(args).output().map_err(|e| format!("cannot run {}: {e}", python.display()))?;
    if !out.status.success() {
        return Err(format!("{script} failed ({}): {}", out.status, String::from_utf8_lossy(&out.stderr).trim()));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().rev().find(|l| l.trim_start().starts_with('{')).unwrap_or("");
    serde_json::from_str(line).map_err(|e| format!("{script} printed no result ({e}): {text}"))
}
