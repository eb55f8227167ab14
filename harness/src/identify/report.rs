//! What `identify` writes: summary.json, summary.md, the figures, identified.ssv,
//! ServoPlant-identified.fmu and (when the FMI 3.0 ServoPlant is packaged) its FMI 3.0 twin
//! fmi3/ServoPlant-identified.fmu.

use std::fmt::Write as _;
use std::io::{Read, Write};
use std::path::Path;

use serde::Serialize;

use super::bench_loop::FoundLoop;
use super::compare::{self, ResidualSummary, Validation, ValidationSummary};
use super::refine::{FitSummary, Refined};
use super::replay::{self, Fit, Identification, PlantEstimate, Spread};
use super::scan::Overview;
use super::{IdentifyArgs, IdentifyError};
use crate::plot::{self, Line, Panel};
use fmi_description::StartValue;
use fmi_importer::Fmu;

/// Default `--min-excitation`: about a third of the mean excitation over the last 12 s of the
/// project's own identification run (the ServoPlant with the identifier's random steps:
/// 2.8e-3, minimum 5.8e-4; `servo-harness run harness/experiments/identify.toml`).
pub const DEFAULT_MIN_EXCITATION: f64 = 1e-3;
/// A recorded `u` further than this (RMS, relative to the recorded RMS) from the identifier's
/// means the identifier's loop is not the bench's.
pub const U_MISMATCH: f64 = 0.05;

pub struct Run<'a> {
    pub args: &'a IdentifyArgs,
    pub sets: &'a [(String, String)],
    pub overview: &'a Overview,
    pub starts: &'a [f64],
    pub identification: &'a Identification,
    pub fits: &'a [Fit],
    /// What `--force` let through, and other findings (an unused `--counts-per-rev`).
    pub warnings: &'a [String],
    /// The bench's loop fitted to the recorded `u` (with a `u` column).
    pub found_loop: Option<&'a FoundLoop>,
    /// What `--force` let through: the results are unreliable when not empty.
    pub unreliable: &'a [String],
    /// `--refine`'s result; its validation fit is `fits[2]`.
    pub refined: Option<&'a Refined>,
    /// `--validate`'s log and the fits on it.
    pub validation: Option<&'a Validation<'a>>,
}

/// Fewest samples identified from: the tail over which the estimates are averaged then holds
/// at least 20, and LS has seen 25 times as many samples as it has parameters.
pub const MIN_ROWS: u64 = 100;
/// The excitation at which the data cannot give a result: this share of `--min-excitation`.
pub const FAR_BELOW: f64 = 0.1;

/// Why the file cannot give a result before anything is simulated: too few samples, or a
/// position that never changes.
pub fn too_little(file: &Path, o: &Overview) -> Option<String> {
    if o.rows < MIN_ROWS {
        return Some(format!("{}: {} samples, too few to identify from (at least {MIN_ROWS})", file.display(), o.rows));
    }
    (o.x_sum_sq == 0.0).then(|| {
        format!(
            "{}: x is {} rad in every one of the {} samples: a servo that does not move tells nothing of its dynamics",
            file.display(),
            o.x_first,
            o.rows
        )
    })
}

/// Why the identification gave no result: a fit that is not a number, or an excitation far
/// below the monitor's threshold.
pub fn no_result(o: &Overview, id: &Identification, fits: &[Fit], min_excitation: f64) -> Option<String> {
    let percents: Vec<f64> = fits.iter().map(|f| replay::fit_numbers(f, o).0).collect();
    if percents.iter().any(|p| !p.is_finite()) {
        return Some(format!(
            "the validation fit is not a number (proposed {} %, LS {} %): the simulated position diverged or the data is degenerate",
            percents[0], percents[1]
        ));
    }
    let e = id.excitation_tail.mean();
    // NaN counts as far below.
    let enough = e >= FAR_BELOW * min_excitation;
    (!enough).then(|| {
        format!(
            "the excitation averages {e:.3e} over the tail, less than {FAR_BELOW} of the threshold {min_excitation:e}: the data does not determine the parameters (a reference with more, larger steps helps)"
        )
    })
}

/// Why the estimates (proposed, then LS, as [`estimates`] gives them) cannot be a physical
/// plant (`gamma1 < 0`, `gamma2 < 0`, `b <= 0`, or not a number), or `None`.
pub fn implausible(estimates: &[PlantEstimate]) -> Option<String> {
    let mut wrong = Vec::new();
    for (label, e) in ["proposed", "LS"].into_iter().zip(estimates) {
        for (name, value, positive) in [("gamma1", e.gamma1, false), ("gamma2", e.gamma2, false), ("b", e.b, true)] {
            if !value.is_finite() {
                wrong.push(format!("{label} {name} = {value}"));
            } else if positive && value <= 0.0 {
                wrong.push(format!("{label} {name} = {value:.4} <= 0"));
            } else if value < 0.0 {
                wrong.push(format!("{label} {name} = {value:.4} < 0"));
            }
        }
    }
    (!wrong.is_empty())
        .then(|| format!("the estimates are not a physical plant: {}; check --counts-per-rev and the units of x and xd", wrong.join(", ")))
}

/// The encoder resolution the calibrated plant carries: the log's (`--counts-per-rev`) when
/// its `x` is in counts, else 0 (ideal sensing, as the validation simulated it).
pub fn plant_counts_per_rev(run: &Run<'_>) -> i32 {
    match (run.overview.units[0].as_deref(), run.args.counts_per_rev) {
        (Some("counts"), Some(n)) => n.round() as i32,
        _ => 0,
    }
}

/// The means over the tail: proposed first, then LS.
pub fn estimates(id: &Identification) -> Vec<PlantEstimate> {
    [0, 4]
        .into_iter()
        .map(|o| PlantEstimate {
            gamma1: id.tail[o].mean(),
            gamma2: id.tail[o + 1].mean(),
            b: id.tail[o + 2].mean(),
            d: if id.bias { id.tail[o + 3].mean() } else { 0.0 },
            coulomb: if id.friction { plant_coulomb(id.fc_tail[o / 4].mean()) } else { 0.0 },
        })
        .collect()
}

/// The plant's `coulomb` (which must be >= 0) from a friction estimate (LS's is not projected).
fn plant_coulomb(fc: f64) -> f64 {
    fc.max(0.0)
}

#[derive(Debug, Serialize)]
pub struct Parameters {
    pub gamma1: f64,
    pub gamma2: f64,
    pub b: f64,
    /// Only with `bias`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub d: Option<f64>,
}

#[derive(Debug, Serialize)]
pub struct Estimator {
    /// Means over the tail (the values handed on).
    pub gamma1: f64,
    pub gamma2: f64,
    pub b: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub d: Option<f64>,
    /// Only with `friction`: the Coulomb friction (mean over the tail).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fc: Option<f64>,
    /// LS with `friction` only: its standard deviation at the last sample.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fc_std: Option<f64>,
    /// At the last sample.
    pub last: Parameters,
    /// `(max - min) / |mean|` over the tail.
    pub spread: Parameters,
    /// LS only: the standard deviations at the last sample.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub std: Option<Parameters>,
    pub fit: FitSummary,
    /// The fit on `--validate`'s log (`null` without it).
    pub validation_fit: Option<FitSummary>,
}

#[derive(Debug, Serialize)]
pub struct Excitation {
    pub min_tail: f64,
    pub mean_tail: f64,
    pub threshold: f64,
    pub rich_enough: bool,
    pub verdict: String,
}

#[derive(Debug, Serialize)]
pub struct DataSummary {
    pub file: String,
    pub rows: u64,
    pub t_first: f64,
    pub t_last: f64,
    pub median_step: f64,
    /// Start times of the parts identified separately (one without gaps).
    pub part_starts: Vec<f64>,
    pub tail_start: f64,
}

#[derive(Debug, Serialize)]
pub struct Summary {
    pub data: DataSummary,
    /// The `--set`s, in the order given.
    pub identifier_settings: serde_json::Map<String, serde_json::Value>,
    pub ls: Estimator,
    pub proposed: Estimator,
    /// `ls`, `proposed` or `refined`: the best validation fit, written to identified.ssv and the
    /// FMU.
    pub chosen: String,
    /// `data` or `validation`: the log whose fits chose it.
    pub chosen_by: String,
    /// `--validate`'s log (`null` without it).
    pub validation: Option<ValidationSummary>,
    /// The residual analysis of the chosen estimate (on the validation log when given).
    pub residuals: ResidualSummary,
    pub excitation: Excitation,
    /// RMS of the recorded `u` minus the identifier's, relative to the recorded RMS.
    pub u_mismatch: Option<f64>,
    pub u_warning: Option<String>,
    /// The encoder counts per revolution the calibrated plant carries (0: ideal sensing).
    pub counts_per_rev: i32,
    /// Findings that `--force` let through, and an unused `--counts-per-rev`.
    pub warnings: Vec<String>,
    /// The bench's loop fitted to the recorded `u` and used (`null` without a `u` column).
    #[serde(rename = "loop")]
    pub bench_loop: Option<FoundLoop>,
    /// `true` when `--force` let a finding through: the results are then not to be trusted.
    pub unreliable: bool,
    /// `--refine`'s output-error estimate (`null` without it).
    pub refined: Option<Refined>,
}

fn parameters(values: [f64; 4], bias: bool) -> Parameters {
    Parameters { gamma1: values[0], gamma2: values[1], b: values[2], d: bias.then_some(values[3]) }
}

fn relative_spread(s: &Spread) -> f64 {
    (s.max - s.min) / s.mean().abs()
}

fn estimator(run: &Run<'_>, offset: usize, fit: &Fit, ls: bool) -> Estimator {
    let id = run.identification;
    let mean = |i: usize| id.tail[offset + i].mean();
    let pick = |f: &dyn Fn(usize) -> f64| [f(0), f(1), f(2), f(3)];
    let (percent, rms) = replay::fit_numbers(fit, run.overview);
    Estimator {
        gamma1: mean(0),
        gamma2: mean(1),
        b: mean(2),
        d: id.bias.then(|| mean(3)),
        fc: id.friction.then(|| id.fc_tail[offset / 4].mean()),
        fc_std: (id.friction && ls).then_some(id.fc_ls_std),
        last: parameters(pick(&|i| id.last[offset + i]), id.bias),
        spread: parameters(pick(&|i| relative_spread(&id.tail[offset + i])), id.bias),
        std: ls.then(|| parameters(pick(&|i| id.last[8 + i]), id.bias)),
        fit: FitSummary { percent, rms },
        validation_fit: compare::validation_fit(&logs(run), if ls { "ls" } else { "proposed" }),
    }
}

fn excitation(run: &Run<'_>) -> Excitation {
    let e = &run.identification.excitation_tail;
    let threshold = run.args.min_excitation;
    let rich_enough = e.mean() >= threshold;
    let verdict = if rich_enough {
        format!("rich enough: the excitation averages {:.3e} over the tail, at least {threshold:e} (minimum {:.3e})", e.mean(), e.min)
    } else {
        format!(
            "not rich enough: the excitation averages {:.3e} over the tail, below {threshold:e} (minimum {:.3e}); the estimates \
             may be poorly determined (a reference with more, larger steps helps)",
            e.mean(),
            e.min
        )
    };
    Excitation { min_tail: e.min, mean_tail: e.mean(), threshold, rich_enough, verdict }
}

fn u_check(id: &Identification) -> (Option<f64>, Option<String>) {
    if id.u_recorded_sq == 0.0 {
        return (None, None);
    }
    let mismatch = (id.u_error_sq / id.u_recorded_sq).sqrt();
    let warning = (mismatch > U_MISMATCH).then(|| {
        format!(
            "the identifier's command differs from the recorded u by {:.1} % RMS (more than {:.0} %): its PD loop is not the bench's. \
             Check kp, kd, filter_a1, filter_a0, u_max and u_delay (0 if the bench applies the command computed from the same \
             sample) and set them with --set NAME=VALUE",
            100.0 * mismatch,
            100.0 * U_MISMATCH
        )
    });
    (Some(mismatch), warning)
}

/// What the run validated on, for [`compare`].
fn logs<'a>(run: &Run<'a>) -> compare::Logs<'a> {
    compare::Logs { data: &run.args.data, overview: run.overview, fits: run.fits, validation: run.validation }
}

pub fn summary(run: &Run<'_>) -> Summary {
    let o = run.overview;
    let ls = estimator(run, 4, &run.fits[1], true);
    let proposed = estimator(run, 0, &run.fits[0], false);
    let logs = logs(run);
    let (chosen, chosen_by) = compare::choose(&logs);
    let mut refined = run.refined.cloned();
    if let Some(r) = &mut refined {
        r.validation_fit = compare::validation_fit(&logs, "refined");
    }
    let (u_mismatch, u_warning) = u_check(run.identification);
    Summary {
        data: DataSummary {
            file: run.args.data.display().to_string(),
            rows: o.rows,
            t_first: o.t_first,
            t_last: o.t_last,
            median_step: o.median_step,
            part_starts: run.starts.to_vec(),
            tail_start: run.identification.tail_start,
        },
        identifier_settings: run.sets.iter().map(|(n, v)| (n.clone(), serde_json::Value::String(v.clone()))).collect(),
        ls,
        proposed,
        chosen: chosen.into(),
        chosen_by: chosen_by.into(),
        validation: compare::validation_summary(&logs),
        residuals: compare::residuals(&logs, chosen),
        excitation: excitation(run),
        u_mismatch,
        u_warning,
        counts_per_rev: plant_counts_per_rev(run),
        warnings: run.warnings.to_vec(),
        bench_loop: run.found_loop.cloned(),
        unreliable: !run.unreliable.is_empty(),
        refined,
    }
}

/// The fits on `--validate`'s log beside those on the data, in one line (`None` without it).
pub fn validation_line(s: &Summary) -> Option<String> {
    let v = s.validation.as_ref()?;
    let pair = |name: &str, data: &FitSummary, other: &Option<FitSummary>| {
        format!("{name} {:.1} % (on the data {:.1} %)", other.as_ref().map_or(f64::NAN, |f| f.percent), data.percent)
    };
    let mut parts = vec![pair("LS", &s.ls.fit, &s.ls.validation_fit), pair("proposed", &s.proposed.fit, &s.proposed.validation_fit)];
    if let Some(r) = &s.refined
        && let Some(f) = &r.fit
    {
        parts.push(pair("refined", f, &r.validation_fit));
    }
    Some(format!("fit on the validation log {}: {}; chosen: {}", v.file, parts.join(", "), s.chosen))
}

pub fn one_line(s: &Summary) -> String {
    let fc = |e: &Estimator| e.fc.map(|fc| format!(" fc {fc:.4}")).unwrap_or_default();
    format!(
        "LS gamma1 {:.4} gamma2 {:.4} b {:.4}{} (fit {:.1} %); proposed gamma1 {:.4} gamma2 {:.4} b {:.4}{} (fit {:.1} %); excitation {}",
        s.ls.gamma1,
        s.ls.gamma2,
        s.ls.b,
        fc(&s.ls),
        s.ls.fit.percent,
        s.proposed.gamma1,
        s.proposed.gamma2,
        s.proposed.b,
        fc(&s.proposed),
        s.proposed.fit.percent,
        if s.excitation.rich_enough { "rich enough" } else { "NOT rich enough" }
    )
}

fn chosen_estimate(s: &Summary) -> PlantEstimate {
    if s.chosen == "refined" {
        return s.refined.as_ref().expect("chosen refined: there is one").estimate();
    }
    let e = if s.chosen == "ls" { &s.ls } else { &s.proposed };
    PlantEstimate { gamma1: e.gamma1, gamma2: e.gamma2, b: e.b, d: e.d.unwrap_or(0.0), coulomb: plant_coulomb(e.fc.unwrap_or(0.0)) }
}

/// Writes every output into `dir`.
pub fn write(dir: &Path, run: &Run<'_>, summary: &Summary, plant: &Fmu) -> Result<(), IdentifyError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| IdentifyError::Io { path, source }
    };
    let json = serde_json::to_string_pretty(summary).map_err(|e| IdentifyError::Output(e.to_string()))?;
    let path = dir.join("summary.json");
    std::fs::write(&path, json + "\n").map_err(io(&path))?;
    let path = dir.join("summary.md");
    std::fs::write(&path, markdown(run, summary)).map_err(io(&path))?;
    figures(dir, run, summary)?;
    let estimate = chosen_estimate(summary);
    use cosim_master::ssp::SsvValue;
    let mut reals = vec![("gamma1", estimate.gamma1), ("gamma2", estimate.gamma2), ("b", estimate.b)];
    if summary.ls.fc.is_some() {
        reals.push(("coulomb", estimate.coulomb));
    }
    let mut ssv_params: Vec<_> = reals.iter().map(|(n, v)| (n.to_string(), SsvValue::Real(*v))).collect();
    ssv_params.push(("counts_per_rev".to_string(), SsvValue::Integer(summary.counts_per_rev)));
    let mut params: Vec<(&str, StartValue)> = reals.iter().map(|(n, v)| (*n, StartValue::Real(*v))).collect();
    params.push(("counts_per_rev", StartValue::Integer(summary.counts_per_rev)));
    let path = dir.join("identified.ssv");
    std::fs::write(&path, ssv(run, &ssv_params)).map_err(io(&path))?;
    identified_fmus(dir, plant.archive_path(), &params)
}

/// identified.ssv: named `identified`, or `identified-unreliable` with the findings `--force`
/// let through in a comment.
fn ssv(run: &Run<'_>, params: &[(String, cosim_master::ssp::SsvValue)]) -> String {
    if run.unreliable.is_empty() {
        return cosim_master::ssp::ssv_text("identified", params);
    }
    let text = cosim_master::ssp::ssv_text("identified-unreliable", params);
    let why: Vec<String> = run.unreliable.iter().map(|w| w.replace("--", "- -")).collect();
    let (declaration, rest) = text.split_once('\n').expect("ssv_text starts with the XML declaration");
    format!("{declaration}\n<!-- UNRELIABLE (written with --force): {} -->\n{rest}", why.join("; "))
}

fn markdown(run: &Run<'_>, s: &Summary) -> String {
    let mut m = String::new();
    let d = &s.data;
    let _ = writeln!(m, "# Identification of `{}`\n", d.file);
    if !run.unreliable.is_empty() {
        let _ = writeln!(m, "**UNRELIABLE: written with --force although** {}.\n", run.unreliable.join("; "));
    }
    let _ = writeln!(
        m,
        "{} samples from t = {} s to {} s (median step {:.6} s{}); estimates are means over the last {:.0} % of the {}run \
         (from t = {:.3} s), spreads are (max - min) / mean there.\n",
        d.rows,
        d.t_first,
        d.t_last,
        d.median_step,
        if d.part_starts.len() > 1 { format!(", {} parts split at gaps", d.part_starts.len()) } else { String::new() },
        100.0 * replay::TAIL,
        if d.part_starts.len() > 1 { "last part of the " } else { "" },
        d.tail_start
    );
    estimates_md(&mut m, s);
    fit_md(&mut m, s);
    checks_md(&mut m, run, s);
    m
}

/// summary.md's table of the estimates, their standard deviations and spreads.
fn estimates_md(m: &mut String, s: &Summary) {
    let _ = writeln!(m, "| | gamma1 [1/s2] | gamma2 [1/s] | b [rad/(V s2)] |{}", if s.ls.d.is_some() { " d [rad/s2] |" } else { "" });
    let _ = writeln!(m, "|---|---:|---:|---:|{}", if s.ls.d.is_some() { "---:|" } else { "" });
    let row = |m: &mut String, label: &str, p: [f64; 4], fmt: &dyn Fn(f64) -> String| {
        let _ = write!(m, "| {label} | {} | {} | {} |", fmt(p[0]), fmt(p[1]), fmt(p[2]));
        if s.ls.d.is_some() {
            let _ = write!(m, " {} |", fmt(p[3]));
        }
        let _ = writeln!(m);
    };
    let value = |x: f64| format!("{x:.4}");
    let percent = |x: f64| format!("{:.2} %", 100.0 * x);
    let four = |e: &Estimator| [e.gamma1, e.gamma2, e.b, e.d.unwrap_or(0.0)];
    let four_p = |p: &Parameters| [p.gamma1, p.gamma2, p.b, p.d.unwrap_or(0.0)];
    row(m, "LS", four(&s.ls), &value);
    row(m, "LS standard deviation (from the RLS covariance)", four_p(s.ls.std.as_ref().expect("LS has std")), &|x| format!("{x:.2e}"));
    row(m, "LS spread over the tail", four_p(&s.ls.spread), &percent);
    row(m, "proposed", four(&s.proposed), &value);
    row(m, "proposed spread over the tail", four_p(&s.proposed.spread), &percent);
}

/// summary.md's closed-loop validation fit and the excitation verdict.
fn fit_md(m: &mut String, s: &Summary) {
    let _ = writeln!(m, "\n## How well the identified model reproduces the measurement\n");
    let _ = writeln!(
        m,
        "The ServoPlant with each set of estimates, in closed loop with the identifier's PD loop and the recorded reference:\n"
    );
    let other = |f: &Option<FitSummary>| match (&s.validation, f) {
        (Some(_), Some(f)) => format!(" {:.1} % | {:.3} mrad |", f.percent, 1e3 * f.rms),
        _ => String::new(),
    };
    match &s.validation {
        Some(v) => {
            let _ = writeln!(m, "| | fit | RMS of x - x_sim | fit on `{}` | RMS there |\n|---|---:|---:|---:|---:|", v.file);
        }
        None => {
            let _ = writeln!(m, "| | fit | RMS of x - x_sim |\n|---|---:|---:|");
        }
    }
    for (label, e) in [("LS", &s.ls), ("proposed", &s.proposed)] {
        let _ = writeln!(m, "| {label} | {:.1} % | {:.3} mrad |{}", e.fit.percent, 1e3 * e.fit.rms, other(&e.validation_fit));
    }
    if let Some(r) = &s.refined
        && let Some(f) = &r.fit
    {
        let _ = writeln!(m, "| refined (output error) | {:.1} % | {:.3} mrad |{}", f.percent, 1e3 * f.rms, other(&r.validation_fit));
        let d = r.d.map(|d| format!(", d = {d:.4} +- {:.2e}", r.std.d.unwrap_or(f64::NAN))).unwrap_or_default();
        let _ = writeln!(
            m,
            "\nRefined from the {} estimate by Levenberg-Marquardt on the closed-loop simulation error: gamma1 = {:.4} +- {:.2e}, \
             gamma2 = {:.4} +- {:.2e}, b = {:.4} +- {:.2e}{d} (standard errors from the Jacobian, for white residuals); {} \
             iterations, {} simulations of the record, {:.2} s ({}).",
            r.start, r.gamma1, r.std.gamma1, r.gamma2, r.std.gamma2, r.b, r.std.b, r.iterations, r.simulations, r.seconds, r.termination
        );
    }
    let why = match &s.validation {
        Some(v) => format!("the best fit on the validation log `{}`, which the estimates were not identified from", v.file),
        None => "the better fit".to_string(),
    };
    let _ = writeln!(
        m,
        "\nfit = 100 (1 - |x - x_sim| / |x - mean x|). `identified.ssv` and `ServoPlant-identified.fmu` carry the {} estimates ({why}).\n",
        s.chosen
    );
    let chosen_fit = match (s.chosen.as_str(), &s.validation) {
        ("refined", Some(_)) => s.refined.as_ref().and_then(|r| r.validation_fit.as_ref()),
        ("refined", None) => s.refined.as_ref().and_then(|r| r.fit.as_ref()),
        (name, v) => {
            let e = if name == "ls" { &s.ls } else { &s.proposed };
            if v.is_some() { e.validation_fit.as_ref() } else { Some(&e.fit) }
        }
    };
    compare::residuals_md(m, &s.residuals, chosen_fit.map_or(f64::NAN, |f| f.percent), s.ls.fc.is_some());
    let _ = writeln!(m, "## Was the data rich enough?\n\n{}.\n", capitalize(&s.excitation.verdict));
}

/// summary.md's checks of the data and settings, and where the figures are.
fn checks_md(m: &mut String, run: &Run<'_>, s: &Summary) {
    let _ = writeln!(m, "## Checks\n");
    match run.found_loop {
        Some(l) => {
            let _ = writeln!(m, "- The {} (used by the replay and the validation).", l.describe());
        }
        None if s.u_mismatch.is_some() => {
            let _ = writeln!(m, "- The bench's loop could not be fitted from the recorded u: the identifier's settings were used.");
        }
        None => {}
    }
    match (&s.u_mismatch, &s.u_warning) {
        (_, Some(w)) => {
            let _ = writeln!(m, "- **Warning:** {w}.");
        }
        (Some(x), None) => {
            let _ =
                writeln!(m, "- The recorded u matches the identifier's command within {:.2} % RMS: the PD loop is the bench's.", 100.0 * x);
        }
        (None, None) => {
            let _ = writeln!(m, "- No u column: the identifier's PD gains could not be checked against the bench's.");
        }
    }
    for w in &s.warnings {
        let _ = writeln!(m, "- **Warning:** {w}.");
    }
    let _ = match s.counts_per_rev {
        0 => writeln!(m, "- The calibrated plant has ideal sensing (`counts_per_rev = 0`): the log's x is not in counts."),
        n => writeln!(m, "- The calibrated plant quantizes x as the log's encoder does (`counts_per_rev = {n}`)."),
    };
    let settings: Vec<String> = run.sets.iter().map(|(n, v)| format!("`{n} = {v}`")).collect();
    let _ = writeln!(
        m,
        "- Identifier settings besides its defaults: {}.",
        if settings.is_empty() { "none".into() } else { settings.join(", ") }
    );
    let _ = writeln!(
        m,
        "- The LS standard deviations assume white residuals; unmodelled dynamics and disturbances make the real uncertainty larger (compare the spread over the tail)."
    );
    let _ = writeln!(
        m,
        "\nFigures: `estimates.png` (estimates over time), `validation.png` (measured against simulated position, a zoom where the residual is largest, the residuals), `residuals.png` (the residual analysis). Run: `servo-harness {}`.",
        run.args.command_line()
    );
}

fn capitalize(s: &str) -> String {
    let mut c = s.chars();
    c.next().map(|f| f.to_uppercase().chain(c).collect()).unwrap_or_default()
}

fn column(rows: &[[f64; 14]], i: usize) -> Vec<f64> {
    rows.iter().map(|r| r[i]).collect()
}

fn figures(dir: &Path, run: &Run<'_>, s: &Summary) -> Result<(), IdentifyError> {
    let rows = &run.identification.plot;
    let t = column(rows, 0);
    let x_range = (run.overview.t_first, run.overview.t_last);
    let names = ["gamma1", "gamma2", "b"];
    let series: Vec<[Vec<f64>; 4]> = (0..3)
        .map(|i| {
            let ls = column(rows, 5 + i);
            let std = column(rows, 9 + i);
            let up = ls.iter().zip(&std).map(|(v, s)| v + 2.0 * s).collect();
            let down = ls.iter().zip(&std).map(|(v, s)| v - 2.0 * s).collect();
            [column(rows, 1 + i), ls, up, down]
        })
        .collect();
    let mut panels: Vec<Panel<'_>> = series
        .iter()
        .zip(names)
        .map(|(sr, name)| Panel {
            title: format!("{name}: proposed {:.4}, LS {:.4}", est(&s.proposed, name), est(&s.ls, name)),
            x_label: "t [s]".into(),
            y_label: name.into(),
            x_range,
            y_range: None,
            lines: vec![
                Line { label: "proposed".into(), x: &t, y: &sr[0], color: plot::BLUE, dashed: false, width: 2 },
                Line { label: "LS".into(), x: &t, y: &sr[1], color: plot::ORANGE, dashed: false, width: 2 },
                Line { label: "LS +- 2 std".into(), x: &t, y: &sr[2], color: plot::GREY, dashed: true, width: 1 },
                Line { label: String::new(), x: &t, y: &sr[3], color: plot::GREY, dashed: true, width: 1 },
            ],
        })
        .collect();
    let excitation = column(rows, 13);
    panels.push(Panel {
        title: format!("excitation (threshold {:e})", s.excitation.threshold),
        x_label: "t [s]".into(),
        y_label: "smallest eigenvalue".into(),
        x_range,
        y_range: None,
        lines: vec![Line { label: "excitation".into(), x: &t, y: &excitation, color: plot::GREEN, dashed: false, width: 1 }],
    });
    plot::draw(&dir.join("estimates.png"), "Estimates over time", &panels, 2, 2, (1400, 900)).map_err(IdentifyError::Output)?;
    compare::validation_figure(dir, &logs(run), &s.chosen)?;
    compare::residuals_figure(dir, &s.residuals)
}

fn est(e: &Estimator, name: &str) -> f64 {
    match name {
        "gamma1" => e.gamma1,
        "gamma2" => e.gamma2,
        _ => e.b,
    }
}

/// `xml` with the `start` attribute of each named ScalarVariable replaced.
pub fn with_start_values(xml: &str, values: &[(&str, StartValue)]) -> Result<String, String> {
    let mut out = xml.to_string();
    for (name, value) in values {
        let open = format!("<ScalarVariable name=\"{name}\"");
        let begin = out.find(&open).ok_or_else(|| format!("no variable {name}"))?;
        let end = begin + out[begin..].find("</ScalarVariable>").ok_or_else(|| format!("{name} is not closed"))?;
        let attr = begin + out[begin..end].find(" start=\"").ok_or_else(|| format!("{name} has no start value"))? + 8;
        let close = attr + out[attr..end].find('"').ok_or_else(|| format!("{name}: start is not closed"))?;
        let text = match value {
            StartValue::Real(x) => format!("{x:?}"),
            StartValue::Integer(i) => i.to_string(),
            StartValue::Boolean(b) => b.to_string(),
            StartValue::String(s) => s.clone(),
        };
        out.replace_range(attr..close, &text);
    }
    Ok(out)
}

/// The calibrated plants: a copy of the ServoPlant archive whose modelDescription.xml has
/// `values` as start values (every other entry copied as it is), and, when the FMI 3.0
/// ServoPlant is packaged beside it (`DIST/fmi3/ServoPlant.fmu`), the same as an FMI 3.0
/// archive in `fmi3/`, its description derived from the calibrated FMI 2.0 one as `package`
/// derives the packaged one. Each is checked by loading it and reading the values back. The
/// ServoPlant binary takes its parameters' start values from the description it is packaged
/// with (either version), so the archives run with them wherever they are loaded.
fn identified_fmus(dir: &Path, source: &Path, values: &[(&str, StartValue)]) -> Result<(), IdentifyError> {
    let output = |e: String| IdentifyError::Output(format!("{}: {e}", source.display()));
    let xml = with_start_values(&archive_entry(source, "modelDescription.xml")?, values).map_err(output)?;
    let target = dir.join("ServoPlant-identified.fmu");
    with_description(source, &target, &xml, &documentation_page(&xml, fmi_description::docs_page::FmiVersion::Fmi2)?)?;
    check_start_values(&target, values)?;
    let fmi3_source = source.parent().unwrap_or(Path::new(".")).join("fmi3").join("ServoPlant.fmu");
    if !fmi3_source.is_file() {
        return Ok(());
    }
    let md = fmi_description::ModelDescription::parse(&xml).map_err(|e| output(e.to_string()))?;
    let xml3 = fmi_description::fmi3::model_description(&md).map_err(output)?;
    let folder = dir.join("fmi3");
    std::fs::create_dir(&folder).map_err(|source| IdentifyError::Io { path: folder.clone(), source })?;
    let target = folder.join("ServoPlant-identified.fmu");
    with_description(&fmi3_source, &target, &xml3, &documentation_page(&xml, fmi_description::docs_page::FmiVersion::Fmi3)?)?;
    check_start_values(&target, values)
}

fn archive_entry(archive: &Path, name: &str) -> Result<String, IdentifyError> {
    let zip_err = |e: zip::result::ZipError| IdentifyError::Output(format!("{}: {name}: {e}", archive.display()));
    let file = std::fs::File::open(archive).map_err(|source| IdentifyError::Io { path: archive.to_path_buf(), source })?;
    let mut zip = zip::ZipArchive::new(file).map_err(zip_err)?;
    let mut text = String::new();
    zip.by_name(name)
        .map_err(zip_err)?
        .read_to_string(&mut text)
        .map_err(|source| IdentifyError::Io { path: archive.to_path_buf(), source })?;
    Ok(text)
}

/// Copies the archive `source` to `target` with `xml` as its description (at the root and, for
/// importers that extract only binaries/ and resources/ (fmpy's simulate_fmu), in resources/:
/// the plant reads its start values from either) and `page` as its documentation page.
fn with_description(source: &Path, target: &Path, xml: &str, page: &str) -> Result<(), IdentifyError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| IdentifyError::Io { path, source }
    };
    let zip_err = |e: zip::result::ZipError| IdentifyError::Output(format!("{}: {e}", source.display()));
    let mut archive = zip::ZipArchive::new(std::fs::File::open(source).map_err(io(source))?).map_err(zip_err)?;
    let mut writer = zip::ZipWriter::new(std::fs::File::create(target).map_err(io(target))?);
    const REWRITTEN: [&str; 3] = ["modelDescription.xml", "resources/modelDescription.xml", crate::package::DOCUMENTATION_ENTRY];
    for i in 0..archive.len() {
        let entry = archive.by_index(i).map_err(zip_err)?;
        if !REWRITTEN.contains(&entry.name().map_err(zip_err)?.as_ref()) {
            writer.raw_copy_file(entry).map_err(zip_err)?;
        }
    }
    let opts = cosim_master::fsutil::reproducible_entry();
    for (name, text) in
        [("modelDescription.xml", xml), ("resources/modelDescription.xml", xml), (crate::package::DOCUMENTATION_ENTRY, page)]
    {
        writer.start_file(name, opts).map_err(zip_err)?;
        writer.write_all(text.as_bytes()).map_err(io(target))?;
    }
    writer.finish().map_err(zip_err)?.sync_all().map_err(io(target))
}

/// The plant's documentation page for the new FMI 2.0 description `xml` (its start values are
/// the identified ones), in the terms of `version`, from the text the packaged page is made of.
fn documentation_page(xml: &str, version: fmi_description::docs_page::FmiVersion) -> Result<String, IdentifyError> {
    const PROSE: &str = include_str!("../../../modelDescription/ServoPlant.md");
    let md = fmi_description::ModelDescription::parse(xml).map_err(|e| IdentifyError::Output(e.to_string()))?;
    fmi_description::docs_page::render_for(&md, PROSE, version).map_err(|e| IdentifyError::Output(e.to_string()))
}

fn check_start_values(fmu: &Path, values: &[(&str, StartValue)]) -> Result<(), IdentifyError> {
    let loaded = Fmu::load(fmu)?;
    for (name, value) in values {
        let (_, v) = loaded.variable(name)?;
        if v.start().as_ref() != Some(value) {
            return Err(IdentifyError::Output(format!("{}: start value of {name} reads back as {:?}", fmu.display(), v.start())));
        }
    }
    Ok(())
}
