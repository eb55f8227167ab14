//! One path of `bench`, run once, for instruction counts under callgrind:
//!
//! ```text
//! cargo build --release -p harness --example loop_cost
//! valgrind --tool=callgrind --toggle-collect='harness::bench::run_direct' \
//!     target/release/examples/loop_cost direct 60
//! valgrind --tool=callgrind --toggle-collect='cosim_master::run::Loop::communication_points' \
//!     target/release/examples/loop_cost harness 60
//! ```
//!
//! Paths: `direct`, `direct-recorded` (`servo_models::ClosedLoop`), `harness`,
//! `harness-recorded` (the packaged FMUs of `dist/` through the importer and the master), each
//! the same run as `bench`'s, over the given simulated seconds (default 60) at 1 ms steps;
//! `master`: the master with two trivial FMUs (`bench`'s `master_overhead`, the C test FMU
//! compiled with `cc`).
//! The toggles count the loop alone, not loading the archives.

use std::path::Path;

use harness::bench;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.first().map(String::as_str).unwrap_or("harness");
    let duration: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(60.0);
    let h = 1e-3;
    let hs = bench::time_grid(duration, h);
    let finals = match path {
        "direct" | "direct-recorded" => bench::run_direct(&hs, path == "direct-recorded")?.1,
        "harness" | "harness-recorded" => {
            let (plant, ident, _) = bench::load_fmus(Path::new("dist"), false)?;
            bench::run_harness(&plant, &ident, duration, h, path == "harness-recorded")?.2
        }
        "master" => {
            let dir = tempfile::tempdir()?;
            let gain = fmi_importer::Fmu::load(harness::bench_latency::build_gain_fmu(dir.path())?)?;
            harness::bench_latency::run_unrecorded(harness::bench_latency::trivial_system(&gain)?, duration, h)?;
            [f64::NAN; 8]
        }
        other => return Err(format!("unknown path {other:?}: direct, direct-recorded, harness, harness-recorded or master").into()),
    };
    println!("{path}: {} steps, final state {finals:?}", hs.len());
    Ok(())
}
