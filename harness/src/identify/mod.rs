//! `servo-harness identify DATA.csv`: recorded closed-loop data from a bench through the
//! ServoIdentifier FMU (loaded by the importer like any FMU), a validation of both estimates
//! by simulating the identified ServoPlant in closed loop with the recorded reference, and a
//! calibrated plant to take away.
//!
//! Four passes over the file, each streaming one record at a time: an overview (length,
//! span, median step), the gaps, the identification, the validation. Everything is written
//! into a temporary folder beside the output folder, which replaces it only at the end
//! ([`crate::out_dir::replace`]).

pub mod bench_loop;
pub mod compare;
pub mod data;
pub mod refine;
pub mod replay;
pub mod report;
pub mod resid;
pub mod scan;

use std::path::PathBuf;

use clap::Args;

use data::ReadOptions;
use fmi_importer::Fmu;

#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    #[error(transparent)]
    Data(#[from] data::DataError),
    #[error(transparent)]
    Import(#[from] fmi_importer::ImportError),
    #[error(transparent)]
    Fmi(#[from] fmi_importer::FmiError),
    #[error("{0}")]
    Usage(String),
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Output(String),
    #[error(transparent)]
    OutDir(#[from] crate::out_dir::OutDirError),
    /// The data or the estimates cannot be right; `--force` writes the results anyway.
    #[error("{0} (--force writes the results anyway)")]
    Doubt(String),
}

/// `--max-gap` and `--dist` when not given (also what [`IdentifyArgs::command_line`] leaves out).
pub const DEFAULT_MAX_GAP: f64 = 10.0;
pub const DEFAULT_DIST: &str = "dist";

#[derive(Debug, Clone, Args)]
pub struct IdentifyArgs {
    /// CSV with columns t, x, xd and optionally u (names in any case; --columns gives others),
    /// separated by commas, semicolons or tabs (whichever the header holds most of). A unit in
    /// brackets or parentheses after a name converts the column: t [s|ms], x and xd
    /// [rad|deg|counts] (counts need --counts-per-rev), u [V|mV]; without one: s, rad, V.
    pub data: PathBuf,
    /// The header names of the columns when they are not t, x, xd, u: e.g.
    /// t=time,x=pos,xd=ref,u=volt (any of the four).
    #[arg(long, value_name = "t=NAME,x=NAME,xd=NAME[,u=NAME]")]
    pub columns: Option<String>,
    /// Output folder: written whole when the run succeeds; an existing one is replaced only if
    /// it holds nothing but identify's outputs, and never the current folder, one above it, or
    /// one holding the data or --dist.
    #[arg(long, default_value = "results/identify")]
    pub out: PathBuf,
    /// Identifier parameter NAME=VALUE (repeatable), e.g. kp=20, kd=1.3, bias=true, u_delay=0
    /// (not reference or track: the replay feeds the recorded xd and does not track).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub sets: Vec<String>,
    /// Encoder counts per revolution, for columns given in [counts].
    #[arg(long)]
    pub counts_per_rev: Option<f64>,
    /// Largest step accepted, in median steps.
    #[arg(long, default_value_t = DEFAULT_MAX_GAP)]
    pub max_gap: f64,
    /// Identify the parts between larger gaps separately instead of refusing the file.
    #[arg(long)]
    pub split_gaps: bool,
    /// Where ServoIdentifier.fmu and ServoPlant.fmu are (`servo-harness package` writes them).
    #[arg(long, default_value = DEFAULT_DIST)]
    pub dist: PathBuf,
    /// Smallest excitation (the identifier's output, mean over the tail) called rich enough.
    #[arg(long, default_value_t = report::DEFAULT_MIN_EXCITATION)]
    pub min_excitation: f64,
    /// Write the results even when the data or the estimates cannot be right (an unlabelled
    /// position column spanning more than a revolution, gamma1 < 0, gamma2 < 0 or b <= 0);
    /// each such finding is then a warning, also in summary.json's `warnings`.
    #[arg(long)]
    pub force: bool,
    /// Output-error refinement: from the better online estimate, the parameters that minimize
    /// the closed-loop simulation error over the record (Levenberg-Marquardt).
    #[arg(long)]
    pub refine: bool,
    /// A second log of the same servo (read as DATA is, with the same --columns and
    /// --counts-per-rev): every estimate is also simulated in closed loop against its recorded
    /// reference, with DATA's loop settings; its fits then choose the calibrated plant, and the
    /// residual analysis is made on it.
    #[arg(long, value_name = "OTHER.csv")]
    pub validate: Option<PathBuf>,
}

impl IdentifyArgs {
    /// `identify DATA --out OUT --dist DIST` with every other option at the command line's
    /// default (for callers that set a few fields over it).
    pub fn new(data: impl Into<PathBuf>, out: impl Into<PathBuf>, dist: impl Into<PathBuf>) -> IdentifyArgs {
        IdentifyArgs {
            data: data.into(),
            columns: None,
            out: out.into(),
            sets: Vec::new(),
            counts_per_rev: None,
            max_gap: DEFAULT_MAX_GAP,
            split_gaps: false,
            dist: dist.into(),
            min_excitation: report::DEFAULT_MIN_EXCITATION,
            force: false,
            refine: false,
            validate: None,
        }
    }

    /// The command that gives these results again: the data and every option that changes
    /// them (not `--out`), as given.
    pub fn command_line(&self) -> String {
        let mut words = vec!["identify".to_string(), self.data.display().to_string()];
        if let Some(c) = &self.columns {
            words.push(format!("--columns {c}"));
        }
        words.extend(self.sets.iter().map(|s| format!("--set {s}")));
        if let Some(n) = self.counts_per_rev {
            words.push(format!("--counts-per-rev {n}"));
        }
        if self.max_gap != DEFAULT_MAX_GAP {
            words.push(format!("--max-gap {}", self.max_gap));
        }
        if self.split_gaps {
            words.push("--split-gaps".into());
        }
        if self.dist != std::path::Path::new(DEFAULT_DIST) {
            words.push(format!("--dist {}", self.dist.display()));
        }
        if self.min_excitation != report::DEFAULT_MIN_EXCITATION {
            words.push(format!("--min-excitation {}", self.min_excitation));
        }
        if self.force {
            words.push("--force".into());
        }
        if self.refine {
            words.push("--refine".into());
        }
        if let Some(v) = &self.validate {
            words.push(format!("--validate {}", v.display()));
        }
        words.join(" ")
    }
}

/// Identifier parameters the replay fixes, and why.
const FIXED: [(&str, &str); 2] = [
    ("reference", "the replay feeds the recorded xd to the identifier as its external reference (reference = 0)"),
    ("track", "the replay identifies the recorded loop as it ran, without tracking (track = 0)"),
];

fn parse_sets(sets: &[String]) -> Result<Vec<(String, String)>, IdentifyError> {
    sets.iter()
        .map(|s| match s.split_once('=') {
            Some((n, v)) if !n.trim().is_empty() => {
                let n = n.trim();
                if let Some((_, why)) = FIXED.iter().find(|(f, _)| *f == n) {
                    return Err(IdentifyError::Usage(format!("--set {s}: {n} cannot be set: {why}")));
                }
                Ok((n.to_string(), v.trim().to_string()))
            }
            _ => Err(IdentifyError::Usage(format!("--set {s}: expected NAME=VALUE"))),
        })
        .collect()
}

/// Every `--set` names a variable of the identifier (with the closest name when not), checked
/// before the data is read.
fn check_set_names(fmu: &Fmu, sets: &[(String, String)]) -> Result<(), IdentifyError> {
    for (n, v) in sets {
        fmu.var(n).map_err(|e| IdentifyError::Usage(format!("--set {n}={v}: {e}")))?;
    }
    Ok(())
}

/// What cannot be right: refused unless `--force`, which keeps each as a warning.
struct Doubts {
    force: bool,
    warnings: Vec<String>,
    /// The findings `--force` let through: the results are then marked unreliable.
    forced: Vec<String>,
}

impl Doubts {
    fn check(&mut self, doubt: Option<String>) -> Result<(), IdentifyError> {
        let Some(d) = doubt else { return Ok(()) };
        if !self.force {
            return Err(IdentifyError::Doubt(d));
        }
        log::warn!("{d} (written anyway: --force)");
        self.warnings.push(d.clone());
        self.forced.push(d);
        Ok(())
    }
}

/// `--counts-per-rev` for a file without a column in counts changes nothing: said, not refused.
fn warn_unused_counts(args: &IdentifyArgs, overview: &scan::Overview) -> Option<String> {
    let n = args.counts_per_rev?;
    if overview.units.iter().any(|u| u.as_deref() == Some("counts")) {
        return None;
    }
    let w = format!("--counts-per-rev {n}: no column of {} is in [counts]; the option changes nothing", args.data.display());
    log::warn!("{w}");
    Some(w)
}

fn check_args(args: &IdentifyArgs) -> Result<(), IdentifyError> {
    if let Some(n) = args.counts_per_rev
        && !(n.is_finite() && n > 0.0)
    {
        return Err(IdentifyError::Usage(format!("--counts-per-rev must be > 0, got {n}")));
    }
    if !(args.max_gap.is_finite() && args.max_gap > 1.0) {
        return Err(IdentifyError::Usage(format!("--max-gap must be > 1, got {}", args.max_gap)));
    }
    Ok(())
}

/// The command: checks the data, runs it and writes `args.out`.
pub fn main(args: &IdentifyArgs) -> Result<(), IdentifyError> {
    check_args(args)?;
    let (outputs, inputs) = out_rules(args);
    crate::out_dir::check(&args.out, &outputs, &inputs)?;
    let user_sets = parse_sets(&args.sets)?;
    let mut units = ReadOptions { counts_per_rev: args.counts_per_rev, ..Default::default() };
    if let Some(c) = &args.columns {
        units.parse_columns(c).map_err(IdentifyError::Usage)?;
    }
    let ident_fmu = Fmu::load(args.dist.join("ServoIdentifier.fmu"))?;
    let plant_fmu = Fmu::load(args.dist.join("ServoPlant.fmu"))?;
    check_set_names(&ident_fmu, &user_sets)?;
    let overview = scan::overview(&args.data, &units)?;
    let mut doubts = Doubts { force: args.force, warnings: warn_unused_counts(args, &overview).into_iter().collect(), forced: Vec::new() };
    doubts.check(overview.unit_doubt())?;
    let starts = scan::part_starts(&args.data, &units, &overview, args.max_gap, args.split_gaps)?;
    doubts.check(report::too_little(&args.data, &overview))?;
    let other = args.validate.as_deref().map(|path| ValidationLog::scan(path, args, &units, &mut doubts)).transpose()?;
    let (found_loop, loop_sets) = find_loop(args, &units, &overview, &starts, &ident_fmu, &user_sets, &mut doubts)?;
    let ident_sets: Vec<(String, String)> = user_sets.iter().cloned().chain(loop_sets).collect();
    let sets = replay::identifier_sets(&ident_sets, &[]);
    let identification = replay::identify(&args.data, &units, &overview, &starts, &ident_fmu, &sets)?;
    let estimates = report::estimates(&identification);
    doubts.check(report::implausible(&estimates))?;
    let setup = replay::ValidationSetup {
        plant_fmu: &plant_fmu,
        ident_fmu: &ident_fmu,
        ident_sets: &ident_sets,
        u_max: identification.u_max,
        dac_bits: identification.dac_bits,
    };
    let mut fits = replay::validate(&args.data, &units, &overview, &starts, &setup, &estimates)?;
    doubts.check(report::no_result(&overview, &identification, &fits, args.min_excitation))?;
    let context = Context { args, units: &units, overview: &overview, starts: &starts, setup: &setup };
    let refined = args.refine.then(|| refine_best(&context, &identification, &estimates, &mut fits)).transpose()?;
    let validation = other.as_ref().map(|log| log.validate(&units, &setup, &estimates, refined.as_ref())).transpose()?;
    let run = report::Run {
        args,
        sets: &user_sets,
        overview: &overview,
        starts: &starts,
        identification: &identification,
        fits: &fits,
        warnings: &doubts.warnings,
        found_loop: found_loop.as_ref(),
        unreliable: &doubts.forced,
        refined: refined.as_ref(),
        validation: validation.as_ref(),
    };
    let summary = report::summary(&run);
    if let Some(warning) = &summary.u_warning {
        log::warn!("{warning}");
    }
    crate::out_dir::replace(&args.out, &outputs, &inputs, |dir| report::write(dir, &run, &summary, &plant_fmu))?;
    let validation_line = report::validation_line(&summary).map(|l| format!("{l}\n")).unwrap_or_default();
    println!("{}\n{validation_line}wrote {}", report::one_line(&summary), args.out.display());
    Ok(())
}

/// The `--validate` log, scanned as DATA is (length, spread of `x`, median step, parts).
pub struct ValidationLog {
    pub path: PathBuf,
    pub overview: scan::Overview,
    pub starts: Vec<f64>,
}

impl ValidationLog {
    fn scan(path: &std::path::Path, args: &IdentifyArgs, units: &ReadOptions, doubts: &mut Doubts) -> Result<Self, IdentifyError> {
        let overview = scan::overview(path, units)?;
        doubts.check(overview.unit_doubt().map(|d| format!("--validate {}: {d}", path.display())))?;
        let starts = scan::part_starts(path, units, &overview, args.max_gap, args.split_gaps)?;
        doubts.check(report::too_little(path, &overview))?;
        Ok(ValidationLog { path: path.to_path_buf(), overview, starts })
    }
}

impl ValidationLog {
    /// Every estimate (proposed, LS, then refined) in closed loop against this log.
    fn validate<'a>(
        &'a self,
        units: &ReadOptions,
        setup: &replay::ValidationSetup<'_>,
        online: &[replay::PlantEstimate],
        refined: Option<&refine::Refined>,
    ) -> Result<compare::Validation<'a>, IdentifyError> {
        let all: Vec<replay::PlantEstimate> = online.iter().copied().chain(refined.map(refine::Refined::estimate)).collect();
        let fits = replay::validate(&self.path, units, &self.overview, &self.starts, setup, &all)?;
        Ok(compare::Validation { log: self, fits })
    }
}

/// What the refinement's validation needs.
struct Context<'a> {
    args: &'a IdentifyArgs,
    units: &'a ReadOptions,
    overview: &'a scan::Overview,
    starts: &'a [f64],
    setup: &'a replay::ValidationSetup<'a>,
}

/// `--refine`: the better online estimate refined, its validation fit (through the FMUs, as
/// the others') pushed onto `fits`.
fn refine_best(
    c: &Context<'_>,
    identification: &replay::Identification,
    estimates: &[replay::PlantEstimate],
    fits: &mut Vec<replay::Fit>,
) -> Result<refine::Refined, IdentifyError> {
    let best = if fits[1].error_sq <= fits[0].error_sq { 1 } else { 0 };
    let label = ["proposed", "ls"][best];
    let model = refine::LoopModel::new(c.setup.ident_sets, identification.u_max, identification.dac_bits)?;
    let record = refine::Record::load(&c.args.data, c.units, c.starts)?;
    let mut refined = refine::refine(
        &model,
        &record,
        &estimates[best],
        label,
        refine::Free { bias: identification.bias, friction: identification.friction },
    )
    .map_err(|e| IdentifyError::Output(format!("--refine: {e}")))?;
    let fit = replay::validate(&c.args.data, c.units, c.overview, c.starts, c.setup, &[refined.estimate()])?.remove(0);
    let (percent, rms) = replay::fit_numbers(&fit, c.overview);
    refined.fit = Some(refine::FitSummary { percent, rms });
    let extra = |name: &str, value: Option<f64>, se: Option<f64>| match (value, se) {
        (Some(v), Some(se)) => format!(", {name} {v:.4} +- {se:.2e}"),
        _ => String::new(),
    };
    println!(
        "refined from {label}: gamma1 {:.4} +- {:.2e}, gamma2 {:.4} +- {:.2e}, b {:.4} +- {:.2e}{}{} (fit {percent:.2} %); {} iterations, \
         {} simulations, {:.2} s",
        refined.gamma1,
        refined.std.gamma1,
        refined.gamma2,
        refined.std.gamma2,
        refined.b,
        refined.std.b,
        extra("d", refined.d, refined.std.d),
        extra("fc", refined.fc, refined.std.fc),
        refined.iterations,
        refined.simulations,
        refined.seconds
    );
    fits.push(fit);
    Ok(refined)
}

/// Identifier settings, `(name, value)`.
type Sets = Vec<(String, String)>;

/// The identifier's loop settings after the user's `--set`s, read from an instance.
fn loop_settings(fmu: &Fmu, user_sets: &[(String, String)], t0: f64) -> Result<bench_loop::LoopSettings, IdentifyError> {
    let mut inst = replay::start(fmu, "loop", t0, &replay::identifier_sets(user_sets, &[]))?;
    let real = |inst: &mut fmi_importer::Instance, n: &str| -> Result<f64, IdentifyError> { Ok(inst.get_real(fmu.real(n)?)?) };
    let set = |n: &str| user_sets.iter().any(|(name, _)| name == n);
    let settings = bench_loop::LoopSettings {
        filter_a1: real(&mut inst, "filter_a1")?,
        filter_a0: real(&mut inst, "filter_a0")?,
        u_max: real(&mut inst, "u_max")?,
        dac_bits: inst.get_integer(fmu.integer("dac_bits")?)?,
        u_delay: if set("u_delay") { Some(inst.get_integer(fmu.integer("u_delay")?)?.max(0) as usize) } else { None },
        kp: if set("kp") { Some(real(&mut inst, "kp")?) } else { None },
        kd: if set("kd") { Some(real(&mut inst, "kd")?) } else { None },
    };
    inst.terminate()?;
    Ok(settings)
}

/// The bench's loop from the recorded `u` (item of summary.json `loop`) and the identifier
/// settings that make the identifier's loop it. A loop that does not match is refused unless
/// `--force`, which then goes on with the user's settings and the identifier's defaults.
fn find_loop(
    args: &IdentifyArgs,
    units: &ReadOptions,
    overview: &scan::Overview,
    starts: &[f64],
    fmu: &Fmu,
    user_sets: &[(String, String)],
    doubts: &mut Doubts,
) -> Result<(Option<bench_loop::FoundLoop>, Sets), IdentifyError> {
    let settings = loop_settings(fmu, user_sets, overview.t_first)?;
    match bench_loop::fit(&args.data, units, overview, starts, &settings)? {
        None => Ok((None, Vec::new())),
        Some(Err(why)) => {
            doubts.check(Some(why))?;
            Ok((None, Vec::new()))
        }
        Some(Ok(found)) => {
            println!("{}", found.describe());
            let doubt = found.doubt(&settings, report::U_MISMATCH);
            let usable = doubt.is_none();
            doubts.check(doubt)?;
            let sets = if usable { found.sets() } else { Vec::new() };
            Ok((Some(found), sets))
        }
    }
}

/// The files `identify` writes into `--out` (`fmi3/` only when the FMI 3.0 ServoPlant is
/// packaged).
pub const OUTPUT_FILES: [&str; 8] = [
    "summary.json",
    "summary.md",
    "estimates.png",
    "validation.png",
    "residuals.png",
    "identified.ssv",
    "ServoPlant-identified.fmu",
    "fmi3/ServoPlant-identified.fmu",
];

/// What `--out` holds and what it must not touch.
fn out_rules(args: &IdentifyArgs) -> (crate::out_dir::Outputs, Vec<crate::out_dir::Input>) {
    use crate::out_dir::{Input, Kind, Outputs};
    let mut inputs = vec![Input::new("the input log", &args.data), Input::new("--dist", &args.dist)];
    inputs.extend(args.validate.as_ref().map(|v| Input::new("the validation log", v)));
    (Outputs::new("identify", Kind::Owned, OUTPUT_FILES), inputs)
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: super::IdentifyArgs,
    }

    /// `IdentifyArgs::new` and the command line agree on every default.
    #[test]
    fn new_gives_the_command_lines_defaults() {
        let parsed = Cli::parse_from(["identify", "log.csv", "--out", "out", "--dist", "fmus"]).args;
        assert_eq!(format!("{parsed:?}"), format!("{:?}", super::IdentifyArgs::new("log.csv", "out", "fmus")));
    }
}
