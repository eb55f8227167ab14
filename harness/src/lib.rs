//! The servo harness: an FMI 2.0 co-simulation importer and master, and the commands that
//! package this project's FMUs and reproduce the paper's experiments with them.

pub mod bench;
pub mod cli;
pub mod experiment;
pub mod fsutil;
pub mod identify;
pub mod import;
pub mod info_units;
pub mod master;
pub mod package;
pub mod paper;
pub mod plot;
pub mod ssp;
pub mod supervise;
pub mod sweep;
