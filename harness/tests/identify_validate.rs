//! `servo-harness identify --validate`: the estimates validated on a second log of the same
//! bench (tests/data/bench/*_validation.csv), the calibrated plant chosen by those fits, the
//! residual analysis, and the table of README.md and docs/identify.md, every figure of it
//! measured here. Each log runs once per configuration; all assertions on it share the run.

mod common;

use std::path::{Path, PathBuf};

use harness::identify::{self, IdentifyArgs, IdentifyError};

fn bench(name: &str) -> PathBuf {
    harness::package::workspace_root().join("tests/data/bench").join(name)
}

fn args(file: &Path, out: &Path, sets: &[&str], refine: bool, validate: Option<PathBuf>) -> IdentifyArgs {
    IdentifyArgs {
        sets: sets.iter().map(|s| s.to_string()).collect(),
        counts_per_rev: Some(10000.0),
        refine,
        validate,
        ..IdentifyArgs::new(file, out, common::servo_fmus())
    }
}

/// One run: its output folder (in a temporary parent) and summary.json.
fn run(a: &IdentifyArgs) -> serde_json::Value {
    identify::main(a).unwrap_or_else(|e| panic!("{}: {e}", a.data.display()));
    serde_json::from_str(&std::fs::read_to_string(a.out.join("summary.json")).unwrap()).unwrap()
}

fn number(v: &serde_json::Value, path: &str) -> f64 {
    // A key that is a number indexes an array.
    path.split('.')
        .fold(v, |v, key| key.parse::<usize>().map_or(&v[key], |i| &v[i]))
        .as_f64()
        .unwrap_or_else(|| panic!("{path} is not a number in {v}"))
}

/// An estimate's cell as the table prints it: `gamma1 / gamma2 / b`, then `, d ...` and
/// `, fc ...` when estimated.
fn values(s: &serde_json::Value, e: &str) -> String {
    let n = |k: &str| number(s, &format!("{e}.{k}"));
    let d = s[e].get("d").map(|_| format!(", d {:.3}", n("d"))).unwrap_or_default();
    let fc = s[e].get("fc").map(|_| format!(", fc {:.3}", n("fc"))).unwrap_or_default();
    format!("{:.2} / {:.2} / {:.3}{d}{fc}", n("gamma1"), n("gamma2"), n("b"))
}

fn fits(s: &serde_json::Value, e: &str) -> String {
    format!("{:.2} / {:.2} %", number(s, &format!("{e}.fit.percent")), number(s, &format!("{e}.validation_fit.percent")))
}

/// The residual row of docs/identify.md for one run.
fn residual_row(log: &str, run: &str, s: &serde_json::Value) -> String {
    let r = &s["residuals"];
    format!(
        "| {log} | {run} | {} | {:.2} | {} / {} | {} ({:.3}) |",
        s["chosen"].as_str().unwrap(),
        number(r, "autocorrelation.values.0"),
        r["autocorrelation"]["outside"],
        r["cross_correlation"]["outside"],
        r["cross_correlation"]["worst_lag"],
        number(r, "cross_correlation.worst"),
    )
}

/// What every validated run writes, whatever its numbers.
fn check_outputs(out: &Path, s: &serde_json::Value, validation: &Path) {
    for file in ["summary.md", "validation.png", "residuals.png", "estimates.png"] {
        assert!(out.join(file).metadata().unwrap().len() > 0, "{file}");
    }
    assert_eq!(s["validation"]["file"], validation.display().to_string());
    assert_eq!(s["chosen_by"], "validation");
    assert_eq!(s["residuals"]["file"], validation.display().to_string(), "the residuals are the validation log's");
    assert_eq!(s["residuals"]["estimate"], s["chosen"]);
    assert_eq!(s["residuals"]["u"], "recorded");
    let n = number(s, "residuals.samples");
    assert!((number(s, "residuals.bound") - 2.58 / n.sqrt()).abs() < 1e-12);
    assert_eq!(s["residuals"]["autocorrelation"]["values"].as_array().unwrap().len(), 25);
    assert_eq!(s["residuals"]["cross_correlation"]["values"].as_array().unwrap().len(), 51);
    // The chosen estimate is the best on the validation log.
    let best = ["ls", "proposed", "refined"]
        .into_iter()
        .filter(|e| !s[*e].is_null())
        .map(|e| number(s, &format!("{e}.validation_fit.percent")))
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(number(s, &format!("{}.validation_fit.percent", s["chosen"].as_str().unwrap())), best);
    // `validation` gathers the same fits by estimate.
    for e in ["ls", "proposed", "refined"].into_iter().filter(|e| !s[*e].is_null()) {
        assert_eq!(s["validation"][e], s[e]["validation_fit"], "{e}");
    }
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains(&format!("(the best fit on the validation log `{}`", validation.display())), "{md}");
    assert!(md.contains("## Residuals") && md.contains("residuals.png"), "{md}");
}

#[test]
fn the_bench_logs_validated_on_their_twins_are_what_the_tables_say() {
    let dir = tempfile::tempdir().unwrap();
    for (log, extra) in [("nominal", None), ("disturbed", Some("bias=true")), ("unmodelled", None)] {
        let (data, validation) = (bench(&format!("{log}.csv")), bench(&format!("{log}_validation.csv")));
        let base: Vec<&str> = extra.into_iter().collect();
        let with_friction: Vec<&str> = base.iter().copied().chain(["friction=true"]).collect();
        let mut runs = Vec::new();
        for (name, sets) in [("plain", &base), ("friction", &with_friction)] {
            let a = args(&data, &dir.path().join(format!("{log}-{name}")), sets, true, Some(validation.clone()));
            let s = run(&a);
            check_outputs(&a.out, &s, &validation);
            runs.push(s);
        }
        let label = if extra.is_some() { format!("`{log}.csv`, `bias=true`") } else { format!("`{log}.csv`") };
        for (e, name) in [("ls", "LS"), ("proposed", "proposed"), ("refined", "refined")] {
            let row = format!(
                "| {label} | {name} | {} | {} | {} | {} |",
                values(&runs[0], e),
                fits(&runs[0], e),
                values(&runs[1], e),
                fits(&runs[1], e)
            );
            test_fmus::assert_documented("docs/identify.md", &row);
            test_fmus::assert_documented("README.md", &row);
            // The same servo, another run: the fit on the twin is within 4 points of the fit
            // on the data (the control with another plant is below).
            for s in &runs {
                let (on_data, on_twin) = (number(s, &format!("{e}.fit.percent")), number(s, &format!("{e}.validation_fit.percent")));
                assert!((on_data - on_twin).abs() < 4.0, "{log} {e}: {on_data} % on the data, {on_twin} % on the twin");
            }
        }
        for (s, name) in runs.iter().zip(["`--refine`", "`--refine`, `friction=true`"]) {
            test_fmus::assert_documented("docs/identify.md", &residual_row(&label, name, s));
        }
        if log == "nominal" {
            // Friction is what nominal's model lacked: with it the residual is nearly white at
            // lag 1, without it it is not.
            assert!(number(&runs[0], "residuals.autocorrelation.values.0") > 0.3);
            assert!(number(&runs[1], "residuals.autocorrelation.values.0") < 0.1);
            let lag1 = |s: &serde_json::Value| number(s, "residuals.autocorrelation.values.0");
            let prose = format!("leaves {:.2} of it correlated; with `friction = true` {:.2}", lag1(&runs[0]), lag1(&runs[1]));
            test_fmus::assert_documented("docs/identify.md", &prose);
        }
        if log == "unmodelled" {
            // Without friction the best fit on the twin stays below 90 %: summary.md says why,
            // from the residuals; with friction the refinement passes 90 % and it says nothing.
            let n = |s: &serde_json::Value, path: &str| number(s, path);
            let chosen = runs[0]["chosen"].as_str().unwrap();
            assert!(n(&runs[0], &format!("{chosen}.validation_fit.percent")) < 90.0);
            assert!(n(&runs[1], "refined.validation_fit.percent") > 90.0);
            let prose = format!(
                "without friction the best fit on the twin is {:.2} % ({chosen}), and `summary.md` says the residual is not white \
                 ({:.2} at lag 1)",
                n(&runs[0], &format!("{chosen}.validation_fit.percent")),
                n(&runs[0], "residuals.autocorrelation.values.0")
            );
            test_fmus::assert_documented("docs/identify.md", &prose);
            let prose = format!(
                "the refinement reaches {:.2} % on the log and {:.2} % on the twin, yet {:.2} of the residual stays correlated at lag 1",
                n(&runs[1], "refined.fit.percent"),
                n(&runs[1], "refined.validation_fit.percent"),
                n(&runs[1], "residuals.autocorrelation.values.0")
            );
            test_fmus::assert_documented("docs/identify.md", &prose);
            let md = std::fs::read_to_string(dir.path().join("unmodelled-plain/summary.md")).unwrap();
            let said = format!(
                "stays below 90 %, and the residual is not white noise:** its autocorrelation is {:.2} at lag 1",
                n(&runs[0], "residuals.autocorrelation.values.0")
            );
            assert!(md.contains(&said) && md.contains("or friction (`--set friction=true` estimates Coulomb friction)"), "{md}");
            let with_friction = std::fs::read_to_string(dir.path().join("unmodelled-friction/summary.md")).unwrap();
            assert!(!with_friction.contains("stays below 90 %"), "{with_friction}");
        }
    }
}

#[test]
fn a_validation_log_of_another_plant_fits_clearly_worse() {
    let dir = tempfile::tempdir().unwrap();
    let a = args(&bench("nominal.csv"), &dir.path().join("out"), &[], false, Some(bench("unmodelled_validation.csv")));
    let s = run(&a);
    for e in ["ls", "proposed"] {
        let (on_data, other) = (number(&s, &format!("{e}.fit.percent")), number(&s, &format!("{e}.validation_fit.percent")));
        assert!(other < on_data - 10.0, "{e}: {other} % on another plant's log, {on_data} % on its own");
    }
    assert!(s["refined"].is_null());
    // Without --validate: no validation, the choice and the residuals are the data's, u recorded.
    let plain = run(&args(&bench("nominal.csv"), &dir.path().join("plain"), &[], false, None));
    assert_eq!((&plain["validation"], &plain["chosen_by"]), (&serde_json::Value::Null, &serde_json::json!("data")));
    assert!(plain["ls"]["validation_fit"].is_null());
    assert_eq!(plain["residuals"]["file"], bench("nominal.csv").display().to_string());
    assert!(dir.path().join("plain/residuals.png").is_file());
}

#[test]
fn the_validation_log_s_fits_choose_the_calibrated_plant() {
    // disturbed.csv without bias: the refinement fits the data best and is chosen; on the
    // validation log LS does better, and is chosen there.
    let dir = tempfile::tempdir().unwrap();
    let data = bench("disturbed.csv");
    let on_data = run(&args(&data, &dir.path().join("data"), &[], true, None));
    assert_eq!((on_data["chosen"].as_str(), on_data["chosen_by"].as_str()), (Some("refined"), Some("data")));
    let validated = run(&args(&data, &dir.path().join("validated"), &[], true, Some(bench("disturbed_validation.csv"))));
    assert_eq!((validated["chosen"].as_str(), validated["chosen_by"].as_str()), (Some("ls"), Some("validation")));
    assert!(number(&validated, "refined.validation_fit.percent") < number(&validated, "ls.validation_fit.percent"));
    // The same estimates either way: --validate changes the choice, not the identification.
    assert_eq!(number(&on_data, "refined.gamma1"), number(&validated, "refined.gamma1"));
    let n = |path: &str| number(&validated, path);
    test_fmus::assert_documented(
        "docs/identify.md",
        &format!(
            "the refinement fits the log best ({:.2} %) but its twin worse than LS ({:.2} against {:.2} %)",
            n("refined.fit.percent"),
            n("refined.validation_fit.percent"),
            n("ls.validation_fit.percent")
        ),
    );
    let ssv = std::fs::read_to_string(dir.path().join("validated/identified.ssv")).unwrap();
    assert!(ssv.contains(&format!("name=\"gamma1\"><ssv:Real value=\"{:?}\"", number(&validated, "ls.gamma1"))), "{ssv}");
}

#[test]
fn a_bad_validation_log_is_refused_by_its_file_line_and_column_and_cannot_be_in_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("other.csv");
    let text = std::fs::read_to_string(bench("nominal_validation.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().take(200).map(str::to_string).collect();
    let cells: Vec<&str> = lines[4].split(',').collect();
    lines[4] = format!("{},abc,{},{}", cells[0], cells[2], cells[3]);
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let out = dir.path().join("out");
    let e = identify::main(&args(&bench("nominal.csv"), &out, &[], false, Some(bad.clone()))).expect_err("bad cell");
    assert!(matches!(e, IdentifyError::Data(_)), "{e}");
    assert_eq!(e.to_string(), format!("{}:5: column x [counts]: \"abc\" is not a number", bad.display()));
    assert!(!out.exists());
    // The validation log is an input: an output folder holding it is refused before anything runs.
    std::fs::create_dir(&out).unwrap();
    let inside = out.join("summary.json");
    std::fs::copy(bench("nominal_validation.csv"), &inside).unwrap();
    let e = identify::main(&args(&bench("nominal.csv"), &out, &[], false, Some(inside.clone()))).expect_err("inside");
    assert!(e.to_string().contains("the validation log"), "{e}");
    assert!(inside.is_file(), "the validation log is left alone");
}
