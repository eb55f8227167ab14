//! `servo-harness run` against a test FMU that fails at t = 0.35: it returns fmi2Error, hangs
//! past the step time limit, calls abort(), writes through a null pointer, calls exit(0),
//! aborts in fmi2GetReal or during initialization, or is interrupted by SIGINT. Each time the
//! harness names the unit, its archive, the FMI function, the time and the status or signal,
//! and `<name>.partial.csv` holds exactly the rows of a good run up to that point; a result
//! file from an earlier run is left as it was, and no temporary file is left behind. The
//! failures run twice: with the FMU as an FMI 2.0 and as an FMI 3.0 archive (the same binary).

use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use test_fmus::*;

const EXE: &str = env!("CARGO_BIN_EXE_servo-harness");

struct Setup {
    dir: tempfile::TempDir,
}

impl Setup {
    fn new() -> Self {
        Self::of_version(false)
    }
    /// `Gain.fmu` as an FMI 3.0 archive when `fmi3`, else FMI 2.0.
    fn of_version(fmi3: bool) -> Self {
        let dir = tempfile::tempdir().unwrap();
        if fmi3 {
            gain_fmu3(&dir.path().join("Gain.fmu"))
        } else {
            gain_fmu(&dir.path().join("Gain.fmu"))
        }
        Setup { dir }
    }
    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
    /// An experiment whose unit `b` runs in `mode` from t = 0.35 on.
    fn experiment(&self, mode: i32, limit: bool) -> PathBuf {
        let file = self.path(&format!("mode{mode}.toml"));
        let limit = if limit { "step_time_limit = 1.0\n" } else { "" };
        std::fs::write(
            &file,
            format!(
                r#"name = "crash"
stop = 1.0
step = 0.05
{limit}record = ["a.x", "b.x", "b.count"]

[[fmu]]
name = "a"
path = "Gain.fmu"
start = {{ u = 1.0 }}

[[fmu]]
name = "b"
path = "Gain.fmu"
start = {{ u = 2.0, mode = {mode}, t_fail = 0.35 }}
"#
            ),
        )
        .unwrap();
        file
    }
}

/// Runs the harness with core dumps off (the crashing cases would otherwise write one where
/// the system keeps them).
fn harness(args: &[&std::ffi::OsStr]) -> Command {
    let mut cmd = Command::new(EXE);
    cmd.args(args);
    // SAFETY: setrlimit is async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            let zero = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
            libc::setrlimit(libc::RLIMIT_CORE, &zero);
            Ok(())
        });
    }
    cmd
}

fn run(exp: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args: Vec<&std::ffi::OsStr> = vec!["run".as_ref(), exp.as_os_str(), "--out".as_ref(), out.as_os_str()];
    args.extend(extra.iter().map(|s| std::ffi::OsStr::new(*s)));
    harness(&args).output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Processes (other than this one) whose command line mentions `needle`.
fn processes_mentioning(needle: &str) -> Vec<String> {
    let me = std::process::id().to_string();
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name == me || !name.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        if let Ok(cmd) = std::fs::read(e.path().join("cmdline")) {
            let cmd = text(&cmd).replace('\0', " ");
            if cmd.contains(needle) {
                found.push(format!("{name}: {cmd}"));
            }
        }
    }
    found
}

/// The header and the first `rows` rows of the good run's CSV.
fn head(csv: &str, rows: usize) -> String {
    csv.lines().take(rows + 1).map(|l| format!("{l}\n")).collect()
}

const T: &str = "0.35000000000000003";

#[test]
fn a_good_run_is_the_same_supervised_and_in_process() {
    let s = Setup::new();
    let exp = s.experiment(0, false);
    let a = run(&exp, &s.path("a"), &[]);
    assert!(a.status.success(), "{}", text(&a.stderr));
    let b = run(&exp, &s.path("b"), &["--in-process"]);
    assert!(b.status.success(), "{}", text(&b.stderr));
    let csv = std::fs::read_to_string(s.path("a/crash.csv")).unwrap();
    assert_eq!(csv, std::fs::read_to_string(s.path("b/crash.csv")).unwrap());
    assert_eq!(csv.lines().count(), 22, "header and 21 rows");
    assert_eq!(tree(&s.path("a")), vec!["crash.csv"]);
}

/// The FMI 2.0 names of the messages below, as FMI 3.0 names them.
fn in_version(text: String, fmi3: bool) -> String {
    if fmi3 { text.replace("fmi2GetReal", "fmi3GetFloat64").replace("fmi2", "fmi3") } else { text }
}

#[test]
fn a_failing_fmu_is_reported_and_the_rows_so_far_are_kept() {
    failing_fmu_is_reported(false);
}

#[test]
fn a_failing_fmi3_fmu_is_reported_and_the_rows_so_far_are_kept() {
    failing_fmu_is_reported(true);
}

fn failing_fmu_is_reported(fmi3: bool) {
    let s = Setup::of_version(fmi3);
    let good = run(&s.experiment(0, false), &s.path("good"), &[]);
    assert!(good.status.success(), "{}", text(&good.stderr));
    let good_csv = std::fs::read_to_string(s.path("good/crash.csv")).unwrap();

    // (mode, time limit, exit status, what stderr must say, rows kept)
    let cases: Vec<(i32, bool, i32, Vec<String>, usize)> = vec![
        (1, false, 1, vec![format!("error: b: fmi2DoStep returned fmi2Error at t = {T}"), "mode 1: failing at t = 0.35".into()], 8),
        (5, true, 124, vec![format!("error: b: fmi2DoStep from t = {T} has not returned after 1s, the step time limit; stopping")], 8),
        (
            6,
            false,
            134,
            vec![format!(
                "error: b ({}): the FMU process was killed by signal 6 (SIGABRT, aborted) in fmi2DoStep from t = {T} (15 fmi2DoStep calls had returned)",
                s.path("Gain.fmu").display()
            )],
            8,
        ),
        (
            7,
            false,
            139,
            vec![format!(
                "error: b ({}): the FMU process was killed by signal 11 (SIGSEGV, segmentation fault) in fmi2DoStep from t = {T} (15 fmi2DoStep calls had returned)",
                s.path("Gain.fmu").display()
            )],
            8,
        ),
        (
            8,
            false,
            1,
            vec![format!(
                "error: b ({}): the FMU process exited with status 0 in fmi2DoStep from t = {T} (15 fmi2DoStep calls had returned), before the run ended",
                s.path("Gain.fmu").display()
            )],
            8,
        ),
        (
            10,
            false,
            134,
            vec![format!(
                "error: b ({}): the FMU process was killed by signal 6 (SIGABRT, aborted) in fmi2GetReal at t = {T} (14 fmi2DoStep calls had returned)",
                s.path("Gain.fmu").display()
            )],
            7,
        ),
    ];
    for (mode, limit, status, says, rows) in cases {
        let out = s.path(&format!("out{mode}"));
        // The result of an earlier run is there and must stay as it was.
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("crash.csv"), &good_csv).unwrap();
        let o = run(&s.experiment(mode, limit), &out, &[]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(status), "mode {mode}: {err}");
        for line in says {
            let line = in_version(line, fmi3);
            assert!(err.contains(line.as_str()), "mode {mode}: stderr lacks {line:?}:\n{err}");
        }
        assert!(err.contains(&format!("wrote the {rows} rows recorded before")), "mode {mode}: {err}");
        let partial = std::fs::read_to_string(out.join("crash.partial.csv")).unwrap();
        assert_eq!(partial, head(&good_csv, rows), "mode {mode}: the partial results are the good run's first {rows} rows");
        assert_eq!(std::fs::read_to_string(out.join("crash.csv")).unwrap(), good_csv, "mode {mode}: the earlier result is intact");
        assert_eq!(tree(&out), vec!["crash.csv", "crash.partial.csv"], "mode {mode}: no temporary files");
        let exp = s.experiment(mode, limit);
        assert_eq!(processes_mentioning(exp.to_str().unwrap()), Vec::<String>::new(), "mode {mode}: no process left");
    }
}

#[test]
fn a_crash_during_initialization_is_reported_without_rows() {
    for fmi3 in [false, true] {
        crash_during_initialization(fmi3);
    }
}

fn crash_during_initialization(fmi3: bool) {
    let s = Setup::of_version(fmi3);
    let out = s.path("out");
    let o = run(&s.experiment(9, false), &out, &[]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(134), "{err}");
    let says = format!(
        "error: b ({}): the FMU process was killed by signal 6 (SIGABRT, aborted) in fmi2ExitInitializationMode at t = 0 (0 fmi2DoStep calls had returned)",
        s.path("Gain.fmu").display()
    );
    assert!(err.contains(&in_version(says, fmi3)), "{err}");
    assert!(err.contains("wrote the 0 rows recorded before the crash"), "{err}");
    assert_eq!(std::fs::read_to_string(out.join("crash.partial.csv")).unwrap(), "time,a.x,b.x,b.count\n");
}

#[test]
fn an_interrupted_run_keeps_its_rows() {
    let s = Setup::new();
    let out = s.path("out");
    let exp = s.experiment(5, false);
    let mut cmd = harness(&["-v".as_ref(), "run".as_ref(), exp.as_os_str(), "--out".as_ref(), out.as_os_str()]);
    // Its own process group, which gets the SIGINT as a terminal's would.
    cmd.process_group(0).stderr(Stdio::piped());
    let mut child = cmd.spawn().unwrap();
    let pgid = child.id() as i32;
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    let mut line = String::new();
    // Wait for the FMU to say it is stuck (its log line, shown with -v).
    while stderr.read_line(&mut line).unwrap() > 0 {
        seen.push_str(&line);
        if line.contains("mode 5: sleeping forever") {
            break;
        }
        line.clear();
    }
    assert!(seen.contains("sleeping forever"), "{seen}");
    // SAFETY: signals our own child's process group.
    assert_eq!(unsafe { libc::kill(-pgid, libc::SIGINT) }, 0);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{seen}{rest}");
    assert!(rest.contains(&format!("the FMU process was killed by signal 2 (SIGINT, interrupted) in fmi2DoStep from t = {T}")), "{rest}");
    assert!(rest.contains("wrote the 8 rows recorded before the interruption"), "{rest}");
    assert_eq!(std::fs::read_to_string(out.join("crash.partial.csv")).unwrap().lines().count(), 9);
}
