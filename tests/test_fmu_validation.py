"""The FMU archives pass two validators this project did not write: fmpy's
``validate_fmu`` and fmu-manipulation-toolbox's ``fmutool -check``.

Each validator is also shown a deliberately broken copy, so these tests are known to be
able to fail.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

ANSI = re.compile(r"\x1b\[[0-9;]*m")
# fmutool prints "LEVEL    | message"
FMUTOOL_LINE = re.compile(r"^(DEBUG|INFO|WARNING|ERROR|CRITICAL)\s*\|\s?(.*)$")


def fmutool_executable() -> str:
    candidate = Path(sys.executable).parent / "fmutool"
    if candidate.is_file():
        return str(candidate)
    found = shutil.which("fmutool")
    if not found:
        pytest.fail("fmutool (fmu-manipulation-toolbox) is not installed in this environment", pytrace=False)
    return found


def fmutool_check(fmu_path: Path) -> tuple[int, list[tuple[str, str]], str]:
    proc = subprocess.run(
        [fmutool_executable(), "-input", str(fmu_path), "-check"],
        capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL,
    )
    text = ANSI.sub("", proc.stdout + proc.stderr)
    lines = [(m.group(1), m.group(2)) for m in map(FMUTOOL_LINE.match, text.splitlines()) if m]
    return proc.returncode, lines, text


def broken_copy(fmu_path: Path, dest: Path) -> Path:
    """The FMU with a second variable renamed to the first one's name (names must be
    unique: FMI 2.0 section 2.2.7), everything else unchanged."""
    out = dest / f"broken-{fmu_path.name}"
    with zipfile.ZipFile(fmu_path) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode("utf-8")
                names = re.findall(r'<ScalarVariable\s+name="([^"]+)"', text)
                assert len(names) >= 2, "expected at least two variables"
                text = text.replace(f'name="{names[1]}"', f'name="{names[0]}"', 1)
                data = text.encode("utf-8")
            dst.writestr(item, data)
    return out


def test_fmpy_validate_fmu_reports_no_problem(each_fmu):
    problems = validate_fmu(str(each_fmu.path))
    assert problems == [], f"fmpy.validate_fmu({each_fmu.path.name}):\n" + "\n".join(problems)


def test_fmutool_check_passes(each_fmu):
    code, lines, text = fmutool_check(each_fmu.path)
    assert code == 0, f"fmutool -check exited with {code}:\n{text}"
    complaints = [f"{level}: {msg}" for level, msg in lines if level in ("WARNING", "ERROR", "CRITICAL")]
    assert not complaints, "fmutool -check complained:\n" + "\n".join(complaints)
    messages = [msg for _, msg in lines]
    # Both built-in checkers ran and said so.
    assert "This FMU seems to be compliant with FMI-2.0." in messages, text
    assert "No semantic error against the FMI-2 standard." in messages, text


def test_validators_reject_a_broken_copy(each_fmu, tmp_path):
    broken = broken_copy(each_fmu.path, tmp_path)
    problems = validate_fmu(str(broken))
    assert problems, "fmpy.validate_fmu accepted an FMU with a duplicate variable name"
    code, lines, text = fmutool_check(broken)
    assert code != 0, f"fmutool -check accepted an FMU with a duplicate variable name:\n{text}"
    assert any(level == "ERROR" for level, _ in lines), text


def test_archive_layout(each_fmu):
    """binaries/linux64/<modelIdentifier>.so and modelDescription.xml at the root, with
    forward slashes only (fmpy checks the slashes too)."""
    with zipfile.ZipFile(each_fmu.path) as z:
        names = z.namelist()
    assert "modelDescription.xml" in names
    assert f"binaries/linux64/{each_fmu.model_identifier}.so" in names, names
    assert not [n for n in names if "\\" in n or n.startswith("/") or ".." in n.split("/")], names
