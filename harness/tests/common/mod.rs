//! What the harness's end-to-end tests share beside the hand-made FMUs of `test-fmus`: this
//! project's own two FMUs, built and packaged once per test file.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// This project's two FMUs, built from the current source and packaged once per test
/// process (what `servo-harness package` does: `cargo build`, which rebuilds them whenever
/// their source changed, then the archives), into a folder of the target directory named
/// after the test binary. A test needing them never runs a missing or stale build.
pub fn servo_fmus() -> &'static Path {
    static DIST: OnceLock<PathBuf> = OnceLock::new();
    DIST.get_or_init(|| {
        let exe = std::env::current_exe().expect("the test executable's path");
        let stem = exe.file_stem().expect("a file name").to_string_lossy().into_owned();
        // `paper-<hash>`: one folder per test file, not per build of it.
        let name = stem.rsplit_once('-').map_or(stem.as_str(), |(name, _)| name).to_string();
        let root = harness::package::workspace_root();
        let dist = harness::package::release_dir(&root).join("test-fmus").join(name);
        harness::package::package(&dist, true, true).unwrap_or_else(|e| panic!("building and packaging the FMUs failed: {e}"));
        dist
    })
}
