"""Helpers of the interoperability tests: the harness binary, its CSV files, the pythonfmu
and pythonfmu3 builds, and the libpython that their FMUs need in a process that is not Python.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

from . import paths

VENV_BIN = Path(sys.executable).parent


def harness_bin() -> Path:
    """target/release/servo-harness (scripts/test.sh builds the workspace first)."""
    exe = paths.release_bin("servo-harness")
    if not exe.is_file():
        pytest.fail(f"{exe} is missing: run `cargo build --release -p harness` (scripts/test.sh does)", pytrace=False)
    return exe


def run(argv: list, cwd: Path | None = None, env: dict | None = None, timeout: float = 900, check: bool = True):
    proc = subprocess.run(
        [str(a) for a in argv], cwd=cwd, capture_output=True, text=True, timeout=timeout,
        stdin=subprocess.DEVNULL, env={**os.environ, **(env or {})},
    )
    if check:
        assert proc.returncode == 0, f"{' '.join(map(str, argv))} exited with {proc.returncode}:\n{proc.stdout}\n{proc.stderr}"
    return proc


def harness(*args, cwd: Path | None = None, env: dict | None = None, check: bool = True):
    return run([harness_bin(), *args], cwd=cwd, env=env, check=check)


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """A CSV of `servo-harness run` (or of an example script) as columns of floats."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    return {name: body[:, i] for i, name in enumerate(header)}


def harness_run(source: Path, out: Path, *args, env: dict | None = None) -> dict[str, np.ndarray]:
    """`servo-harness run SOURCE --out OUT ARGS...` and its recording."""
    proc = harness("run", source, "--out", out, *args, env=env)
    written = [line.rsplit("wrote ", 1)[1] for line in proc.stdout.splitlines() if "wrote " in line]
    assert written, proc.stdout
    return read_csv(Path(written[-1]))


def libpython() -> Path:
    """The shared libpython of this interpreter.

    pythonfmu's binary (libpythonfmu-export) leaves the Python C API unresolved and expects
    the process to provide it: true inside a Python process, not in the harness or any other
    native importer, which must load libpython first (LD_PRELOAD).
    """
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    for folder in (sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LIBPL")):
        if folder and name and (Path(folder) / name).is_file():
            return Path(folder) / name
    pytest.fail(f"this Python ({sys.executable}) has no shared libpython ({name}); pythonfmu FMUs need one", pytrace=False)


#: The plant's physics and variables, shared by the pythonfmu and pythonfmu3 plants.
PENDULUM = paths.TESTS_DIR / "pythonfmu" / "pendulum.py"


def pythonfmu_build(script: Path, dest: Path, *project_files: Path, tool: str = "pythonfmu") -> Path:
    """`TOOL build -f SCRIPT -d DEST PROJECT_FILES...` with this venv's pythonfmu (FMI 2.0) or
    pythonfmu3 (FMI 3.0); returns the .fmu."""
    dest.mkdir(parents=True, exist_ok=True)
    run([VENV_BIN / tool, "build", "-f", script, "-d", dest, *project_files])
    fmu = dest / f"{script.stem}.fmu"
    assert fmu.is_file(), f"{tool} build wrote no {fmu.name} in {dest}"
    return fmu


# The identification loop with ideal sensing on both sides (counts_per_rev = 0, dac_bits = 0),
# for comparing a plant of another exporter with ServoPlant under the harness.
IDEAL_RUN = """
name = "{name}"
stop = 60.0
step = 0.001
connections = ["plant.x -> ident.x", "ident.u -> plant.u"]
record = ["plant.x", "plant.x_true", "plant.v_true", "plant.u_applied", "ident.u",
          "ident.gamma1_hat", "ident.gamma2_hat", "ident.b_hat", "ident.gamma1_ls", "ident.gamma2_ls", "ident.b_ls"]

[[fmu]]
name = "plant"
path = "{plant}"
start = {{ counts_per_rev = 0, dac_bits = 0{extra} }}

[[fmu]]
name = "ident"
path = "{ident}"
start = {{ dac_bits = 0 }}
"""


def ideal_run(tmp: Path, name: str, plant: Path, ident: Path, env: dict | None = None, extra: str = "") -> dict[str, np.ndarray]:
    """`servo-harness run` of IDEAL_RUN with `plant` under the identifier archive `ident`;
    `extra` is appended to the plant's start values (", gamma1 = 26.1")."""
    tmp.mkdir(parents=True, exist_ok=True)
    toml = tmp / f"{name}.toml"
    toml.write_text(IDEAL_RUN.format(name=name, plant=plant, ident=ident, extra=extra))
    return harness_run(toml, tmp, env=env)
