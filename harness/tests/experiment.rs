//! Experiment files: a run from TOML, and errors that name the file, line and variable.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use harness::experiment::{Experiment, FmuCache};

const GOOD: &str = r#"name = "chain"
stop = 1.0
step = 0.1
record_every = 2
connections = [
  "a.x -> b.u",
]
record = ["a.x", "b.*"]

[[fmu]]
name = "a"
path = "Gain.fmu"
start = { u = 1.0 }

[[fmu]]
name = "b"
path = "Gain.fmu"
[fmu.start]
k = 3
label = "three"
"#;

fn setup() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    gain_fmu(&dir.path().join("Gain.fmu"));
    let file = dir.path().join("exp.toml");
    (dir, file)
}

fn error_of(file: &Path, text: &str) -> String {
    std::fs::write(file, text).unwrap();
    let exp = match Experiment::from_file(file) {
        Ok(e) => e,
        Err(e) => return e.to_string(),
    };
    let mut cache = FmuCache::new();
    let fmus = match exp.load_fmus(&mut cache) {
        Ok(f) => f,
        Err(e) => return e.to_string(),
    };
    match exp.build(&fmus) {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn an_experiment_file_runs() {
    let (_d, file) = setup();
    std::fs::write(&file, GOOD).unwrap();
    let exp = Experiment::from_file(&file).unwrap();
    let rec = exp.run(&mut FmuCache::new()).unwrap();
    assert_eq!(rec.names, vec!["a.x", "b.y", "b.x", "b.count"]);
    assert_eq!(rec.rows(), 6);
    let last = rec.row(5);
    assert_eq!(last[0], 1.0);
    assert!((last[1] - 1.0).abs() < 1e-12);
    assert!((last[2] - 3.0).abs() < 1e-12, "b.y = k a.x with k = 3");
}

#[test]
fn errors_name_the_line_and_the_variable() {
    let (_d, file) = setup();
    let f = file.display().to_string();
    let e = error_of(&file, &GOOD.replace("k = 3", "kk = 3"));
    assert_eq!(e, format!("{f}:19: b: no variable named \"kk\" (did you mean \"k\"?)"));
    let e = error_of(&file, &GOOD.replace("label = \"three\"", "label = 3.5"));
    assert_eq!(e, format!("{f}:20: b.label: 3.5 is not a valid String value"));
    let e = error_of(&file, &GOOD.replace("start = { u = 1.0 }", "start = { u = true }"));
    assert_eq!(e, format!("{f}:13: a.u: true is not a valid Real value"));
    let e = error_of(&file, &GOOD.replace("\"a.x -> b.u\"", "\"a.x -> b.uu\""));
    assert_eq!(e, format!("{f}:6: b: no variable named \"uu\" (did you mean \"u\"?)"));
    let e = error_of(&file, &GOOD.replace("\"a.x -> b.u\"", "\"a.x => b.u\""));
    assert!(e.starts_with(&format!("{f}:6: connection \"a.x => b.u\" is not of the form")), "{e}");
    let e = error_of(&file, &GOOD.replace("record = [\"a.x\", \"b.*\"]", "record = [\"a.x\",\n  \"c.y\"]"));
    assert_eq!(e, format!("{f}:9: no unit named \"c\" (units: a, b)"));
    let e = error_of(&file, &GOOD.replacen("path = \"Gain.fmu\"", "path = \"Missing.fmu\"", 1));
    assert!(e.starts_with(&format!("{f}:10: ")) && e.contains("Missing.fmu: No such file"), "{e}");
    let e = error_of(&file, &GOOD.replace("step = 0.1", "step = 0.1\nstpe = 3"));
    assert!(e.starts_with(&format!("{f}:4: unknown field `stpe`")), "{e}");
    let e = error_of(&file, &GOOD.replace("stop = 1.0", "stop = = 1.0"));
    assert!(e.starts_with(&format!("{f}:2:")), "{e}");
    let e = error_of(&file, &GOOD.replace("step = 0.1", "step = { size = 0.1, schedule = [[0.0, 0.1]] }"));
    assert!(e.starts_with(&format!("{f}:3: step:")), "{e}");
    let missing = file.with_file_name("nope.toml");
    let e = Experiment::from_file(&missing).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: cannot read the experiment file", missing.display())), "{e}");
}

#[test]
fn the_shipped_experiment_files_parse() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            let exp = Experiment::from_file(&p).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(exp.fmus.len(), 2, "{}", p.display());
            assert_eq!(exp.connections.len(), 2);
            n += 1;
        }
    }
    assert!(n >= 5);
}
