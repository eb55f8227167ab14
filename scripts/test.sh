#!/usr/bin/env bash
# The project's one test command. From a fresh clone on Debian with the Rust toolchain
# and Python 3.11:
#   1. installs the Debian packages the tests need (skipped when all are there),
#   2. builds the workspace (release),
#   3. checks the code: cargo fmt --check, cargo clippy (all targets, warnings are errors),
#      and the library crates' documentation (rustdoc warnings are errors),
#   4. packages the FMUs into dist/ (servo-harness package),
#   5. runs the Rust tests,
#   6. creates the Python venv .venv/ from tests/requirements.txt (reused while that
#      file and the interpreter are unchanged),
#   7. runs the Python tests in tests/ with pytest.
# Exits non-zero if any step fails; pytest collecting no test counts as a failure.
#
# Environment: PYTHON (interpreter for the venv, default python3); PYTEST_ADDOPTS is
# passed on to pytest as usual (e.g. PYTEST_ADDOPTS="-k state" scripts/test.sh).
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT=$PWD

# Debian packages the tests need, in one place:
#   binutils      nm, for the exported-symbol test of the FMU binaries
#   libtbb12      ecospy's native library (the SSP master of tests/test_ssp.py)
#   libclang-dev  bindgen, for the fmi crate of tests/rust-fmi
#   slurm-wlm     slurmctld, slurmd and the clients, for the job-array tests (tests/test_slurm.py)
#   munge         munged, the authentication those daemons use
#   strace        counts the system calls of a run (tests/test_system_calls.py)
APT_PACKAGES=(binutils libtbb12 libclang-dev slurm-wlm munge strace)

PYTHON=${PYTHON:-python3}
VENV=$ROOT/.venv
REQUIREMENTS=$ROOT/tests/requirements.txt

section() {
    printf '\n======== %s ========\n' "$*"
}

elapsed() {
    printf '(%s: %d s)\n' "$1" "$(( SECONDS - $2 ))"
}

START=$SECONDS

# ---------------------------------------------------------------------------------------
section "1/7 Debian packages: ${APT_PACKAGES[*]}"
t=$SECONDS
missing=()
if command -v dpkg-query >/dev/null 2>&1; then
    for pkg in "${APT_PACKAGES[@]}"; do
        if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
            missing+=("$pkg")
        fi
    done
    # Debian's own python3 needs python3-venv for `python3 -m venv`.
    if ! "$PYTHON" -c 'import ensurepip, venv' >/dev/null 2>&1 \
        && [[ "$(command -v "$PYTHON")" == /usr/bin/* ]]; then
        missing+=(python3-venv)
    fi
else
    echo "no dpkg-query: not a Debian system; make sure these are installed: ${APT_PACKAGES[*]}"
fi
if (( ${#missing[@]} )); then
    echo "installing: ${missing[*]}"
    SUDO=()
    if [[ $(id -u) -ne 0 ]]; then
        if command -v sudo >/dev/null 2>&1; then
            SUDO=(sudo)
        else
            echo "error: not root and no sudo; install these Debian packages: ${missing[*]}" >&2
            exit 1
        fi
    fi
    export DEBIAN_FRONTEND=noninteractive
    "${SUDO[@]}" apt-get update
    "${SUDO[@]}" apt-get install -y --no-install-recommends "${missing[@]}"
else
    echo "all installed"
fi
elapsed "Debian packages" "$t"

# ---------------------------------------------------------------------------------------
section "2/7 cargo build --release --workspace --locked"
t=$SECONDS
cargo build --release --workspace --locked
elapsed "build" "$t"

# ---------------------------------------------------------------------------------------
section "3/7 cargo fmt --check, cargo clippy, cargo doc (library crates)"
t=$SECONDS
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --locked -p fmi-importer -p cosim-master
elapsed "checks" "$t"

# ---------------------------------------------------------------------------------------
section "4/7 package the FMUs into dist/"
t=$SECONDS
# The binary of step 2, not `cargo run -p harness`: building the harness alone unifies its
# dependencies' features differently from the workspace build, and so compiled some sixty
# crates a second time. (`package` still builds the two FMU crates on their own, as a user's
# `package` does.)
target_dir=${CARGO_TARGET_DIR:-$ROOT/target}
[[ $target_dir == /* ]] || target_dir=$ROOT/$target_dir
"$target_dir/release/servo-harness" package
for fmu in dist/ServoPlant.fmu dist/ServoIdentifier.fmu dist/fmi3/ServoPlant.fmu dist/fmi3/ServoIdentifier.fmu; do
    if [[ ! -s $fmu ]]; then
        echo "error: servo-harness package did not write $fmu" >&2
        exit 1
    fi
    ls -l "$fmu"
done
elapsed "package" "$t"

# ---------------------------------------------------------------------------------------
section "5/7 cargo test --workspace --release --locked"
t=$SECONDS
cargo test --workspace --release --locked
elapsed "Rust tests" "$t"

# ---------------------------------------------------------------------------------------
section "6/7 Python venv (.venv) from tests/requirements.txt"
t=$SECONDS
if ! command -v "$PYTHON" >/dev/null 2>&1; then
    echo "error: $PYTHON not found (set PYTHON to a Python 3.11 interpreter)" >&2
    exit 1
fi
"$PYTHON" - <<'EOF'
import sys
print("interpreter:", sys.executable, sys.version.split()[0])
if sys.version_info < (3, 11):
    sys.exit("error: the Python tests need Python 3.11 or newer")
EOF
# The venv is reused while the requirements and the interpreter stay the same.
want="$(sha256sum "$REQUIREMENTS" | cut -d' ' -f1) $("$PYTHON" -c 'import sys; print(sys.version)' | head -1)"
stamp=$VENV/.servo-requirements
if [[ -x $VENV/bin/python && -f $stamp && "$(cat "$stamp")" == "$want" ]] \
    && "$VENV/bin/python" -c 'import fmpy, fmu_manipulation_toolbox, pytest' >/dev/null 2>&1; then
    echo "up to date: $VENV"
else
    rm -rf "$VENV"
    "$PYTHON" -m venv "$VENV"
    "$VENV/bin/python" -m pip install --disable-pip-version-check --no-input \
        --progress-bar off -r "$REQUIREMENTS"
    printf '%s\n' "$want" > "$stamp"
fi
"$VENV/bin/python" -m pip check --disable-pip-version-check
"$VENV/bin/python" -m pip list --disable-pip-version-check --format=freeze \
    | grep -iE '^(fmpy|fmu.manipulation.toolbox|pytest|pythonfmu|ecospy)=='
elapsed "venv" "$t"

# ---------------------------------------------------------------------------------------
section "7/7 Python tests (pytest tests/)"
echo "(so far: $(( SECONDS - START )) s)"
rc=0
"$VENV/bin/python" -m pytest tests || rc=$?
# Nothing is printed after pytest's closing line when all passed.
if (( rc == 5 )); then
    echo "error: pytest collected no tests" >&2
    exit 1
fi
if (( rc != 0 )); then
    echo "error: Python tests failed (pytest exit status $rc)" >&2
    exit "$rc"
fi
