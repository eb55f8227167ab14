//! `servo-harness`: the commands that package this project's FMUs and reproduce the paper's
//! experiments with them, on the importer ([`fmi_importer`]) and the co-simulation master
//! ([`cosim_master`]).
//!
//! One module per command or concern: [`cli`] (`package`, `info`, `run`, `ssp`, `paper` and
//! logging), [`paper`], [`sweep`] (`sweep` and `merge`; [`shard`] and [`slurm`] say which runs a task does), [`bench`](mod@bench), [`package`],
//! [`identify`] (recorded bench data through the ServoIdentifier); their shared
//! parts: [`experiments`] (the paper's experiment files), [`out_dir`] (what `--out` may be), [`stats`], [`plot`], [`progress`] and
//! [`error`].

pub mod bench;
pub mod bench_latency;
pub mod bench_me;
pub mod bench_setup;
pub mod cli;
pub mod error;
pub mod experiments;
pub mod identify;
pub mod info_units;
pub mod out_dir;
pub mod package;
pub mod paper;
pub mod plot;
pub mod progress;
pub mod shard;
pub mod slurm;
pub mod stats;
pub mod sweep;
