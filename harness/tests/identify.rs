//! `servo-harness identify`: bad data refused with file, line and column and nothing left
//! behind; the replay through the FMU equals the identifier running in the loop; the bench
//! runs of tests/data identified, validated and handed back as a calibrated plant.

mod common;

use std::path::{Path, PathBuf};

use fmi_importer::Fmu;
use harness::identify::{self, IdentifyArgs, IdentifyError};
use servo_models::{ClosedLoop, IdentifierParams, PlantParams};

fn data(name: &str) -> PathBuf {
    harness::package::workspace_root().join("tests/data").join(name)
}

fn args(file: &Path, out: &Path, sets: &[&str]) -> IdentifyArgs {
    IdentifyArgs {
        sets: sets.iter().map(|s| s.to_string()).collect(),
        counts_per_rev: Some(10000.0),
        ..IdentifyArgs::new(file, out, common::servo_fmus())
    }
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn number(v: &serde_json::Value, path: &str) -> f64 {
    path.split('.').fold(v, |v, key| &v[key]).as_f64().unwrap_or_else(|| panic!("{path} is not a number"))
}

fn run(file: &Path, sets: &[&str]) -> (tempfile::TempDir, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    identify::main(&args(file, &out, sets)).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    let s = summary(&out);
    (dir, s)
}

#[test]
fn bad_files_are_refused_with_file_line_and_column_and_leave_nothing() {
    let cases = [
        ("empty.csv", "empty.csv:1: empty file (no header line)"),
        ("header_only.csv", "header_only.csv:2: 0 data rows: at least 2 are needed"),
        (
            "missing_column.csv",
            "missing_column.csv:1: column xd: missing (the header needs t, x and xd; --columns t=NAME,x=NAME,xd=NAME names others); \
             the header, read as comma-separated, is \"t [s]\", \"x [rad]\"",
        ),
        (
            "duplicate_column.csv",
            "duplicate_column.csv:1: column x [deg]: duplicate column x (also column 2); the header, read as comma-separated, is \
             \"t [s]\", \"x [rad]\", \"xd [rad]\", \"x [deg]\"",
        ),
        ("non_numeric.csv", "non_numeric.csv:5: column xd [rad]: \"high\" is not a number"),
        ("nan.csv", "nan.csv:5: column x [rad]: NaN is not finite"),
        ("inf.csv", "inf.csv:5: column xd [rad]: inf is not finite"),
        ("backwards.csv", "backwards.csv:5: column t [s]: time goes backwards (t = 0.0015 s after 0.002 s)"),
        ("standing_still.csv", "standing_still.csv:5: column t [s]: time stands still"),
        (
            "unknown_unit.csv",
            "unknown_unit.csv:1: column x [grad]: unknown unit [grad] (rad, deg, counts); the header, read as comma-separated, is \
             \"t [s]\", \"x [grad]\", \"xd [rad]\"",
        ),
        ("ragged.csv", "ragged.csv:5: column xd [rad]: missing cell (2 cells where the header has 3)"),
        ("gap.csv", "gap.csv:52: column t [s]: gap of 0.451000 s after t = 0.049 s, more than --max-gap 10 times"),
    ];
    for (file, expected) in cases {
        let parent = tempfile::tempdir().unwrap();
        let out = parent.path().join("out");
        let err = identify::main(&args(&data(&format!("bad/{file}")), &out, &[])).expect_err(file);
        assert!(matches!(err, IdentifyError::Data(_)), "{file}: {err}");
        assert!(err.to_string().contains(expected), "{file}: {err}");
        assert_eq!(std::fs::read_dir(parent.path()).unwrap().count(), 0, "{file}: something was left behind");
    }
}

#[test]
fn a_failure_after_the_checks_leaves_the_previous_output_and_no_temporary_folder() {
    let parent = tempfile::tempdir().unwrap();
    let out = parent.path().join("out");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("summary.json"), "previous run").unwrap();
    // The data is fine; the identifier refuses the parameter at initialization.
    let err = identify::main(&args(&data("bench/nominal.csv"), &out, &["ls_lambda=2"])).expect_err("ls_lambda = 2");
    assert!(err.to_string().contains("ls_lambda"), "{err}");
    let left: Vec<_> = std::fs::read_dir(parent.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, ["out"]);
    assert_eq!(std::fs::read_to_string(out.join("summary.json")).unwrap(), "previous run");
}

/// Writes the loop's run (the ServoPlant and ServoIdentifier models with their defaults) as
/// a bench log, and returns the outputs at its last point.
fn simulated_bench(path: &Path, seconds: f64) -> servo_models::IdentifierOutputs {
    let mut cl = ClosedLoop::new(PlantParams::default(), IdentifierParams::default()).unwrap();
    let mut csv = String::from("t,x,xd\n");
    let steps = (seconds * 1000.0).round() as usize;
    for k in 0..=steps {
        let o = *cl.sample();
        csv.push_str(&format!("{:?},{:?},{:?}\n", cl.time(), cl.plant.x_measured(), o.xd));
        if k < steps {
            cl.step(1e-3).unwrap();
        }
    }
    std::fs::write(path, csv).unwrap();
    *cl.sample()
}

#[test]
fn replaying_the_loop_through_the_fmu_gives_the_identifier_s_own_estimates() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("loop.csv");
    let last = simulated_bench(&file, 10.0);
    let (_out, s) = run(&file, &[]);
    let pairs = [
        ("ls.last.gamma1", last.gamma1_ls),
        ("ls.last.gamma2", last.gamma2_ls),
        ("ls.last.b", last.b_ls),
        ("proposed.last.gamma1", last.gamma1_hat),
        ("proposed.last.gamma2", last.gamma2_hat),
        ("proposed.last.b", last.b_hat),
        ("ls.std.gamma1", last.gamma1_ls_std),
        ("ls.std.b", last.b_ls_std),
    ];
    for (path, expected) in pairs {
        let got = number(&s, path);
        // Not bit for bit: the steps are differences of the printed times, not exactly 1 ms.
        assert!((got - expected).abs() <= 1e-9 * expected.abs(), "{path}: {got} vs the loop's {expected}");
    }
    assert_eq!(s["u_mismatch"], serde_json::Value::Null, "no u column, no check");
    // Without a u column the residuals are correlated with the simulated command.
    assert_eq!(s["residuals"]["u"], "simulated");
}

#[test]
fn the_nominal_bench_run_is_identified_validated_and_handed_back() {
    let (dir, s) = run(&data("bench/nominal.csv"), &[]);
    let out = dir.path().join("out");
    let truth = [("gamma1", 26.0), ("gamma2", 10.0), ("b", 3.0)];
    for estimator in ["ls", "proposed"] {
        for (name, value) in truth {
            let got = number(&s, &format!("{estimator}.{name}"));
            assert!((got / value - 1.0).abs() < 0.05, "{estimator} {name} = {got}, truth {value}");
        }
        assert!(number(&s, &format!("{estimator}.fit.percent")) > 95.0, "{estimator} fit");
    }
    assert!(number(&s, "u_mismatch") < 0.01, "the bench's loop is the identifier's");
    assert_eq!(s["excitation"]["rich_enough"], true);
    let files =
        ["summary.md", "estimates.png", "validation.png", "identified.ssv", "ServoPlant-identified.fmu", "fmi3/ServoPlant-identified.fmu"];
    for file in files {
        assert!(out.join(file).metadata().unwrap().len() > 0, "{file}");
    }
    // The calibrated plants of both versions: their start values and what their binary uses are
    // the chosen estimates.
    let chosen = s["chosen"].as_str().unwrap().to_string();
    let ssv = std::fs::read_to_string(out.join("identified.ssv")).unwrap();
    for (archive, version) in [("ServoPlant-identified.fmu", "2.0"), ("fmi3/ServoPlant-identified.fmu", "3.0")] {
        let plant = Fmu::load(out.join(archive)).unwrap();
        assert_eq!(plant.model_description().fmi_version, version, "{archive}");
        let mut inst = plant.instantiate("plant").unwrap();
        inst.setup_experiment(None, 0.0, None).unwrap();
        inst.enter_initialization_mode().unwrap();
        for (name, _) in truth {
            let value = number(&s, &format!("{chosen}.{name}"));
            assert_eq!(inst.get_real(plant.real(name).unwrap()).unwrap(), value, "{name} in the binary of {archive}");
            assert!(ssv.contains(&format!("name=\"{name}\"><ssv:Real value=\"{value:?}\"")), "{name} in the ssv");
        }
    }
    let n = |path: &str| number(&s, path);
    test_fmus::assert_documented(
        "docs/identify.md",
        &format!(
            "| `nominal.csv` | armature 0.5 ms, Coulomb 0.3 rad/s2, noise 1 count | {:.2} / {:.2} / {:.3} | {:.2} / {:.2} / {:.3} | {:.1} / {:.1} % |",
            n("ls.gamma1"),
            n("ls.gamma2"),
            n("ls.b"),
            n("proposed.gamma1"),
            n("proposed.gamma2"),
            n("proposed.b"),
            n("ls.fit.percent"),
            n("proposed.fit.percent")
        ),
    );
    let std = format!("({:.3}, {:.3}, {:.3} there)", n("ls.std.gamma1"), n("ls.std.gamma2"), n("ls.std.b"));
    test_fmus::assert_documented("docs/identify.md", &std);
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("LS standard deviation") && md.contains("| LS |") && md.contains("fit"), "{md}");
    // The command it names gives these results again: the options that change them included.
    let a = args(&data("bench/nominal.csv"), &out, &[]);
    assert!(md.contains(&format!("Run: `servo-harness {}`", a.command_line())), "{md}");
    assert!(a.command_line().contains("--counts-per-rev 10000"), "{}", a.command_line());
}

#[test]
fn units_in_degrees_and_counts_give_the_same_estimates() {
    let dir = tempfile::tempdir().unwrap();
    let counts = std::fs::read_to_string(data("bench/nominal.csv")).unwrap();
    let mut deg = String::from("t [ms],x [deg],xd [rad],u [V]\n");
    for line in counts.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let t: f64 = c[0].parse().unwrap();
        let x: f64 = c[1].parse().unwrap();
        deg.push_str(&format!("{:?},{:?},{},{}\n", t * 1e3, x * 360.0 / 10000.0, c[2], c[3]));
    }
    let file = dir.path().join("deg.csv");
    std::fs::write(&file, deg).unwrap();
    let (_a, in_counts) = run(&data("bench/nominal.csv"), &[]);
    let (deg_dir, in_deg) = run(&file, &[]);
    for path in ["ls.gamma1", "ls.b", "proposed.gamma2", "ls.fit.percent"] {
        let (a, b) = (number(&in_counts, path), number(&in_deg, path));
        assert!((a - b).abs() <= 1e-6 * a.abs(), "{path}: {a} in counts, {b} in degrees");
    }
    // The calibrated plant carries the log's encoder; without counts, ideal sensing (what the
    // validation simulated). --counts-per-rev without a column in counts is said to do nothing.
    assert_eq!((&in_counts["counts_per_rev"], &in_deg["counts_per_rev"]), (&serde_json::json!(10000), &serde_json::json!(0)));
    let unused = format!("--counts-per-rev 10000: no column of {} is in [counts]; the option changes nothing", file.display());
    assert_eq!(in_deg["warnings"], serde_json::json!([unused]));
    assert_eq!(in_counts["warnings"], serde_json::json!([]));
    let plant = Fmu::load(deg_dir.path().join("out/ServoPlant-identified.fmu")).unwrap();
    assert_eq!(plant.variable("counts_per_rev").unwrap().1.start(), Some(fmi_description::StartValue::Integer(0)));
}

#[test]
fn gaps_are_refused_or_identified_in_parts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let err = identify::main(&args(&data("bench/gaps.csv"), &out, &[])).expect_err("gaps");
    assert!(err.to_string().contains("gaps.csv:6005: column t [s]: gap of 0.4"), "{err}");
    let mut split = args(&data("bench/gaps.csv"), &out, &[]);
    split.split_gaps = true;
    identify::main(&split).unwrap();
    let s = summary(&out);
    let starts: Vec<f64> = s["data"]["part_starts"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(starts.len(), 3, "{starts:?}");
    assert!((6.4..6.41).contains(&starts[1]) && (13.4..13.41).contains(&starts[2]), "{starts:?}");
    assert!(number(&s, "data.tail_start") > starts[2], "the tail is in the last part");
    test_fmus::assert_documented("docs/identify.md", &format!("too short for LS to settle (`gamma1` {:.1})", number(&s, "ls.gamma1")));
}

/// The estimates and fits of one row of docs/identify.md's table of the bench logs, as the
/// table prints them (`, d ...` after each estimator's values when the bias is estimated).
fn table_cells(s: &serde_json::Value) -> String {
    let n = |path: &str| number(s, path);
    let values = |e: &str| {
        let d = s[e].get("d").map(|_| format!(", d {:.3}", n(&format!("{e}.d")))).unwrap_or_default();
        format!("{:.2} / {:.2} / {:.3}{d}", n(&format!("{e}.gamma1")), n(&format!("{e}.gamma2")), n(&format!("{e}.b")))
    };
    format!("| {} | {} | {:.1} / {:.1} % |", values("ls"), values("proposed"), n("ls.fit.percent"), n("proposed.fit.percent"))
}

#[test]
fn unmodelled_dynamics_are_what_the_table_says() {
    let (_a, s) = run(&data("bench/unmodelled.csv"), &[]);
    let row = format!("| `unmodelled.csv` | armature 5 ms, Coulomb 3 rad/s2, noise 3 counts {}", table_cells(&s));
    test_fmus::assert_documented("docs/identify.md", &row);
}

#[test]
fn the_disturbance_needs_the_bias_parameter() {
    let (_a, plain) = run(&data("bench/disturbed.csv"), &[]);
    let (_b, bias) = run(&data("bench/disturbed.csv"), &["bias=true"]);
    for estimator in ["ls", "proposed"] {
        let (without, with) = (number(&plain, &format!("{estimator}.fit.percent")), number(&bias, &format!("{estimator}.fit.percent")));
        assert!(with > without + 5.0, "{estimator}: fit {without} % without bias, {with} % with");
        let d = number(&bias, &format!("{estimator}.d"));
        assert!((d - 0.5).abs() < 0.05, "{estimator} d = {d}");
    }
    assert!(plain["ls"].get("d").is_none(), "no d without bias");
    let rows = [
        format!("| `disturbed.csv` | as nominal, plus d = 0.5 rad/s2 {}", table_cells(&plain)),
        format!("| `disturbed.csv`, `--set bias=true` | {}", table_cells(&bias)),
    ];
    for row in rows {
        test_fmus::assert_documented("docs/identify.md", &row);
    }
}

#[test]
fn gains_other_than_the_bench_s_are_refused_unless_forced() {
    // The control: with the bench's own gains (found) the commands match and nothing is said.
    let (_n, nominal) = run(&data("bench/nominal.csv"), &[]);
    assert!(number(&nominal, "u_mismatch") < 0.05 && nominal["u_warning"].is_null(), "{}", nominal["u_warning"]);
    let dir = tempfile::tempdir().unwrap();
    let mut a = args(&data("bench/nominal.csv"), &dir.path().join("out"), &["kp=25"]);
    let e = refusal(&a);
    assert!(
        e.starts_with("no loop of the identifier's form matches the recorded u within 5 % RMS: the best, u = kp (xd - x) - kd v"),
        "{e}"
    );
    assert!(e.contains(", kp = 25.0000 (set), kd = "), "{e}");
    a.force = true;
    identify::main(&a).unwrap();
    let s = summary(&a.out);
    assert!(number(&s, "u_mismatch") > 0.05);
    let warning = s["u_warning"].as_str().unwrap();
    assert!(warning.contains("its PD loop is not the bench's") && warning.contains("--set"), "{warning}");
    assert_eq!(s["unreliable"], true);
}

/// The first `rows` rows of nominal.csv with `u` replaced by `u(row index, t, u of the rows)`.
fn with_u(path: &Path, rows: usize, u: impl Fn(usize, f64, &[f64]) -> f64) {
    let text = std::fs::read_to_string(data("bench/nominal.csv")).unwrap();
    let lines: Vec<&str> = text.lines().skip(1).take(rows + 1).collect();
    let us: Vec<f64> = lines.iter().map(|l| l.rsplit(',').next().unwrap().parse().unwrap()).collect();
    let mut out = String::from("t [s],x [counts],xd [rad],u [V]\n");
    for (k, line) in lines.iter().take(rows).enumerate() {
        let c: Vec<&str> = line.split(',').collect();
        let t: f64 = c[0].parse().unwrap();
        out.push_str(&format!("{},{},{},{:.6}\n", c[0], c[1], c[2], u(k, t, &us)));
    }
    std::fs::write(path, out).unwrap();
}

fn fitted_loop(file: &Path) -> Result<identify::bench_loop::FoundLoop, String> {
    let units = identify::data::ReadOptions { counts_per_rev: Some(10000.0), ..Default::default() };
    let overview = identify::scan::overview(file, &units).unwrap();
    let starts = identify::scan::part_starts(file, &units, &overview, 10.0, false).unwrap();
    let settings = identify::bench_loop::LoopSettings {
        filter_a1: 1100.0,
        filter_a0: 300000.0,
        u_max: 5.0,
        dac_bits: 12,
        u_delay: None,
        kp: None,
        kd: None,
    };
    identify::bench_loop::fit(file, &units, &overview, &starts, &settings).unwrap().expect("a u column")
}

#[test]
fn the_bench_s_loop_is_found_from_the_recorded_u() {
    // nominal.csv was made with kp = 20, kd = 1.3 and one sample of delay.
    let found = fitted_loop(&data("bench/nominal.csv")).unwrap();
    assert_eq!(found.u_delay, 1);
    assert!((found.kp / 20.0 - 1.0).abs() < 1e-3 && (found.kd / 1.3 - 1.0).abs() < 1e-3, "{found:?}");
    assert!(found.mismatch < 0.01, "{found:?}");
    // The same bench applying the command computed from the same sample: row k carries what
    // row k + 1 recorded.
    let dir = tempfile::tempdir().unwrap();
    let same = dir.path().join("same_sample.csv");
    with_u(&same, 6000, |k, _, us| us[k + 1]);
    let found = fitted_loop(&same).unwrap();
    assert_eq!(found.u_delay, 0, "{found:?}");
    assert!((found.kp / 20.0 - 1.0).abs() < 1e-3 && (found.kd / 1.3 - 1.0).abs() < 1e-3, "{found:?}");
    // Two samples of delay: found, and refused as a delay the identifier does not model.
    let two = dir.path().join("two_samples.csv");
    with_u(&two, 6000, |k, _, us| if k == 0 { 0.0 } else { us[k - 1] });
    assert_eq!(fitted_loop(&two).unwrap().u_delay, 2);
    let e = refusal(&args(&two, &dir.path().join("out"), &[]));
    assert!(e.starts_with("the recorded u is the PD law with u_delay = 2 (kp = 20.0"), "{e}");
    // A u unrelated to the loop is refused with the reason.
    let unrelated = dir.path().join("unrelated.csv");
    with_u(&unrelated, 3000, |_, t, _| 4.0 * (37.0 * t).sin());
    let e = refusal(&args(&unrelated, &dir.path().join("out"), &[]));
    assert!(
        e.starts_with(
            "no loop of the identifier's form matches the recorded u within 5 % RMS: the best, u = kp (xd - x) - kd v with u_delay = "
        ),
        "{e}"
    );
    assert!(
        e.contains("the bench's loop is not a PD law on the identifier's filtered velocity, or u is not the voltage it applied"),
        "{e}"
    );
}

#[test]
fn data_that_cannot_give_a_result_is_refused_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let zeros = dir.path().join("zeros.csv");
    std::fs::write(&zeros, "t,x,xd\n0,0,0\n0.001,0,0\n").unwrap();
    let e = refusal(&args(&zeros, &dir.path().join("out"), &[]));
    assert_eq!(e, format!("{}: 2 samples, too few to identify from (at least 100) (--force writes the results anyway)", zeros.display()));
    let still = dir.path().join("still.csv");
    let rows: String = (0..500).map(|k| format!("{:.3},0.25,0.3\n", k as f64 * 1e-3)).collect();
    std::fs::write(&still, format!("t,x,xd\n{rows}")).unwrap();
    let mut a = args(&still, &dir.path().join("out"), &[]);
    let e = refusal(&a);
    assert_eq!(
        e,
        format!(
            "{}: x is 0.25 rad in every one of the 500 samples: a servo that does not move tells nothing of its dynamics (--force writes \
             the results anyway)",
            still.display()
        )
    );
    // Forced, the results are written and marked unreliable (the control: nominal.csv's are not).
    a.force = true;
    identify::main(&a).unwrap();
    let s = summary(&a.out);
    assert_eq!(s["unreliable"], true);
    let ssv = std::fs::read_to_string(a.out.join("identified.ssv")).unwrap();
    assert!(ssv.contains("name=\"identified-unreliable\"") && ssv.contains("<!-- UNRELIABLE"), "{ssv}");
    let md = std::fs::read_to_string(a.out.join("summary.md")).unwrap();
    assert!(md.contains("**UNRELIABLE: written with --force although** "), "{md}");
    // An excitation far below the threshold asked for: refused (the control below: the
    // default threshold lets nominal.csv through).
    let mut a = args(&data("bench/nominal.csv"), &dir.path().join("poor"), &[]);
    a.min_excitation = 1.0;
    let e = refusal(&a);
    assert!(e.starts_with("the excitation averages "), "{e}");
    assert!(e.contains(" over the tail, less than 0.1 of the threshold 1e0: the data does not determine the parameters"), "{e}");
    let (dir_n, nominal) = run(&data("bench/nominal.csv"), &[]);
    assert_eq!(nominal["unreliable"], false);
    let ssv = std::fs::read_to_string(dir_n.path().join("out/identified.ssv")).unwrap();
    assert!(ssv.contains("name=\"identified\"") && !ssv.contains("UNRELIABLE"), "{ssv}");
}

/// The error of `identify` with these arguments, and that nothing was written.
fn refusal(a: &IdentifyArgs) -> String {
    let e = identify::main(a).expect_err("refused").to_string();
    assert!(!a.out.exists(), "{}: written although refused", a.out.display());
    e
}

#[test]
fn settings_the_replay_fixes_and_unknown_names_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let file = data("bench/nominal.csv");
    let cases = [
        (
            "reference=1",
            "--set reference=1: reference cannot be set: the replay feeds the recorded xd to the identifier as its external reference \
             (reference = 0)",
        ),
        ("track=1", "--set track=1: track cannot be set: the replay identifies the recorded loop as it ran, without tracking (track = 0)"),
        ("kpp=20", "--set kpp=20: ServoIdentifier: no variable named \"kpp\" (did you mean \"kp\"?)"),
    ];
    for (set, message) in cases {
        assert_eq!(refusal(&args(&file, &out, &[set])), message);
    }
}

#[test]
fn a_wrong_encoder_resolution_gives_no_physical_plant_and_is_refused_unless_forced() {
    let dir = tempfile::tempdir().unwrap();
    let mut a = args(&data("bench/nominal.csv"), &dir.path().join("out"), &[]);
    a.counts_per_rev = Some(4096.0);
    // The positions scaled wrongly, the recorded u is no PD law of them: refused first.
    let e = refusal(&a);
    assert!(e.starts_with("no loop of the identifier's form matches the recorded u within 5 % RMS"), "{e}");
    assert!(e.contains("the units of x and xd (--counts-per-rev)"), "{e}");
    a.force = true;
    identify::main(&a).unwrap();
    let s = summary(&a.out);
    assert_eq!(s["warnings"][0].as_str().unwrap(), e.trim_end_matches(" (--force writes the results anyway)"));
    let e = s["warnings"][1].as_str().unwrap();
    assert!(e.starts_with("the estimates are not a physical plant: proposed gamma1 = -"), "{e}");
    assert!(e.contains(", LS gamma1 = -"), "{e}");
    assert!(e.ends_with(" < 0; check --counts-per-rev and the units of x and xd"), "{e}");
    assert_eq!(s["counts_per_rev"], 4096, "the plant carries the encoder given");
}

/// nominal.csv with `x` in degrees under the header `header`.
fn in_degrees(path: &Path, header: &str) {
    let counts = std::fs::read_to_string(data("bench/nominal.csv")).unwrap();
    let mut deg = format!("{header}\n");
    for line in counts.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let x: f64 = c[1].parse().unwrap();
        deg.push_str(&format!("{},{:?},{},{}\n", c[0], x * 360.0 / 10000.0, c[2], c[3]));
    }
    std::fs::write(path, deg).unwrap();
}

#[test]
fn degrees_without_a_unit_label_are_refused_before_the_replay() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("deg.csv");
    in_degrees(&file, "t,x,xd,u");
    let mut a = args(&file, &dir.path().join("out"), &[]);
    a.counts_per_rev = None;
    assert_eq!(
        refusal(&a),
        "x spans 21.060 rad (from -8.388 to 12.672), more than a revolution: degrees? label the column `x [deg]` (`x [rad]` if it is \
         radians) (--force writes the results anyway)"
    );
    // Forced, the replay diverges, and the FMU's message is printed once (with the error).
    let d = common::servo_fmus().to_str().unwrap().to_string();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_servo-harness"))
        .args(["identify", file.to_str().unwrap(), "--force", "--dist", &d, "--out", dir.path().join("forced").to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.matches("identifier diverged at t = ").count(), 1, "{stderr}");
    assert!(stderr.starts_with("WARN  x spans 21.060 rad"), "{stderr}");
}

/// nominal.csv rewritten with `header` and cells separated by `sep`.
fn rewritten(path: &Path, header: &str, sep: &str) {
    let text = std::fs::read_to_string(data("bench/nominal.csv")).unwrap();
    let mut out = format!("{header}\n");
    for line in text.lines().skip(1) {
        out.push_str(&line.replace(',', sep));
        out.push('\n');
    }
    std::fs::write(path, out).unwrap();
}

#[test]
fn semicolons_tabs_other_headers_and_column_names_read_the_same_data() {
    let dir = tempfile::tempdir().unwrap();
    let (_a, comma) = run(&data("bench/nominal.csv"), &[]);
    let tab = dir.path().join("tab.csv");
    rewritten(&tab, "T (s)\tX [counts]\tXd (rad)\tU [V]", "\t");
    let (_b, by_tab) = run(&tab, &[]);
    let named = dir.path().join("named.csv");
    rewritten(&named, "time [s];pos [counts];ref;Volt (V)", ";");
    let mut a = args(&named, &dir.path().join("named"), &[]);
    a.columns = Some("t=time,x=pos,xd=ref,u=volt".into());
    identify::main(&a).unwrap();
    let by_name = summary(&a.out);
    for path in ["ls.gamma1", "ls.b", "proposed.gamma2", "ls.fit.percent", "u_mismatch"] {
        let (x, y, z) = (number(&comma, path), number(&by_tab, path), number(&by_name, path));
        assert!(x == y && x == z, "{path}: {x} comma-separated, {y} tab-separated, {z} by --columns");
    }
    // What the header was read as, when a name is not found.
    let semi = dir.path().join("semi.csv");
    std::fs::write(&semi, "t;x;xd\n0;0;0.1\n0.001;0;0.1\n").unwrap();
    a.data = semi.clone();
    a.columns = Some("t=time".into());
    let e = refusal(&IdentifyArgs { out: dir.path().join("none"), ..a.clone() });
    let f = semi.display();
    assert_eq!(
        e,
        format!("{f}:1: column time (--columns t=time): missing; the header, read as semicolon-separated, is \"t\", \"x\", \"xd\"")
    );
    for (columns, message) in [
        ("t=time,pos", "--columns t=time,pos: \"pos\" is not ROLE=NAME"),
        ("y=pos", "--columns y=pos: \"y\" is not a role (t, x, xd or u)"),
        ("t=a,t=b", "--columns t=a,t=b: \"t=b\": a role takes one non-empty name"),
    ] {
        a.columns = Some(columns.into());
        assert_eq!(refusal(&IdentifyArgs { out: dir.path().join("none"), ..a.clone() }), message);
    }
    let space = dir.path().join("space.csv");
    std::fs::write(&space, "t x xd\n0 0 0.1\n").unwrap();
    let e = refusal(&args(&space, &dir.path().join("none"), &[]));
    let f = space.display();
    let needs = "missing (the header needs t, x and xd; --columns t=NAME,x=NAME,xd=NAME names others)";
    assert_eq!(e, format!("{f}:1: column t: {needs}; the header, read as comma-separated, is \"t x xd\""));
}

#[test]
fn refinement_fits_at_least_as_well_and_its_simulation_is_the_validation_s() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("short.csv");
    with_u(&file, 8000, |k, _, us| us[k]);
    let mut a = args(&file, &dir.path().join("out"), &[]);
    a.refine = true;
    identify::main(&a).unwrap();
    let s = summary(&a.out);
    let online = number(&s, "ls.fit.percent").max(number(&s, "proposed.fit.percent"));
    let refined = number(&s, "refined.fit.percent");
    assert!(refined >= online, "refined fit {refined} % below the online {online} %");
    assert_eq!(s["chosen"], if refined > online { "refined" } else { "ls" });
    for name in ["gamma1", "gamma2", "b"] {
        let se = number(&s, &format!("refined.std.{name}"));
        assert!(se > 0.0 && se < 0.05 * number(&s, &format!("refined.{name}")), "{name}: standard error {se}");
    }
    // The refinement's simulation (servo_models directly) is the validation's (through the
    // FMUs): the LS estimate's RMS error agrees to rounding.
    let l = &s["loop"];
    let sets: Vec<(String, String)> = [
        ("u_delay", l["u_delay"].to_string()),
        ("kp", l["kp"].as_f64().unwrap().to_string()),
        ("kd", l["kd"].as_f64().unwrap().to_string()),
    ]
    .into_iter()
    .map(|(n, v)| (n.to_string(), v))
    .collect();
    let model = identify::refine::LoopModel::new(&sets, 5.0, 12).unwrap();
    let units = identify::data::ReadOptions { counts_per_rev: Some(10000.0), ..Default::default() };
    let record = identify::refine::Record::load(&file, &units, &[0.0]).unwrap();
    let ls = identify::replay::PlantEstimate {
        gamma1: number(&s, "ls.gamma1"),
        gamma2: number(&s, "ls.gamma2"),
        b: number(&s, "ls.b"),
        d: 0.0,
        coulomb: 0.0,
    };
    let x_sim = model.simulate(&record, &ls).unwrap();
    let sse: f64 = record.x.iter().zip(&x_sim).map(|(x, y)| (x - y).powi(2)).sum();
    let rms = (sse / x_sim.len() as f64).sqrt();
    let fmu_rms = number(&s, "ls.fit.rms");
    assert!((rms / fmu_rms - 1.0).abs() < 1e-9, "direct {rms} against the FMU validation's {fmu_rms}");
}
