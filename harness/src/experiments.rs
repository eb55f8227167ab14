//! The paper's experiment files, compiled into the binary (they also live in
//! `harness/experiments/`, where their relative FMU paths point into `dist/`).

use std::path::PathBuf;

use cosim_master::experiment::{Experiment, ExperimentError};

/// Every experiment `paper` runs, by name.
pub const PAPER: [(&str, &str); 6] = [
    ("identify", include_str!("../experiments/identify.toml")),
    ("disturbance", include_str!("../experiments/disturbance.toml")),
    ("tracking_true", include_str!("../experiments/tracking_true.toml")),
    ("tracking_ls", include_str!("../experiments/tracking_ls.toml")),
    ("tracking_proposed", include_str!("../experiments/tracking_proposed.toml")),
    ("identify_paper_gamma", include_str!("../experiments/identify_paper_gamma.toml")),
];

/// The experiments `ssp` writes by default: the identification and disturbance runs.
pub const SSP_DEFAULT: [(&str, &str); 2] = [PAPER[0], PAPER[1]];

/// The identification run, the default of a sweep.
pub const IDENTIFY: (&str, &str) = PAPER[0];

/// Where the experiment files live in the source tree.
pub fn dir() -> PathBuf {
    crate::package::workspace_root().join("harness").join("experiments")
}

/// The file an experiment of this module comes from.
pub fn path(name: &str) -> PathBuf {
    dir().join(format!("{name}.toml"))
}

/// Parses one compiled-in experiment, as if read from its file.
pub fn parse((name, text): (&str, &str)) -> Result<Experiment, ExperimentError> {
    Experiment::parse(text, &path(name))
}

/// Parses several.
pub fn parse_all(list: &[(&str, &str)]) -> Result<Vec<Experiment>, ExperimentError> {
    list.iter().map(|e| parse(*e)).collect()
}
