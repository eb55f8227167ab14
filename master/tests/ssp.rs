//! SSP archives (master/src/ssp.rs) and the master's propagation modes, on the Gain test FMU
//! (tests/test-fmus/gain_fmu.c: Real, Integer, Boolean and String variables, `y = k u` with
//! direct feedthrough, `x' = u`).

use std::path::{Path, PathBuf};

use cosim_master::experiment::{Experiment, FmuCache};
use cosim_master::ssp::{read_ssp, ssp_entries, write_ssp};
use cosim_master::{Propagation, Recording};
use test_fmus::*;

/// a integrates its constant input (a.x = t); b passes a.x through its gain (b.y = 0.5 a.x,
/// direct feedthrough); c receives b.y.
const CHAIN: &str = r#"
name = "chain"
description = "three gains <&> \"quoted\""
stop = 1.0
step = 0.1
connections = ["a.x -> b.u", "b.y -> c.u"]
record = ["a.x", "b.y", "c.x", "c.count", "a.*"]

[[fmu]]
name = "a"
path = "Gain.fmu"
start = { u = 1.0, label = "alpha & <beta>", mode = 0 }

[[fmu]]
name = "b"
path = "Gain.fmu"
start = { k = 0.5, flag = true }

[[fmu]]
name = "c"
path = "Gain.fmu"
start = { u = 7.0 }
"#;

struct Setup {
    dir: tempfile::TempDir,
    exp: Experiment,
}

fn setup() -> Setup {
    let dir = tempfile::tempdir().unwrap();
    gain_fmu(&dir.path().join("Gain.fmu"));
    let file = dir.path().join("chain.toml");
    std::fs::write(&file, CHAIN).unwrap();
    let exp = Experiment::from_file(&file).unwrap();
    Setup { dir, exp }
}

fn run(exp: &Experiment, propagation: Propagation) -> Recording {
    let mut cache = FmuCache::new();
    let fmus = exp.load_fmus(&mut cache).unwrap();
    let mut sys = exp.build(&fmus).unwrap();
    sys.set_propagation(propagation);
    sys.run(exp.run_config()).unwrap()
}

fn write(s: &Setup) -> PathBuf {
    let mut cache = FmuCache::new();
    let fmus = s.exp.load_fmus(&mut cache).unwrap();
    let path = s.dir.path().join("chain.ssp");
    write_ssp(&s.exp, &fmus, &path).unwrap();
    path
}

#[test]
fn an_ssp_round_trip_runs_like_the_experiment_file() {
    let s = setup();
    let path = write(&s);
    let read = read_ssp(&path, None).unwrap();
    assert!(read.has_step);
    let e = &read.experiment;
    assert_eq!((e.name.as_str(), e.start, e.stop), ("chain", 0.0, 1.0));
    assert_eq!(e.description.as_deref(), Some("three gains <&> \"quoted\""));
    let conns: Vec<(&str, &str)> = e.connections.iter().map(|c| (c.0.as_str(), c.1.as_str())).collect();
    assert_eq!(conns, [("a.x", "b.u"), ("b.y", "c.u")]);
    let starts = |name: &str| {
        let f = e.fmus.iter().find(|f| f.name == name).unwrap();
        let mut v: Vec<(String, String)> = f.starts.iter().map(|s| (s.0.clone(), s.1.to_string())).collect();
        v.sort();
        v
    };
    assert_eq!(starts("a"), [("label".into(), "\"alpha & <beta>\"".into()), ("mode".into(), "0".into()), ("u".into(), "1.0".into())]);
    assert_eq!(starts("b"), [("flag".to_string(), "true".to_string()), ("k".into(), "0.5".into())]);
    // The FMUs were extracted from the archive, not taken from beside the experiment file.
    assert!(e.fmus.iter().all(|f| f.path.starts_with(read.dir.path())));

    let direct = run(&s.exp, Propagation::Sequential);
    let via = run(e, Propagation::Sequential);
    assert_eq!(direct.rows(), 11);
    for name in &via.names {
        assert_eq!(direct.column(name).unwrap_or_else(|| panic!("{name} not in the direct run")), via.column(name).unwrap(), "{name}");
    }
    // The recorded outputs of the archive: every output connector (a.* expanded).
    for n in ["a.x", "a.y", "a.count", "b.y", "c.x", "c.count"] {
        assert!(via.names.iter().any(|x| x == n), "{n} not recorded from the archive: {:?}", via.names);
    }
}

#[test]
fn the_archive_holds_the_ssd_the_fmu_once_and_the_parameter_sets() {
    let s = setup();
    let mut cache = FmuCache::new();
    let fmus = s.exp.load_fmus(&mut cache).unwrap();
    let entries = ssp_entries(&s.exp, &fmus).unwrap();
    let names: Vec<&str> = entries.iter().map(|e| e.0.as_str()).collect();
    assert_eq!(names, ["SystemStructure.ssd", "resources/Gain.fmu", "resources/a.ssv", "resources/b.ssv", "resources/c.ssv"]);
    assert_eq!(entries[1].1, std::fs::read(s.dir.path().join("Gain.fmu")).unwrap());
    let ssd = String::from_utf8(entries[0].1.clone()).unwrap();
    assert!(ssd.contains(r#"<ssd:Connector name="label" kind="parameter"><ssc:String/></ssd:Connector>"#), "{ssd}");
    // An input given a start value and not connected is bound, not declared (fmpy would drive
    // every input connector from a connection).
    assert!(!ssd.contains(r#"<ssd:Connector name="flag""#), "{ssd}");
    let b = String::from_utf8(entries[3].1.clone()).unwrap();
    assert!(b.contains(r#"<ssv:Parameter name="flag"><ssv:Boolean value="true"/></ssv:Parameter>"#), "{b}");
    assert!(b.contains(r#"<ssv:Parameter name="k"><ssv:Real value="0.5"/></ssv:Parameter>"#), "{b}");
}

/// c.u over the run for each propagation, against the values worked out by hand: a.x_k = k h.
#[test]
fn jacobi_propagation_delays_the_feedthrough_path_by_one_step() {
    let mut s = setup();
    s.exp.record = vec![("c.u".into(), None), ("a.x".into(), None)];
    let h = 0.1;
    let seq = run(&s.exp, Propagation::Sequential);
    let jac = run(&s.exp, Propagation::Jacobi);
    let cold = run(&s.exp, Propagation::JacobiStartValues);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12;
    for k in 0..=10usize {
        let x = |j: usize| j as f64 * h;
        let (sq, ja, co) = (seq.row(k)[1], jac.row(k)[1], cold.row(k)[1]);
        assert!(close(seq.row(k)[2], x(k)), "a.x at {k}");
        // Sequential: b.y is read after b.u = a.x_k was set.
        assert!(close(sq, 0.5 * x(k)), "sequential, k = {k}: {sq}");
        // Jacobi: b.y is read before b.u is set, so it carries a.x_{k-1}; at the start time
        // the connections are propagated in order.
        let want = if k == 0 { 0.0 } else { 0.5 * x(k - 1) };
        assert!(close(ja, want), "jacobi, k = {k}: {ja}, expected {want}");
        // Start values: nothing set at t_0 (c.u keeps 7, b.u keeps 0, so b.y = 0 at t_1).
        let want = match k {
            0 => 7.0,
            1 => 0.0,
            _ => 0.5 * x(k - 1),
        };
        assert!(close(co, want), "jacobi-start-values, k = {k}: {co}, expected {want}");
    }
}

// --- refusals ---------------------------------------------------------------------------

fn ssd_of(s: &Setup) -> (String, Vec<(String, Vec<u8>)>) {
    let mut cache = FmuCache::new();
    let fmus = s.exp.load_fmus(&mut cache).unwrap();
    let entries = ssp_entries(&s.exp, &fmus).unwrap();
    (String::from_utf8(entries[0].1.clone()).unwrap(), entries[1..].to_vec())
}

fn archive(dir: &Path, name: &str, ssd: &str, rest: &[(String, Vec<u8>)]) -> PathBuf {
    let path = dir.join(name);
    let mut entries: Vec<(&str, &[u8])> = vec![("SystemStructure.ssd", ssd.as_bytes())];
    entries.extend(rest.iter().map(|(n, b)| (n.as_str(), b.as_slice())));
    write_zip(&path, &entries);
    path
}

fn refused(path: &Path) -> String {
    match read_ssp(path, None) {
        Ok(_) => panic!("{} was accepted", path.display()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn unsupported_or_unsafe_archives_are_refused_with_a_reason() {
    let s = setup();
    let (ssd, rest) = ssd_of(&s);
    let d = s.dir.path();
    let cases: Vec<(&str, String, &str)> = vec![
        ("up", ssd.replace("source=\"resources/Gain.fmu\"", "source=\"../Gain.fmu\""), "parent-directory component"),
        ("absent", ssd.replace("source=\"resources/Gain.fmu\"", "source=\"resources/Other.fmu\""), "is not a file in the archive"),
        (
            "transform",
            ssd.replace(r#"endConnector="u"/>"#, r#"endConnector="u"><ssc:LinearTransformation factor="2" offset="0"/></ssd:Connection>"#),
            "transformations are not supported",
        ),
        ("version", ssd.replace(r#"version="1.0" name="chain""#, r#"version="2.0" name="chain""#), "only 1.0 is supported"),
        ("nested", ssd.replace("</ssd:Elements>", r#"<ssd:System name="inner"/></ssd:Elements>"#), "nested systems are not supported"),
        ("outer", ssd.replace(r#"startElement="a" startConnector="x""#, r#"startConnector="x""#), "system's own connectors"),
        ("root", ssd.replace("ssd:SystemStructureDescription", "ssd:Other"), "SystemStructureDescription"),
        ("nostop", ssd.replace(r#" stopTime="1.0""#, ""), "stopTime"),
    ];
    for (name, text, reason) in cases {
        assert_ne!(text, ssd, "case {name} did not change the .ssd");
        let e = refused(&archive(d, &format!("{name}.ssp"), &text, &rest));
        assert!(e.contains(reason), "{name}: {e}");
    }
    // No .ssd at all, and an entry that climbs out: the importer's archive checks.
    let path = d.join("empty.ssp");
    write_zip(&path, &[("resources/Gain.fmu", &rest[0].1)]);
    assert!(refused(&path).contains("no SystemStructure.ssd"));
    let path = d.join("evil.ssp");
    write_raw_zip(
        &path,
        &[Raw { name: "SystemStructure.ssd", data: ssd.as_bytes(), unix_mode: None }, Raw { name: "../evil", data: b"x", unix_mode: None }],
    );
    assert!(refused(&path).contains("parent-directory"), "{}", refused(&path));
}

/// `ssd` without its `n`-th `<ssd:Annotations>` block (0: the system's, 1: the experiment's).
fn without_annotations(ssd: &str, n: usize) -> String {
    let start = ssd.match_indices("<ssd:Annotations>").nth(n).unwrap().0;
    let end = ssd[start..].find("</ssd:Annotations>").unwrap() + start + "</ssd:Annotations>".len();
    format!("{}{}", &ssd[..start], &ssd[end..])
}

#[test]
fn a_missing_step_annotation_needs_a_step() {
    let s = setup();
    let (ssd, rest) = ssd_of(&s);
    let plain = without_annotations(&without_annotations(&ssd, 1), 0);
    assert!(!plain.contains("Annotation"), "{plain}");
    let path = archive(s.dir.path(), "plain.ssp", &plain, &rest);
    assert!(refused(&path).contains("no step size"));
    let read = read_ssp(&path, Some(0.25)).unwrap();
    assert!(!read.has_step);
    assert_eq!(run(&read.experiment, Propagation::Sequential).rows(), 5);
    let zero = archive(s.dir.path(), "zero.ssp", &ssd.replace(r#"stepSize="0.1""#, r#"stepSize="0""#), &rest);
    assert!(refused(&zero).contains("step size 0: must be positive"), "{}", refused(&zero));
}

/// OMSimulator takes a system's type from an `org.openmodelica` annotation on the system and
/// refuses to import one without: every archive carries a weakly coupled system with a
/// fixed-step master at the experiment's step, in the form OMSimulator writes.
#[test]
fn the_system_carries_an_omsimulator_fixed_step_master() {
    let s = setup();
    let (ssd, _) = ssd_of(&s);
    let oms = r#"xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd""#;
    assert!(ssd.contains(oms), "{ssd}");
    let system_end = ssd.find("</ssd:System>").unwrap();
    let annotation = &ssd[ssd.find("<ssd:Annotations>").unwrap()..system_end];
    let want = r#"<ssc:Annotation type="org.openmodelica">
        <oms:Annotations>
          <oms:SimulationInformation>
            <oms:FixedStepMaster description="oms-ma" stepSize="0.1" absoluteTolerance="0.0001" relativeTolerance="0.0001"/>
          </oms:SimulationInformation>
        </oms:Annotations>
      </ssc:Annotation>"#;
    assert!(annotation.contains(want), "{annotation}");
    // SSP 1.0 puts a system's Annotations after its Connections.
    assert!(ssd.find("</ssd:Connections>").unwrap() < ssd.find("<ssd:Annotations>").unwrap());
}

/// An archive in the style OMSimulator writes (units, geometry, its annotations on the system
/// and the default experiment, the step only in its fixed-step master) runs like ours.
#[test]
fn archives_with_omsimulator_annotations_are_read_and_take_its_step() {
    let s = setup();
    let (ssd, rest) = ssd_of(&s);
    let ours = read_ssp(&archive(s.dir.path(), "ours.ssp", &ssd, &rest), None).unwrap();
    // Only the OpenModelica annotation carries the step, here 0.05 (ours says 0.1).
    let oms_only = without_annotations(&ssd, 1)
        .replace(r#"stepSize="0.1" absolute"#, r#"stepSize="0.050000" absolute"#)
        .replace(
            r#"<ssd:DefaultExperiment startTime="0.0" stopTime="1.0">"#,
            r#"<ssd:Units><ssc:Unit name="rad"><ssc:BaseUnit/></ssc:Unit></ssd:Units>
  <ssd:DefaultExperiment startTime="0.0" stopTime="1.0">
    <ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations>
      <oms:SimulationInformation resultFile="chain_res.mat" loggingInterval="0.000000" bufferSize="10"/>
    </oms:Annotations></ssc:Annotation></ssd:Annotations>"#,
        )
        .replace("<ssd:Elements>", r#"<ssd:ElementGeometry x1="0" y1="0" x2="10" y2="10"/><ssd:Elements>"#);
    assert!(!oms_only.contains("org.servo-harness"), "{oms_only}");
    let read = read_ssp(&archive(s.dir.path(), "oms.ssp", &oms_only, &rest), None).unwrap();
    assert!(read.has_step);
    assert_eq!(run(&read.experiment, Propagation::Sequential).rows(), 21);
    // OMSimulator before 2.1 wrote SimulationInformation directly inside the annotation.
    let old_style = oms_only
        .replace("<oms:Annotations>\n          <oms:SimulationInformation>", "<oms:SimulationInformation>")
        .replace("</oms:SimulationInformation>\n        </oms:Annotations>", "</oms:SimulationInformation>");
    assert_ne!(old_style, oms_only);
    let read = read_ssp(&archive(s.dir.path(), "old.ssp", &old_style, &rest), None).unwrap();
    assert_eq!(run(&read.experiment, Propagation::Sequential).rows(), 21);
    // Our own annotation wins where both are present; --step wins over both.
    assert_eq!(run(&ours.experiment, Propagation::Sequential).rows(), 11);
    let forced = read_ssp(&archive(s.dir.path(), "oms2.ssp", &oms_only, &rest), Some(0.25)).unwrap();
    assert_eq!(run(&forced.experiment, Propagation::Sequential).rows(), 5);
}
