//! `servo-harness identify --set friction=true` on the bench log with Coulomb friction: the
//! figures docs/design.md section 3.8 gives, and the friction carried into the calibrated plant.

mod common;

use std::path::{Path, PathBuf};

use fmi_importer::Fmu;
use harness::identify::{self, IdentifyArgs};

fn nominal() -> PathBuf {
    harness::package::workspace_root().join("tests/data/bench/nominal.csv")
}

fn args(out: &Path, sets: &[&str]) -> IdentifyArgs {
    IdentifyArgs {
        sets: sets.iter().map(|s| s.to_string()).collect(),
        counts_per_rev: Some(10000.0),
        ..IdentifyArgs::new(nominal(), out, common::servo_fmus())
    }
}

/// The output folder (in its temporary parent) and summary.json of one run.
fn run(sets: &[&str]) -> (tempfile::TempDir, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    identify::main(&args(&dir.path().join("out"), sets)).unwrap();
    let s = serde_json::from_str(&std::fs::read_to_string(dir.path().join("out/summary.json")).unwrap()).unwrap();
    (dir, s)
}

fn number(v: &serde_json::Value, path: &str) -> f64 {
    path.split('.').fold(v, |v, key| &v[key]).as_f64().unwrap_or_else(|| panic!("{path} is not a number"))
}

#[test]
fn friction_brings_gamma2_within_one_percent_and_reaches_the_calibrated_plant() {
    let (dir, s) = run(&["friction=true"]);
    let (_plain_dir, plain) = run(&[]);
    let n = |path: &str| number(&s, path);
    // LS: gamma2 within 1 % of the bench's 10 and the friction near its 0.3; the control is the
    // same log without the option, where the friction reads as 4.6 % more damping.
    assert!((n("ls.gamma2") / 10.0 - 1.0).abs() < 0.01, "ls gamma2 {}", n("ls.gamma2"));
    assert!((n("ls.fc") - 0.3).abs() < 0.03, "ls fc {}", n("ls.fc"));
    assert!(number(&plain, "ls.gamma2") > 10.4, "without friction: ls gamma2 {}", number(&plain, "ls.gamma2"));
    assert!(plain["ls"].get("fc").is_none() && plain["proposed"].get("fc").is_none());
    assert!(n("proposed.fc") > 0.0 && n("ls.fc_std") > 0.0);
    // The friction in the validation plant improves both fits.
    for estimator in ["ls", "proposed"] {
        let path = format!("{estimator}.fit.percent");
        assert!(n(&path) > number(&plain, &path) + 0.3, "{estimator}: fit {} against {} without", n(&path), number(&plain, &path));
    }
    test_fmus::assert_documented(
        "docs/design.md",
        &format!(
            "| `friction = true` | {:.2} / {:.3} / {:.3} / {:.3} | {:.1} % | {:.2} / {:.3} / {:.3} / {:.3} | {:.1} % |",
            n("ls.gamma1"),
            n("ls.gamma2"),
            n("ls.b"),
            n("ls.fc"),
            n("ls.fit.percent"),
            n("proposed.gamma1"),
            n("proposed.gamma2"),
            n("proposed.b"),
            n("proposed.fc"),
            n("proposed.fit.percent"),
        ),
    );
    // The chosen estimator's friction is the calibrated plant's coulomb, in both files and the
    // binary; without the option neither file names it.
    let chosen = s["chosen"].as_str().unwrap();
    let coulomb = n(&format!("{chosen}.fc")).max(0.0);
    let out = dir.path().join("out");
    let ssv = std::fs::read_to_string(out.join("identified.ssv")).unwrap();
    assert!(ssv.contains(&format!("name=\"coulomb\"><ssv:Real value=\"{coulomb:?}\"")), "{ssv}");
    let plain_ssv = std::fs::read_to_string(_plain_dir.path().join("out/identified.ssv")).unwrap();
    assert!(!plain_ssv.contains("coulomb"), "{plain_ssv}");
    let plant = Fmu::load(out.join("ServoPlant-identified.fmu")).unwrap();
    let mut inst = plant.instantiate("plant").unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    assert_eq!(inst.get_real(plant.real("coulomb").unwrap()).unwrap(), coulomb);
}

/// `--refine` with friction refines the Coulomb friction with the other parameters: on
/// unmodelled.csv (Coulomb 3 rad/s2, and an armature time constant of 5 ms the model lacks) the
/// online estimate it starts from is 10 % low (2.71) and fits 89.6 %; the refined friction is
/// within 5 % of the bench's and the refined fit passes 90 %, and the calibrated plant gets it.
#[test]
fn the_refinement_finds_the_friction_and_fits_unmodelled_to_ninety_percent() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut a = args(&out, &["friction=true"]);
    a.data = harness::package::workspace_root().join("tests/data/bench/unmodelled.csv");
    a.refine = true;
    identify::main(&a).unwrap();
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let n = |path: &str| number(&s, path);
    let start = s["refined"]["start"].as_str().unwrap().to_string();
    let (online_fc, fc) = (n(&format!("{start}.fc")), n("refined.fc"));
    assert!((fc / 3.0 - 1.0).abs() < 0.05 && (online_fc / 3.0 - 1.0).abs() > 0.05, "refined fc {fc}, online {online_fc}");
    assert!(n("refined.std.fc") > 0.0 && n("refined.std.fc") < 0.01 * fc);
    let (fit, online) = (n("refined.fit.percent"), n(&format!("{start}.fit.percent")));
    assert!(fit >= 90.0 && online < 90.0, "refined fit {fit} %, online {online} %");
    assert_eq!(s["chosen"], "refined");
    test_fmus::assert_documented(
        "docs/identify.md",
        &format!(
            "(`fc` {online_fc:.3}, fit {online:.1} %) and fits {fit:.2} % with `fc` {fc:.3} (the bench's 3), {} iterations",
            n("refined.iterations")
        ),
    );
    let ssv = std::fs::read_to_string(out.join("identified.ssv")).unwrap();
    assert!(ssv.contains(&format!("name=\"coulomb\"><ssv:Real value=\"{fc}\"")), "{ssv}");
}
