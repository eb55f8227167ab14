use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use harness::cli;

#[derive(Parser)]
#[command(name = "servo-harness", version, about = "FMI 2.0 co-simulation harness for the servo identification FMUs")]
struct Args {
    /// More log output (-v: FMU messages, -vv: debug).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Build both FMUs and write DIR/ServoIdentifier.fmu and DIR/ServoPlant.fmu (FMI 2.0), and
    /// DIR/fmi3/ServoIdentifier.fmu and DIR/fmi3/ServoPlant.fmu (FMI 3.0).
    Package {
        #[arg(long, default_value = "dist")]
        out: PathBuf,
        /// Package what is already built instead of running cargo.
        #[arg(long)]
        no_build: bool,
    },
    /// Print an FMU's variables and capabilities.
    Info { fmu: PathBuf },
    /// Run one experiment file, or an SSP archive (.ssp).
    Run {
        experiment: PathBuf,
        /// Output folder (default: results/<experiment name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Use this archive for an FMU of the experiment: NAME=PATH (repeatable).
        #[arg(long = "fmu", value_name = "NAME=PATH")]
        fmus: Vec<String>,
        #[command(flatten)]
        opts: cli::RunOptions,
    },
    /// Write SSP 1.0 archives (.ssp) of experiments: both FMUs, connections, parameter values.
    Ssp {
        /// Experiment files (default: the identification and disturbance experiments).
        experiments: Vec<PathBuf>,
        #[arg(long, default_value = "dist")]
        out: PathBuf,
        /// Where ServoPlant.fmu and ServoIdentifier.fmu are, for the default experiments.
        #[arg(long, default_value = "dist")]
        dist: PathBuf,
        /// Use this archive for an FMU of the experiments: NAME=PATH (repeatable).
        #[arg(long = "fmu", value_name = "NAME=PATH")]
        fmus: Vec<String>,
    },
    /// Package the FMUs, run the paper's experiments and write CSVs, figures and a summary.
    Paper {
        #[arg(long, default_value = "results/paper")]
        out: PathBuf,
        /// Where the FMUs are packaged.
        #[arg(long, default_value = "dist")]
        dist: PathBuf,
        /// Use the FMUs already in --dist instead of building and packaging them.
        #[arg(long)]
        no_build: bool,
        /// Worker threads (default: available cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Measure the identification run: model code called directly, the harness, and fmpy.
    Bench(harness::bench::BenchArgs),
    /// Run an experiment over many seeds, disturbances, gains and initial estimates, in parallel.
    Sweep(harness::sweep::SweepArgs),
    /// Join the outputs of `sweep --shard` runs into the summary a single run would give.
    Merge(harness::sweep::MergeArgs),
    /// Identify a servo from recorded closed-loop data (t, x, xd, optionally u) through the
    /// ServoIdentifier FMU; write estimates, their uncertainty, a validation fit and a
    /// calibrated ServoPlant.
    Identify(harness::identify::IdentifyArgs),
}

fn main() -> ExitCode {
    let args = Args::parse();
    cli::init_logging(args.verbose);
    // `run` executes in a worker process that this one supervises, so that an FMU that
    // crashes, exits or hangs is reported and the rows recorded so far are kept
    // (cosim_master::supervise).
    if let Cmd::Run { opts, .. } = &args.command
        && !opts.in_process
        && let Some(code) = cosim_master::supervise::supervise_run()
    {
        return code;
    }
    let result = match args.command {
        Cmd::Package { out, no_build } => cli::package(&out, !no_build),
        Cmd::Info { fmu } => cli::info(&fmu),
        Cmd::Run { experiment, out, fmus, opts } => cli::run_with(&experiment, out.as_deref(), &fmus, &opts),
        Cmd::Ssp { experiments, out, dist, fmus } => cli::ssp(&experiments, &out, &dist, &fmus),
        Cmd::Paper { out, dist, no_build, threads } => cli::paper(&out, &dist, !no_build, threads),
        Cmd::Bench(a) => harness::bench::main(&a),
        Cmd::Sweep(a) => harness::sweep::main(&a),
        Cmd::Merge(a) => harness::sweep::merge_main(&a),
        Cmd::Identify(a) => harness::identify::main(&a).map_err(|e| harness::error::CliError::Other(e.to_string())),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Causes not already in the message (dlopen's reason is only in libloading's source).
            let mut msg = e.to_string();
            let mut cause = std::error::Error::source(&e);
            while let Some(c) = cause {
                let text = c.to_string();
                if !msg.contains(&text) {
                    msg.push_str(": ");
                    msg.push_str(&text);
                }
                cause = c.source();
            }
            eprintln!("error: {msg}");
            ExitCode::FAILURE
        }
    }
}
