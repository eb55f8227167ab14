//! `servo-harness identify DATA.csv`: recorded closed-loop data from a bench through the
//! ServoIdentifier FMU (loaded by the importer like any FMU), a validation of both estimates
//! by simulating the identified ServoPlant in closed loop with the recorded reference, and a
//! calibrated plant to take away.
//!
//! Four passes over the file, each streaming one record at a time: an overview (length,
//! span, median step), the gaps, the identification, the validation. Everything is written
//! into a temporary folder beside the output folder, which replaces it only at the end.

pub mod data;
pub mod replay;
pub mod report;
pub mod scan;

use std::path::{Path, PathBuf};

use clap::Args;

use data::UnitOptions;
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
}

/// `--max-gap` and `--dist` when not given (also what [`IdentifyArgs::command_line`] leaves out).
pub const DEFAULT_MAX_GAP: f64 = 10.0;
pub const DEFAULT_DIST: &str = "dist";

#[derive(Debug, Clone, Args)]
pub struct IdentifyArgs {
    /// CSV with columns t [s], x [rad], xd [rad] and optionally u [V].
    pub data: PathBuf,
    /// Output folder (replaced as a whole when the run succeeds).
    #[arg(long, default_value = "results/identify")]
    pub out: PathBuf,
    /// Identifier parameter NAME=VALUE (repeatable), e.g. kp=20, kd=1.3, bias=true, u_delay=0.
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
}

impl IdentifyArgs {
    /// The command that gives these results again: the data and every option that changes
    /// them (not `--out`), as given.
    pub fn command_line(&self) -> String {
        let mut words = vec!["identify".to_string(), self.data.display().to_string()];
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
        words.join(" ")
    }
}

fn parse_sets(sets: &[String]) -> Result<Vec<(String, String)>, IdentifyError> {
    sets.iter()
        .map(|s| match s.split_once('=') {
            Some((n, v)) if !n.trim().is_empty() => Ok((n.trim().to_string(), v.trim().to_string())),
            _ => Err(IdentifyError::Usage(format!("--set {s}: expected NAME=VALUE"))),
        })
        .collect()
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
    let user_sets = parse_sets(&args.sets)?;
    let units = UnitOptions { counts_per_rev: args.counts_per_rev };
    let overview = scan::overview(&args.data, units)?;
    let starts = scan::part_starts(&args.data, units, &overview, args.max_gap, args.split_gaps)?;
    let ident_fmu = Fmu::load(args.dist.join("ServoIdentifier.fmu"))?;
    let plant_fmu = Fmu::load(args.dist.join("ServoPlant.fmu"))?;
    let sets = replay::identifier_sets(&user_sets, &[]);
    let identification = replay::identify(&args.data, units, &overview, &starts, &ident_fmu, &sets)?;
    let estimates = report::estimates(&identification);
    let setup = replay::ValidationSetup {
        plant_fmu: &plant_fmu,
        ident_fmu: &ident_fmu,
        ident_sets: &user_sets,
        u_max: identification.u_max,
        dac_bits: identification.dac_bits,
    };
    let fits = replay::validate(&args.data, units, &overview, &starts, &setup, &estimates)?;
    let run = report::Run { args, sets: &user_sets, overview: &overview, starts: &starts, identification: &identification, fits: &fits };
    let summary = report::summary(&run);
    if let Some(warning) = &summary.u_warning {
        log::warn!("{warning}");
    }
    write_all(&args.out, |dir| report::write(dir, &run, &summary, &plant_fmu))?;
    println!("{}", report::one_line(&summary));
    println!("wrote {}", args.out.display());
    Ok(())
}

/// Fills a temporary folder beside `out`, then puts it in `out`'s place (a previous `out`
/// is removed only then): a failed run leaves nothing, and no half-written folder.
fn write_all(out: &Path, fill: impl FnOnce(&Path) -> Result<(), IdentifyError>) -> Result<(), IdentifyError> {
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| IdentifyError::Io { path, source }
    };
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(io(&parent))?;
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "identify".into());
    let temp = tempfile::Builder::new().prefix(&format!(".{name}.")).tempdir_in(&parent).map_err(io(&parent))?;
    fill(temp.path())?;
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(io(out))?;
    }
    let kept = temp.keep();
    std::fs::rename(&kept, out).map_err(io(out))?;
    Ok(())
}
