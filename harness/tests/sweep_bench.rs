//! `sweep`, `merge` and `bench` (issue 6): merged shards give exactly the single run's summary,
//! shards are disjoint and cover the runs, results do not depend on the thread count, and the
//! bench runs and reports what it promises. No test asserts a timing.
//!
//! The FMUs are built from the current source and packaged once per run
//! (`common::servo_fmus`), so the tests never check a stale or missing build.

mod common;

use std::path::{Path, PathBuf};

use cosim_master::{Recording, RunConfig, StepPlan};
use harness::bench::{self, BenchOptions, FmpyMode};
use harness::sweep::{self, Shard, SweepOptions};
use servo_models::{ClosedLoop, IdentifierParams, PlantParams};

const SPEC: &str = r#"
experiment = "identify"
seed = 42
tail = 0.2

[conditions]
"plant.d" = [0.0, 0.5]
"ident.kp" = [18.0, 20.0]

[random]
"ident.ref_seed" = { int = [1, 1000000] }
"ident.gamma1_0" = { uniform = [13.0, 39.0] }
"ident.Gamma_gamma2" = { log_uniform = [200.0, 400.0] }
"ident.b_0" = { choice = [1.5, 3.0] }
"#;

fn opts(dist: &Path, out: &Path, runs: u64, threads: usize, shard: Option<Shard>) -> SweepOptions {
    SweepOptions {
        spec_text: SPEC.into(),
        spec_file: None,
        spec_base: PathBuf::from("."),
        runs,
        threads: Some(threads),
        shard,
        out: out.to_path_buf(),
        dist: dist.to_path_buf(),
        build: false,
        stop: Some(0.5),
        progress: false,
    }
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn merged_shards_equal_the_single_run_exactly() {
    let dist = common::servo_fmus();
    let tmp = tempfile::tempdir().unwrap();
    let runs = 11;
    let single = tmp.path().join("single");
    let whole = sweep::sweep(&opts(dist, &single, runs, 2, None)).unwrap();
    assert_eq!(whole.rows.len(), runs as usize);
    assert!(whole.rows.iter().all(|r| r.ok), "{:?}", whole.rows.iter().find(|r| !r.ok).map(|r| &r.message));
    for f in ["runs.csv", "summary.json", "summary.md", "sweep.png", "sweep.json"] {
        assert!(single.join(f).exists(), "{f} missing");
    }

    // Three shards, each on one thread, merged in a scrambled order.
    let mut dirs = Vec::new();
    for i in 1..=3 {
        let d = tmp.path().join(format!("shard{i}"));
        sweep::sweep(&opts(dist, &d, runs, 1, Some(Shard { index: i, count: 3 }))).unwrap();
        dirs.push(d);
    }
    dirs.swap(0, 2);
    let merged_dir = tmp.path().join("merged");
    let merged = sweep::merge(&dirs, &merged_dir, false).unwrap();
    assert_eq!(merged.summary, whole.summary);
    assert_eq!(read(&merged_dir.join("summary.json")), read(&single.join("summary.json")));
    assert_eq!(read(&merged_dir.join("summary.md")), read(&single.join("summary.md")));
    assert_eq!(read(&merged_dir.join("runs.csv")), read(&single.join("runs.csv")));

    // Four conditions, runs dealt in turn; every condition summarized.
    assert_eq!(whole.summary.conditions.len(), 4);
    for c in &whole.summary.conditions {
        assert_eq!(c.runs, if c.condition < 3 { 3 } else { 2 });
        assert_eq!(c.methods.len(), 2);
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let dist = common::servo_fmus();
    let tmp = tempfile::tempdir().unwrap();
    let a = sweep::sweep(&opts(dist, &tmp.path().join("t1"), 6, 1, None)).unwrap();
    let b = sweep::sweep(&opts(dist, &tmp.path().join("t3"), 6, 3, None)).unwrap();
    assert_eq!(a.rows, b.rows);
    assert_eq!(read(&tmp.path().join("t1/runs.csv")), read(&tmp.path().join("t3/runs.csv")));
    // The values set differ from run to run (the random axes are drawn per run).
    assert_ne!(a.rows[0].values, a.rows[4].values);
}

#[test]
fn shards_are_disjoint_and_cover_all_runs() {
    for runs in [0u64, 1, 2, 7, 10, 999, 1000] {
        for n in 1..=12u64 {
            let mut seen = vec![0u32; runs as usize];
            let mut prev_end = 0;
            for i in 1..=n {
                let r = Shard { index: i, count: n }.range(runs);
                assert_eq!(r.start, prev_end, "runs {runs}, shard {i}/{n}: not contiguous");
                prev_end = r.end;
                for k in r {
                    seen[k as usize] += 1;
                }
            }
            assert_eq!(prev_end, runs);
            assert!(seen.iter().all(|&c| c == 1), "runs {runs}, n {n}");
        }
    }
    assert_eq!("2/8".parse::<Shard>().unwrap(), Shard { index: 2, count: 8 });
    for bad in ["0/4", "5/4", "1/0", "3", "a/b", "1/"] {
        assert!(bad.parse::<Shard>().is_err(), "{bad}");
    }
}

#[test]
fn merge_refuses_overlaps_gaps_and_other_sweeps() {
    let dist = common::servo_fmus();
    let tmp = tempfile::tempdir().unwrap();
    let d = |name: &str| tmp.path().join(name);
    let runs = 4;
    sweep::sweep(&opts(dist, &d("a"), runs, 1, Some(Shard { index: 1, count: 2 }))).unwrap();
    sweep::sweep(&opts(dist, &d("b"), runs, 1, Some(Shard { index: 2, count: 2 }))).unwrap();

    let e = sweep::merge(&[d("a"), d("a")], &d("m1"), false).err().expect("overlap refused").to_string();
    assert!(e.contains("more than one shard"), "{e}");
    let e = sweep::merge(&[d("a")], &d("m2"), false).err().expect("gap refused").to_string();
    assert!(e.contains("missing"), "{e}");
    let partial = sweep::merge(&[d("a")], &d("m3"), true).unwrap();
    assert_eq!(partial.rows.len(), 2);

    // Another seed is another sweep.
    let mut other = opts(dist, &d("c"), runs, 1, Some(Shard { index: 2, count: 2 }));
    other.spec_text = SPEC.replace("seed = 42", "seed = 43");
    sweep::sweep(&other).unwrap();
    let e = sweep::merge(&[d("a"), d("c")], &d("m4"), false).err().expect("mixed sweeps refused").to_string();
    assert!(e.contains("another sweep"), "{e}");
    assert!(sweep::merge(&[d("a"), d("b")], &d("m5"), false).is_ok());
}

#[test]
fn merge_names_the_missing_shards() {
    let dist = common::servo_fmus();
    let tmp = tempfile::tempdir().unwrap();
    let d = |name: &str| tmp.path().join(name);
    let runs = 8;
    for (name, index, count) in [("q1", 1, 4), ("q2", 2, 4), ("q4", 4, 4), ("h1", 1, 2)] {
        sweep::sweep(&opts(dist, &d(name), runs, 1, Some(Shard { index, count }))).unwrap();
    }
    let refusal = |dirs: &[&str]| {
        let dirs: Vec<PathBuf> = dirs.iter().map(|n| d(n)).collect();
        sweep::merge(&dirs, &d("m"), false).err().expect("a gap is refused").to_string()
    };
    assert_eq!(refusal(&["q4", "q1"]), "shards 2, 3 of 4 are missing (runs 2-5: 4 of 8 runs); pass --allow-partial to merge anyway");
    assert_eq!(refusal(&["q1", "q2", "q4"]), "shard 3 of 4 is missing (runs 4-5: 2 of 8 runs); pass --allow-partial to merge anyway");
    // Shards of different counts: the runs are named instead.
    assert_eq!(refusal(&["h1", "q4"]), "2 of 8 runs are missing (runs 4-5); pass --allow-partial to merge anyway");
    assert!(!d("m").exists());
}

/// A sweep's folder appears whole: written beside its place and renamed there.
#[test]
fn the_output_folder_is_replaced_whole_or_not_at_all() {
    let dist = common::servo_fmus();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("shard-2");
    let o = opts(dist, &out, 4, 1, Some(Shard { index: 2, count: 2 }));
    sweep::sweep(&o).unwrap();
    let first = read(&out.join("runs.csv"));
    // A leftover temporary file of an older writer does not stop the replacement, and the
    // folder a writer killed while filling left beside it (`.shard-2.XXXX.tmp`) is removed.
    std::fs::write(out.join(".runs.csv.x1y2.tmp"), "half").unwrap();
    let killed = tmp.path().join(".shard-2.k1ll3d.tmp");
    std::fs::create_dir(&killed).unwrap();
    std::fs::write(killed.join("runs.csv"), "half a shard").unwrap();
    let other = tmp.path().join(".shard-22.0ther.tmp");
    std::fs::create_dir(&other).unwrap();
    sweep::sweep(&o).unwrap();
    assert!(!killed.exists(), "the killed writer's folder is still there");
    assert!(other.exists(), "a leftover of another folder (shard-22) was removed");
    std::fs::remove_dir(&other).unwrap();
    assert_eq!(read(&out.join("runs.csv")), first);
    let mut names: Vec<String> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    names.sort();
    assert_eq!(names, ["runs.csv", "summary.json", "summary.md", "sweep.json", "sweep.png"]);

    // A folder holding something a sweep does not write is left alone.
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let e = sweep::sweep(&o).err().expect("refused").to_string();
    assert_eq!(
        e,
        format!(
            "{} holds \"notes.txt\", which sweep does not write; not replacing the folder (move it away or choose another --out)",
            out.display()
        )
    );
    assert_eq!(read(&out.join("notes.txt")), "mine");
    assert_eq!(read(&out.join("runs.csv")), first);
    // So is a file where the folder would go.
    let file = tmp.path().join("shard-3");
    std::fs::write(&file, "x").unwrap();
    let e = sweep::sweep(&opts(dist, &file, 4, 1, None)).err().expect("refused").to_string();
    assert_eq!(e, format!("{} exists and is not a folder; not replacing it", file.display()));

    // A writer that fails half-way leaves the old folder as it was and nothing beside it.
    std::fs::remove_file(out.join("notes.txt")).unwrap();
    let outputs = harness::out_dir::Outputs::new("sweep", harness::out_dir::Kind::Owned, sweep::OUTPUT_FILES);
    let failed: Result<(), harness::out_dir::OutDirError> = harness::out_dir::replace(&out, &outputs, &[], |dir| {
        std::fs::write(dir.join("runs.csv"), "half a shard").unwrap();
        Err(harness::out_dir::OutDirError::Io { path: dir.to_path_buf(), source: std::io::Error::other("interrupted") })
    });
    assert!(failed.unwrap_err().to_string().ends_with(": interrupted"));
    assert_eq!(read(&out.join("runs.csv")), first);
    let mut beside: Vec<String> = std::fs::read_dir(tmp.path()).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    beside.sort();
    assert_eq!(beside, ["shard-2", "shard-3"]);
}

#[test]
fn bad_specifications_are_refused() {
    let base = PathBuf::from(".");
    for (spec, expect) in [
        ("[conditions]\n\"plant.d\" = []\n", "no values"),
        ("[random]\n\"plant.d\" = { uniform = [1.0, 0.0] }\n", "invalid range"),
        ("[random]\n\"plant.d\" = { log_uniform = [0.0, 1.0] }\n", "invalid range"),
        ("tail = 0.0\n", "tail"),
        ("[conditions]\n\"plant.d\" = [0.0]\n[random]\n\"plant.d\" = { int = [1, 2] }\n", "both"),
        ("unknown = 1\n", "unknown"),
    ] {
        let e = sweep::Spec::parse(spec, &base).err().unwrap_or_else(|| panic!("{spec} accepted")).to_string();
        assert!(e.contains(expect), "{spec}: {e}");
    }
    // A variable the FMU does not have is refused before any run, naming the line.
    let dist = common::servo_fmus();
    let tmp = tempfile::tempdir().unwrap();
    let mut o = opts(dist, &tmp.path().join("out"), 2, 1, None);
    o.spec_text = "tail = 0.1\n[random]\n\"plant.gama1\" = { uniform = [0.0, 1.0] }\n".into();
    let e = sweep::sweep(&o).err().expect("refused").to_string();
    assert_eq!(e, "the sweep specification:3: \"plant.gama1\": ServoPlant: no variable named \"gama1\" (did you mean \"gamma1\"?)");
    o.spec_text = "[conditions]\n\"ctrl.kp\" = [1.0]\n".into();
    let e = sweep::sweep(&o).err().expect("refused").to_string();
    assert_eq!(e, "the sweep specification:2: \"ctrl.kp\": the experiment has no unit \"ctrl\" (its units: plant, ident)");
    o.spec_text = "[conditions]\n'kp' = [1.0]\n".into();
    let e = sweep::sweep(&o).err().expect("refused").to_string();
    assert_eq!(e, "the sweep specification:2: \"kp\": expected UNIT.VARIABLE (e.g. \"plant.d\")");
    assert!(!tmp.path().join("out").exists());
}

/// The binary's sweep in `dir` with `extra` options.
fn sweep_command(dir: &Path, extra: &[&str]) -> std::process::Output {
    let d = common::servo_fmus().to_str().unwrap().to_string();
    let mut args = vec!["sweep", "--no-build", "--quiet", "--dist", &d, "--stop", "0.2", "--threads", "1"];
    args.extend_from_slice(extra);
    std::process::Command::new(env!("CARGO_BIN_EXE_servo-harness")).args(&args).current_dir(dir).output().unwrap()
}

#[test]
fn failed_runs_fail_the_sweep_with_the_first_reason() {
    let tmp = tempfile::tempdir().unwrap();
    // The identifier refuses ls_lambda = 2 when it is initialized: every run fails.
    std::fs::write(tmp.path().join("spec.toml"), "tail = 0.1\n[conditions]\n\"ident.ls_lambda\" = [2.0]\n").unwrap();
    let out = sweep_command(tmp.path(), &["--spec", "spec.toml", "--runs", "2", "--out", "bad"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    let first = "error: 2 of 2 runs failed (any failed run fails the sweep); the first, run 0 (ident.ls_lambda = 2) failed: ";
    assert!(stderr.starts_with(first) && stderr.contains("ls_lambda"), "{stderr}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("2 runs (2 failed)"));
    assert!(tmp.path().join("bad/runs.csv").is_file(), "the results are written all the same");
    // With a share the user accepts: a warning, status 0.
    let out = sweep_command(tmp.path(), &["--spec", "spec.toml", "--runs", "2", "--out", "bad", "--max-failed-share", "1"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.starts_with("warning: 2 of 2 runs failed (within --max-failed-share 1); the first, run 0 (ident.ls_lambda = 2) failed: "),
        "{stderr}"
    );
    // A misspelled name in the user's file: its file and line, before any run.
    std::fs::write(tmp.path().join("typo.toml"), "tail = 0.1\n\n[conditions]\n\"plant.gama1\" = [26.0]\n").unwrap();
    let out = sweep_command(tmp.path(), &["--spec", "typo.toml", "--runs", "2", "--out", "typo"]);
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "error: typo.toml:4: \"plant.gama1\": ServoPlant: no variable named \"gama1\" (did you mean \"gamma1\"?)\n"
    );
    assert!(!tmp.path().join("typo").exists());
    // merge judges the joined runs alike.
    for shard in ["1/2", "2/2"] {
        let out = format!("shard-{}", &shard[..1]);
        let args = ["--spec", "spec.toml", "--runs", "2", "--shard", shard, "--max-failed-share", "1", "--out", &out];
        assert!(sweep_command(tmp.path(), &args).status.success());
    }
    let merge = |extra: &[&str]| {
        let mut args = vec!["merge", "shard-1", "shard-2", "--out", "merged"];
        args.extend_from_slice(extra);
        std::process::Command::new(env!("CARGO_BIN_EXE_servo-harness")).args(&args).current_dir(tmp.path()).output().unwrap()
    };
    let out = merge(&[]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).starts_with(first), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(merge(&["--max-failed-share", "1"]).status.code(), Some(0));
    let out = sweep_command(tmp.path(), &["--runs", "0", "--out", "none"]);
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(String::from_utf8_lossy(&out.stderr), "error: --runs 0: a sweep needs at least one run\n");
    let out = sweep_command(tmp.path(), &["--runs", "2", "--max-failed-share", "2", "--out", "none"]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("\"2\": expected a share from 0 to 1"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!tmp.path().join("none").exists());
}

#[test]
fn the_example_specification_runs() {
    let spec = harness::package::workspace_root().join("harness/experiments/sweeps/disturbance_and_gain.toml");
    let tmp = tempfile::tempdir().unwrap();
    let out = sweep_command(tmp.path(), &["--spec", spec.to_str().unwrap(), "--runs", "4", "--out", "example"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value = serde_json::from_str(&read(&tmp.path().join("example/summary.json"))).unwrap();
    assert_eq!(summary["conditions"].as_array().unwrap().len(), 4, "the 2 x 2 grid");
    // `sweep --help` points at it.
    let help = std::process::Command::new(env!("CARGO_BIN_EXE_servo-harness")).args(["sweep", "--help"]).output().unwrap();
    assert!(String::from_utf8_lossy(&help.stdout).contains("harness/experiments/sweeps/disturbance_and_gain.toml"));
}

#[test]
fn bench_runs_and_reports_every_figure() {
    let dist = common::servo_fmus();
    let opts = BenchOptions {
        dist: dist.to_path_buf(),
        build: false,
        duration: 0.05,
        step: 1e-3,
        repeats: 2,
        fmpy: FmpyMode::Off,
        fmpy_repeats: 1,
        latency_steps: 20_000,
    };
    let r = bench::bench(&opts, |_| {}).unwrap();
    assert_eq!(r.steps, 50);
    for v in [
        r.direct_ns_per_step,
        r.harness_ns_per_step,
        r.direct_recorded_ns_per_step,
        r.harness_recorded_ns_per_step,
        r.harness_over_direct,
        r.identify_60s_wall_ms,
        r.load_ms,
    ] {
        assert!(v.is_finite() && v > 0.0, "{r:?}");
    }
    assert!(r.identify_60s_extrapolated);
    // loggingOn = fmi2True alone: warnings, errors and events only, and this run has none.
    assert!(r.logging_on.on_ns_per_step > 0.0 && r.logging_on.off_ns_per_step > 0.0, "{:?}", r.logging_on);
    assert_eq!(r.logging_on.messages_per_run, 0, "messages with loggingOn = fmi2True alone");
    assert!(r.direct_equals_harness, "the direct and harness paths ended in different states");
    assert_eq!(r.samples.direct.len(), 2);
    assert!(r.fmpy_ns_per_step.is_none() && r.fmpy_note.is_some());

    let json: serde_json::Value = serde_json::to_value(&r).unwrap();
    for key in [
        "direct_ns_per_step",
        "harness_ns_per_step",
        "fmpy_ns_per_step",
        "identify_60s_wall_ms",
        "harness_over_direct",
        "fmpy_over_harness",
    ] {
        assert!(json.get(key).is_some(), "{key} missing from the JSON");
    }
    assert!(json["fmpy_ns_per_step"].is_null());
    assert!(bench::report_text(&r).contains("harness / direct"));
    // What it was measured on: the processor's name (this CI runs on Linux), its cores.
    let cpu = json["machine"]["cpu"].as_str().unwrap_or_default();
    assert!(!cpu.is_empty() && json["machine"]["cores"].as_u64() >= Some(1), "{}", json["machine"]);
    assert!(bench::report_text(&r).contains(&format!("machine: {cpu}")));

    // The latency distributions: every unit's fmi2DoStep and the whole step, in order, and the
    // whole step at least as long as either unit's step in every percentile.
    assert_eq!(r.latency_steps, 20_000);
    for unit in ["plant", "identifier", "loop"] {
        let l = &json["step_latency_ns"][unit];
        let q: Vec<u64> =
            ["p50", "p99", "p999", "p9999", "max"].iter().map(|k| l[k].as_u64().unwrap_or_else(|| panic!("{unit}.{k}: {l}"))).collect();
        assert!(q[0] > 0 && q.windows(2).all(|w| w[0] <= w[1]), "{unit}: {q:?}");
    }
    let l = &r.step_latency_ns;
    assert!(l.whole_step.p50 >= l.plant.p50 && l.whole_step.p50 >= l.identifier.p50, "{l:?}");
    // The master with two trivial FMUs (the C test FMU is compiled by the bench).
    let m = r.master_overhead.as_ref().unwrap_or_else(|| panic!("{:?}", r.master_overhead_note));
    assert!(m.ns_per_step > 0.0 && m.samples.len() == 2 && m.loop_latency_ns.p50 > 0, "{m:?}");
    assert_eq!(m.over_direct, m.ns_per_step / r.direct_ns_per_step);
    assert!(bench::report_text(&r).contains("trivial pair"));

    // The plant as Model Exchange with each integrator, beside co-simulation, in both runs;
    // the ME paths integrate the same plant (RK4 at the communication step is the co-simulation
    // plant's own integrator, to rounding; dopri5 at 1e-6 within 1e-6 rad; Euler off by more).
    let me = r.model_exchange.as_ref().expect("the Model Exchange figures");
    for paths in [&me.plant_alone, &me.identification] {
        let names: Vec<&str> = paths.iter().map(|p| p.path.as_str()).collect();
        assert_eq!(names, ["co-simulation", "me euler", "me rk4", "me dopri5"]);
        assert!(paths.iter().all(|p| p.ns_per_point > 0.0 && p.samples.len() == 2), "{paths:?}");
        assert_eq!(paths[0].over_co_simulation, 1.0);
        let x = |i: usize| paths[i].final_x_true;
        assert!((x(2) - x(0)).abs() < 1e-12 && (x(3) - x(0)).abs() < 1e-6 && (x(1) - x(0)).abs() > 1e-9, "{paths:?}");
    }
    assert!(me.fmpy.is_empty() && me.fmpy_note.is_some());
    assert!(bench::report_text(&r).contains("me dopri5"));
    assert!(json["model_exchange"]["plant_alone"].is_array());

    // An interpreter without fmpy: reported as null with the reason, not an error.
    let no_fmpy = BenchOptions { fmpy: FmpyMode::Python(PathBuf::from("/nonexistent/python")), repeats: 1, ..opts };
    let r = bench::bench(&no_fmpy, |_| {}).unwrap();
    assert!(r.fmpy_ns_per_step.is_none());
    assert!(r.fmpy_note.unwrap().contains("cannot import fmpy"));
}

/// `ClosedLoop` driven as the servo-models tests drive it (`sample`, then `step`), over the
/// master's time grid, recording what the identify experiment records, in its order.
fn closed_loop_rows(mut cl: ClosedLoop, hs: &[f64]) -> Vec<[f64; 16]> {
    let mut rows = Vec::with_capacity(hs.len() + 1);
    let mut t = 0.0;
    for k in 0..=hs.len() {
        let o = *cl.sample();
        // The master records after propagating the connections, so the plant has u_k.
        cl.plant.set_u(o.u);
        let p = &cl.plant;
        let (x, x_true, v_true, u_applied) = (p.x_measured(), p.x_true(), p.v_true(), p.u_applied());
        let e = cl.ident.excitation();
        rows.push([
            t,
            x,
            x_true,
            v_true,
            u_applied,
            o.xd,
            o.u,
            o.xe,
            o.eps,
            o.gamma1_hat,
            o.gamma2_hat,
            o.b_hat,
            o.gamma1_ls,
            o.gamma2_ls,
            o.b_ls,
            e,
        ]);
        if let Some(&h) = hs.get(k) {
            cl.step(h).unwrap();
            t += h;
        }
    }
    rows
}

/// The first (row, column) where the recording and the rows differ in any bit.
fn first_difference(rec: &Recording, rows: &[[f64; 16]]) -> Option<(usize, &'static str, f64, f64)> {
    assert_eq!(rec.rows(), rows.len());
    let columns: Vec<(&'static str, usize)> =
        std::iter::once(("time", 0)).chain(bench::IDENTIFY_RECORD.iter().map(|c| (*c, rec.index(c).expect("recorded")))).collect();
    for (k, row) in rows.iter().enumerate() {
        for (j, (name, at)) in columns.iter().enumerate() {
            let (fmu, model) = (rec.row(k)[*at], row[j]);
            if fmu.to_bits() != model.to_bits() {
                return Some((k, name, fmu, model));
            }
        }
    }
    None
}

fn record_identify(plant: &fmi_importer::Fmu, ident: &fmi_importer::Fmu, stop: f64) -> Recording {
    let sys = bench::identify_system(plant, ident, &bench::IDENTIFY_RECORD).unwrap();
    let cfg = RunConfig { start: 0.0, stop, step: StepPlan::Fixed(1e-3), record_every: 1, ..RunConfig::default() };
    sys.run(cfg).unwrap()
}

/// The servo-models tests show the method's accuracy on `servo_models::ClosedLoop`; the same
/// 60 s identification run through the packaged FMUs, the importer and the master gives every
/// recorded value at every communication point bit for bit, so that accuracy is the FMUs'.
#[test]
fn the_model_loop_equals_the_fmus_through_the_master_bit_for_bit() {
    let (plant, ident, _) = bench::load_fmus(common::servo_fmus(), false).unwrap();
    let rec = record_identify(&plant, &ident, 60.0);
    let rows = closed_loop_rows(bench::direct_loop().unwrap(), &bench::time_grid(60.0, 1e-3));
    assert_eq!(rows.len(), 60_001);
    assert_eq!(first_difference(&rec, &rows), None);

    // Control: the last bit of one plant parameter on the model side is seen.
    let nudged = PlantParams { gamma1: f64::from_bits(26.0f64.to_bits() + 1), gamma2: 10.0, b: 3.0, ..PlantParams::default() };
    let ident_params = IdentifierParams { reference: 1, track: 0, ..IdentifierParams::default() };
    let other = closed_loop_rows(ClosedLoop::new(nudged, ident_params).unwrap(), &bench::time_grid(2.0, 1e-3));
    let short = record_identify(&plant, &ident, 2.0);
    assert!(first_difference(&short, &other).is_some(), "a changed gamma1 went unnoticed");
}

#[test]
fn the_direct_path_and_the_time_grid_match_the_master() {
    // 60 s in 1 ms steps: 60000 steps ending exactly at 60, and sizes that are the differences
    // of the master's communication points.
    let hs = bench::time_grid(60.0, 1e-3);
    assert_eq!(hs.len(), 60000);
    let mut t = 0.0;
    for (k, h) in hs.iter().enumerate() {
        let next = if k + 1 == hs.len() { 60.0 } else { (k + 1) as f64 * 1e-3 };
        assert_eq!((t + h).to_bits(), next.to_bits(), "step {k}");
        t = next;
    }
    // docs/performance.md: the filters' two-slot cache sees few distinct step sizes.
    let mut sizes: Vec<u64> = hs.iter().map(|h| h.to_bits()).collect();
    sizes.sort_unstable();
    sizes.dedup();
    let doc = std::fs::read_to_string(harness::package::workspace_root().join("docs/performance.md")).unwrap();
    let claim = format!("produces {} distinct step sizes in 60 000 steps", sizes.len());
    assert!(doc.split_whitespace().collect::<Vec<_>>().join(" ").contains(&claim), "docs/performance.md does not say {claim:?}");
    assert_eq!(bench::median(&[3.0, 1.0, 2.0]), 2.0);
    assert_eq!(bench::median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
}

/// The commands as a user types them (argument parsing included).
#[test]
fn the_commands_run_from_the_command_line() {
    let dist = common::servo_fmus();
    let exe = env!("CARGO_BIN_EXE_servo-harness");
    let tmp = tempfile::tempdir().unwrap();
    // Inside a Slurm job array, sweep would take its shard from the job's variables.
    let command = |args: &[&str]| {
        let mut c = std::process::Command::new(exe);
        c.args(args);
        for var in ["SLURM_ARRAY_TASK_ID", "SLURM_ARRAY_TASK_COUNT", "SLURM_ARRAY_TASK_MIN", "SLURM_ARRAY_TASK_MAX", "SLURM_CPUS_PER_TASK"]
        {
            c.env_remove(var);
        }
        c
    };
    let run = |args: &[&str]| {
        let out = command(args).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let d = dist.to_str().unwrap();
    let json = run(&["bench", "--no-build", "--dist", d, "--duration", "0.02", "--repeats", "1", "--no-fmpy", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(v["direct_ns_per_step"].as_f64().unwrap() > 0.0);
    assert!(v["harness_ns_per_step"].as_f64().unwrap() > 0.0);
    assert!(v["identify_60s_wall_ms"].as_f64().unwrap() > 0.0);
    assert!(v["fmpy_ns_per_step"].is_null());
    let table = run(&["bench", "--no-build", "--dist", d, "--duration", "0.02", "--repeats", "1", "--no-fmpy"]);
    assert!(table.contains("harness / direct"), "{table}");

    let p = |name: &str| tmp.path().join(name).to_string_lossy().into_owned();
    let sweep = |extra: &[&str]| {
        let mut args = vec!["sweep", "--no-build", "--dist", d, "--runs", "5", "--stop", "0.2", "--quiet"];
        args.extend_from_slice(extra);
        run(&args)
    };
    sweep(&["--out", &p("all"), "--threads", "2"]);
    sweep(&["--out", &p("s1"), "--shard", "1/2"]);
    sweep(&["--out", &p("s2"), "--shard", "2/2"]);
    let merged = run(&["merge", &p("s2"), &p("s1"), "--out", &p("merged")]);
    assert!(merged.contains("5 runs"), "{merged}");
    assert_eq!(read(&tmp.path().join("merged/summary.json")), read(&tmp.path().join("all/summary.json")));
    let bad = command(&["sweep", "--shard", "3/2"]).output().unwrap();
    assert!(!bad.status.success());

    // In a job array task without --shard: the task's slice, on SLURM_CPUS_PER_TASK threads.
    let array_task = |id: &str, count: &str, out: &str| {
        let mut c = command(&["sweep", "--no-build", "--dist", d, "--runs", "5", "--stop", "0.2", "--quiet", "--out", out]);
        c.envs([("SLURM_ARRAY_TASK_ID", id), ("SLURM_ARRAY_TASK_COUNT", count), ("SLURM_ARRAY_TASK_MIN", "1")]);
        c.envs([("SLURM_ARRAY_TASK_MAX", count), ("SLURM_CPUS_PER_TASK", "1")]);
        c.output().unwrap()
    };
    let task = array_task("2", "2", &p("task2"));
    assert!(task.status.success(), "{}", String::from_utf8_lossy(&task.stderr));
    assert!(String::from_utf8_lossy(&task.stdout).contains("sweep: shard 2 of 2 (runs 2-4 of 5) for SLURM_ARRAY_TASK_ID=2"));
    let meta: serde_json::Value = serde_json::from_str(&read(&tmp.path().join("task2/sweep.json"))).unwrap();
    assert_eq!(meta["shard"], serde_json::json!({"index": 2, "count": 2}));
    assert_eq!(meta["threads"], 1);
    assert_eq!(read(&tmp.path().join("task2/runs.csv")), read(&tmp.path().join("s2/runs.csv")));
    let refused = array_task("3", "2", &p("task3"));
    assert!(!refused.status.success());
    assert_eq!(
        String::from_utf8_lossy(&refused.stderr),
        "error: SLURM_ARRAY_TASK_ID=3 is outside the array SLURM_ARRAY_TASK_MIN=1 .. SLURM_ARRAY_TASK_MAX=2\n"
    );
    assert!(!tmp.path().join("task3").exists());
}
