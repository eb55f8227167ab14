//! Validation as toolboxes do it (`compare`, `resid`): the fits of every estimate on a second
//! log (`--validate`), the choice of the calibrated plant by them, the residual analysis of
//! the chosen estimate, and the figures of both (validation.png's zoom and residual panels,
//! residuals.png).

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::refine::FitSummary;
use super::replay::{self, Fit};
use super::resid::{Correlations, Lags, MAX_LAG};
use super::scan::Overview;
use super::{IdentifyError, ValidationLog};
use crate::plot::{self, Line, Panel};

/// `--validate`'s log and the fits of the estimates on it: proposed, LS, then refined (as
/// [`Logs::fits`]).
pub struct Validation<'a> {
    pub log: &'a ValidationLog,
    pub fits: Vec<Fit>,
}

/// What a run validated on: the data (its file, overview and the fits of the estimates,
/// proposed, LS, then refined) and `--validate`'s log.
pub struct Logs<'a> {
    pub data: &'a Path,
    pub overview: &'a Overview,
    pub fits: &'a [Fit],
    pub validation: Option<&'a Validation<'a>>,
}

/// summary.json's `validation`: the log the estimates were validated on, and the fits on it
/// by estimate (`ls`, `proposed`, and `refined` with `--refine`; each also the estimate's
/// `validation_fit`).
#[derive(Debug, Serialize)]
pub struct ValidationSummary {
    pub file: String,
    pub rows: u64,
    pub t_first: f64,
    pub t_last: f64,
    pub part_starts: Vec<f64>,
    pub ls: Option<FitSummary>,
    pub proposed: Option<FitSummary>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refined: Option<FitSummary>,
}

/// summary.json's `residuals`: the correlations of the chosen estimate's simulation error.
#[derive(Debug, Serialize)]
pub struct ResidualSummary {
    /// The log (the validation log when given, else the data) and the estimate.
    pub file: String,
    pub estimate: String,
    /// `recorded` (the log's `u` column) or `simulated` (the validation loop's command).
    pub u: String,
    #[serde(flatten)]
    pub correlations: Correlations,
}

/// The estimates in the order of [`Run::fits`], with their names in summary.json.
const LABELS: [&str; 3] = ["proposed", "ls", "refined"];

pub fn fit_summary(fit: &Fit, overview: &Overview) -> FitSummary {
    let (percent, rms) = replay::fit_numbers(fit, overview);
    FitSummary { percent, rms }
}

/// The validation log's fits, by estimate name.
pub fn validation_fit(logs: &Logs<'_>, label: &str) -> Option<FitSummary> {
    let v = logs.validation?;
    let i = LABELS.iter().position(|l| *l == label)?;
    v.fits.get(i).map(|f| fit_summary(f, &v.log.overview))
}

/// The calibrated plant's estimate and what chose it: the best fit on the validation log when
/// there is one, else on the data (LS first on a tie, refined only when strictly better).
pub fn choose(logs: &Logs<'_>) -> (&'static str, &'static str) {
    let (fits, overview, by) = match logs.validation {
        Some(v) => (&v.fits[..], &v.log.overview, "validation"),
        None => (logs.fits, logs.overview, "data"),
    };
    let percent = |i: usize| replay::fit_numbers(&fits[i], overview).0;
    let mut best = 1;
    for i in [0, 2] {
        if i < fits.len() && (percent(i) > percent(best) || percent(best).is_nan()) {
            best = i;
        }
    }
    (LABELS[best], by)
}

fn index_of(label: &str) -> usize {
    LABELS.iter().position(|l| *l == label).expect("a label of LABELS")
}

/// The residual analysis of the chosen estimate, on the validation log when given.
pub fn residuals(logs: &Logs<'_>, chosen: &str) -> ResidualSummary {
    let i = index_of(chosen);
    let (fit, file, has_u) = match logs.validation {
        Some(v) => (&v.fits[i], v.log.path.display().to_string(), v.log.overview.has_u),
        None => (&logs.fits[i], logs.data.display().to_string(), logs.overview.has_u),
    };
    ResidualSummary {
        file,
        estimate: chosen.to_string(),
        u: if has_u { "recorded" } else { "simulated" }.to_string(),
        correlations: fit.correlator.result(),
    }
}

pub fn validation_summary(logs: &Logs<'_>) -> Option<ValidationSummary> {
    let v = logs.validation?;
    let o = &v.log.overview;
    Some(ValidationSummary {
        file: v.log.path.display().to_string(),
        rows: o.rows,
        t_first: o.t_first,
        t_last: o.t_last,
        part_starts: v.log.starts.clone(),
        ls: validation_fit(logs, "ls"),
        proposed: validation_fit(logs, "proposed"),
        refined: validation_fit(logs, "refined"),
    })
}

/// The fit below which summary.md says what the residuals show the model lacks.
pub const GOOD_FIT: f64 = 90.0;

fn lag_list(lags: &[i64]) -> String {
    let shown: Vec<String> = lags.iter().take(8).map(|l| l.to_string()).collect();
    let more = if lags.len() > 8 { format!(" and {} more", lags.len() - 8) } else { String::new() };
    format!("{}{more}", shown.join(", "))
}

fn lags_md(name: &str, l: &Lags, bound: f64, total: usize) -> String {
    let at = match l.outside {
        0 => format!("at none of the {total} lags"),
        n if n == total => format!("at all {total} lags"),
        n => format!("at {n} of {total} lags ({})", lag_list(&l.outside_lags(bound))),
    };
    format!("{name} outside the bounds {at} (the largest: {:.3} at lag {})", l.worst, l.worst_lag)
}

/// summary.md's residual section (`friction`: whether the model had Coulomb friction).
pub fn residuals_md(m: &mut String, r: &ResidualSummary, chosen_fit: f64, friction: bool) {
    let c = &r.correlations;
    let u = if r.u == "recorded" { "the recorded u" } else { "the simulated command u (the log has no u)" };
    let _ = writeln!(m, "## Residuals\n");
    let _ = writeln!(
        m,
        "The simulation error e = x - x_sim of the {} estimates on `{}` ({} samples), normalized as `resid` does, against the 99 % \
         bounds of white noise, +-{:.4} (2.58 / sqrt(N)): {}; its cross-correlation with {u} {} (a positive lag pairs e with an \
         earlier u; in closed loop u reacts to e, so negative lags show the feedback, not the model). `residuals.png` draws both.\n",
        r.estimate,
        r.file,
        c.samples,
        c.bound,
        lags_md("the autocorrelation (lags 1 to 25) is", &c.autocorrelation, c.bound, MAX_LAG),
        lags_md("is", &c.cross_correlation, c.bound, 2 * MAX_LAG + 1),
    );
    if chosen_fit < GOOD_FIT {
        let _ = writeln!(m, "{}\n", lacking(c, chosen_fit, friction));
    }
}

/// What the residuals say the model lacks when the fit stays below [`GOOD_FIT`] (`friction`:
/// whether the model had Coulomb friction).
fn lacking(c: &Correlations, fit: f64, friction: bool) -> String {
    let auto = &c.autocorrelation.values;
    let mut text = format!(
        "**The fit, {fit:.1} %, stays below {GOOD_FIT:.0} %, and the residual is not white noise:** its autocorrelation is {:.2} at \
         lag 1 and {:.2} at lag {MAX_LAG} (outside the bounds at {} of {MAX_LAG} lags): the error is slow against the sampling, a \
         response the model does not produce, not measurement noise. Other values of the parameters do not remove it (the \
         output-error refinement, `--refine`, minimizes this very error): the model x'' = -gamma1 sin x - gamma2 x' + b u{} lacks an effect of the servo.",
        auto[0],
        auto[MAX_LAG - 1],
        c.autocorrelation.outside,
        if friction { " - fc sign(x')" } else { "" },
    );
    let leading: Vec<i64> = c.cross_correlation.outside_lags(c.bound).into_iter().filter(|l| *l > 0).collect();
    if !leading.is_empty() {
        let _ = write!(
            text,
            " The residual follows the input: its cross-correlation with u is outside the bounds at {} of the {MAX_LAG} positive lags \
             ({} samples after u), so part of the response to the voltage is missing: dynamics between the voltage and the torque (a \
             lag such as the armature's time constant){}.",
            leading.len(),
            lag_list(&leading),
            if friction { "" } else { " or friction (`--set friction=true` estimates Coulomb friction)" }
        );
    }
    text
}

/// validation.png: measured against simulated over the whole run, the zoom where the chosen
/// estimate's residual is largest, and the residuals of every estimate.
pub fn validation_figure(dir: &Path, run: &Logs<'_>, chosen: &str) -> Result<(), IdentifyError> {
    let pick = |rows: &[[f64; 3]], i: usize| rows.iter().map(|r| r[i]).collect::<Vec<f64>>();
    let t = pick(&run.fits[1].plot, 0);
    let measured = pick(&run.fits[1].plot, 1);
    let simulated: Vec<Vec<f64>> = run.fits.iter().map(|f| pick(&f.plot, 2)).collect();
    let residual: Vec<Vec<f64>> = simulated.iter().map(|x| measured.iter().zip(x).map(|(m, s)| m - s).collect()).collect();
    let full = (run.overview.t_first, run.overview.t_last);
    let mut lines = vec![Line { label: "measured".into(), x: &t, y: &measured, color: plot::DARK, dashed: false, width: 2 }];
    let mut residual_lines = Vec::new();
    for (i, (sim, res)) in simulated.iter().zip(&residual).enumerate() {
        lines.push(Line { label: format!("simulated, {}", NAMES[i]), x: &t, y: sim, color: COLORS[i], dashed: i == 0, width: 1 });
        residual_lines.push(Line { label: format!("x - x_sim, {}", NAMES[i]), x: &t, y: res, color: COLORS[i], dashed: false, width: 1 });
    }
    let fits: Vec<String> =
        run.fits.iter().zip(NAMES).map(|(f, n)| format!("{n} {:.1} %", replay::fit_numbers(f, run.overview).0)).collect();
    let chosen = index_of(chosen);
    let window = &run.fits[chosen].zoom.window;
    let zoom = [pick(window, 0), pick(window, 1), pick(window, 2)];
    let panels = [
        Panel {
            title: format!("fit: {}", fits.join(", ")),
            x_label: "t [s]".into(),
            y_label: "x [rad]".into(),
            x_range: full,
            y_range: None,
            lines,
        },
        zoom_panel(&zoom, run.fits[chosen].zoom.peak, chosen, full),
        Panel {
            title: "residual x - x_sim".into(),
            x_label: "t [s]".into(),
            y_label: "[rad]".into(),
            x_range: full,
            y_range: None,
            lines: residual_lines,
        },
    ];
    plot::draw(&dir.join("validation.png"), "Measured against simulated position", &panels, 3, 1, (1400, 1300))
        .map_err(IdentifyError::Output)
}

/// The names and colours of the estimates in the figures, in the order of [`LABELS`].
const NAMES: [&str; 3] = ["proposed", "LS", "refined"];
const COLORS: [plotters::style::RGBColor; 3] = [plot::BLUE, plot::ORANGE, plot::GREEN];

/// validation.png's zoom: `(t, x, x_sim)` of the window around the largest residual `peak` of
/// the estimate `chosen` (an index of [`LABELS`]).
fn zoom_panel<'a>(zoom: &'a [Vec<f64>; 3], peak: f64, chosen: usize, full: (f64, f64)) -> Panel<'a> {
    let range = (zoom[0].first().copied().unwrap_or(full.0), zoom[0].last().copied().unwrap_or(full.1));
    Panel {
        title: format!(
            "zoom: the {:.1} s around the largest |x - x_sim| of the {} estimates ({:.2} mrad), every sample",
            range.1 - range.0,
            LABELS[chosen],
            1e3 * peak
        ),
        x_label: "t [s]".into(),
        y_label: "x [rad]".into(),
        x_range: range,
        y_range: None,
        lines: vec![
            Line { label: "measured".into(), x: &zoom[0], y: &zoom[1], color: plot::DARK, dashed: false, width: 2 },
            Line {
                label: format!("simulated, {}", NAMES[chosen]),
                x: &zoom[0],
                y: &zoom[2],
                color: COLORS[chosen],
                dashed: false,
                width: 2,
            },
        ],
    }
}

/// residuals.png: the autocorrelation and the cross-correlation with u, with the 99 % bounds.
pub fn residuals_figure(dir: &Path, r: &ResidualSummary) -> Result<(), IdentifyError> {
    let c = &r.correlations;
    let (b, m) = (c.bound, MAX_LAG as f64);
    let specs = [
        (
            format!("autocorrelation of e: {} of {MAX_LAG} lags outside +-{b:.4}", c.autocorrelation.outside),
            &c.autocorrelation,
            [[0.0, m + 1.0], [b, b], [-b, -b]],
        ),
        (
            format!("cross-correlation of e with u ({}): {} of {} lags outside", r.u, c.cross_correlation.outside, 2 * MAX_LAG + 1),
            &c.cross_correlation,
            [[-m - 1.0, m + 1.0], [b, b], [-b, -b]],
        ),
    ];
    let lags: Vec<Vec<f64>> = specs.iter().map(|(_, l, _)| l.lags()).collect();
    let panels: Vec<Panel<'_>> = specs
        .iter()
        .zip(&lags)
        .map(|((title, l, bounds), x)| Panel {
            title: title.clone(),
            x_label: "lag [samples]".into(),
            y_label: "correlation".into(),
            x_range: (bounds[0][0], bounds[0][1]),
            y_range: None,
            lines: vec![
                Line { label: "correlation".into(), x, y: &l.values, color: plot::BLUE, dashed: false, width: 2 },
                Line { label: "99 % bounds".into(), x: &bounds[0], y: &bounds[1], color: plot::RED, dashed: true, width: 1 },
                Line { label: String::new(), x: &bounds[0], y: &bounds[2], color: plot::RED, dashed: true, width: 1 },
            ],
        })
        .collect();
    let title = format!("Residuals of the {} estimates on {}", r.estimate, r.file);
    plot::draw(&dir.join("residuals.png"), &title, &panels, 2, 1, (1400, 900)).map_err(IdentifyError::Output)
}
