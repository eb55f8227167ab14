"""FMUs made by another exporter (pythonfmu) in the harness's importer and master.

- PendulumPlant (tests/pythonfmu/PendulumPlant.py, the physics in pendulum.py beside it):
  ServoPlant's variables, the RK4 of rk4.rs ported to Python. Under the ServoIdentifier,
  with ideal sensing on both sides (counts_per_rev = 0, dac_bits = 0), its position must
  follow ServoPlant's to 1e-12 rad.
- Counter (tests/pythonfmu/Counter.py): another shape, only Integer and Boolean signals and a
  String parameter; `info` lists it and `run` connects two of them.

pythonfmu's binary needs the Python C API from the process that loads it, so the harness runs
these with LD_PRELOAD of this interpreter's libpython (docs/interoperability.md says so);
test_without_libpython_the_error_names_the_missing_symbol checks what happens without.
pythonfmu writes ModelStructure outputs without dependencies (read as "depends on every
input"); both scripts declare theirs in to_xml, or the plant's x would close an algebraic
loop with the identifier's u.
"""

from __future__ import annotations

import numpy as np
import pytest

from servo_testkit import interop, paths, report

SCRIPTS = paths.TESTS_DIR / "pythonfmu"

IDEAL = """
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


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("pythonfmu")
    return {
        "PendulumPlant": interop.pythonfmu_build(SCRIPTS / "PendulumPlant.py", out, interop.PENDULUM),
        "Counter": interop.pythonfmu_build(SCRIPTS / "Counter.py", out),
    }


@pytest.fixture(scope="module")
def preload():
    return {"LD_PRELOAD": str(interop.libpython())}


def test_info_reads_the_pythonfmu_plant(built, preload):
    out = interop.harness("info", built["PendulumPlant"], env=preload).stdout
    assert "generationTool:   PythonFMU 0.7.0" in out, out
    assert "34 of 34 functions resolved" in out, out
    for line in ("x", "x_true", "v_true", "u_applied", "u", "d", "gamma1", "gamma2", "b", "counts_per_rev", "dac_bits"):
        assert any(row.split()[:1] == [line] for row in out.splitlines()), f"{line} missing:\n{out}"
    assert "u_applied <- u" in out, out


def test_without_libpython_the_error_names_the_missing_symbol(built):
    proc = interop.harness("info", built["PendulumPlant"], env={"LD_PRELOAD": ""}, check=False)
    assert proc.returncode != 0
    assert "undefined symbol: " in proc.stderr and "Py" in proc.stderr, proc.stderr


def ideal_run(tmp, name, plant, fmu_dir, env=None, extra=""):
    toml = tmp / f"{name}.toml"
    toml.write_text(IDEAL.format(name=name, plant=plant, ident=fmu_dir / "ServoIdentifier.fmu", extra=extra))
    return interop.harness_run(toml, tmp, env=env)


@pytest.fixture(scope="module")
def servo_run(fmu_dir, tmp_path_factory):
    return ideal_run(tmp_path_factory.mktemp("ideal-servo"), "ideal", fmu_dir / "ServoPlant.fmu", fmu_dir)


def test_the_pythonfmu_plant_follows_servoplant(built, preload, servo_run, fmu_dir, tmp_path):
    py = ideal_run(tmp_path, "ideal", built["PendulumPlant"], fmu_dir, env=preload)
    ref = servo_run
    assert len(py["time"]) == len(ref["time"]) == 60_001
    assert np.max(np.abs(ref["plant.x_true"])) > 0.05, "the compared trajectory is trivial"
    dx = float(np.max(np.abs(py["plant.x"] - ref["plant.x"])))
    report.record("pythonfmu PendulumPlant vs ServoPlant: max |x diff| over 60 s [rad]", dx)
    assert dx <= 1e-12, f"positions differ by up to {dx} rad"
    assert float(np.max(np.abs(py["plant.v_true"] - ref["plant.v_true"]))) <= 1e-7
    for name in ("gamma1_hat", "gamma2_hat", "b_hat", "gamma1_ls", "gamma2_ls", "b_ls"):
        a, b = py["ident." + name][-1], ref["ident." + name][-1]
        assert abs(a - b) <= 1e-9 * abs(b), (name, a, b)


def test_a_slightly_different_plant_is_seen(built, preload, servo_run, fmu_dir, tmp_path):
    """Control: gamma1 off by 1e-6 relative moves the position by more than 1e-9 rad, a thousand
    times the tolerance."""
    py = ideal_run(tmp_path, "ideal_off", built["PendulumPlant"], fmu_dir, env=preload, extra=", gamma1 = 26.000026")
    assert float(np.max(np.abs(py["plant.x"] - servo_run["plant.x"]))) > 1e-9


COUNTERS = """
name = "counters"
stop = 1.0
step = 0.1
connections = ["a.even -> b.enable", "a.count -> b.increment"]
record = ["a.count", "a.even", "a.tag", "b.count", "b.even", "b.tag"]

[[fmu]]
name = "a"
path = "{fmu}"
start = {{ start_count = 1, label = "servo" }}

[[fmu]]
name = "b"
path = "{fmu}"
start = {{ wrap = 7, label = "" }}
"""


def test_info_shows_integer_boolean_and_string_variables(built, preload):
    out = interop.harness("info", built["Counter"], env=preload).stdout
    rows = {r.split()[0]: r.split() for r in out.splitlines()[out.splitlines().index(next(
        l for l in out.splitlines() if l.strip().startswith("name "))) + 1:] if r.strip() and len(r.split()) >= 4}
    assert rows["count"][2:4] == ["Integer", "output"], out
    assert rows["even"][2:4] == ["Boolean", "output"], out
    assert rows["enable"][2:4] == ["Boolean", "input"], out
    assert rows["label"][2:4] == ["String", "parameter"], out
    assert '"none"' in rows["label"], out
    assert not any(r[2] == "Real" for r in rows.values()), out


def test_run_connects_integer_and_boolean_signals(built, preload, tmp_path):
    toml = tmp_path / "counters.toml"
    toml.write_text(COUNTERS.format(fmu=built["Counter"]))
    rec = interop.harness_run(toml, tmp_path, env=preload)
    # The same master by hand: at each point a's outputs go to b's inputs, then both step.
    a, b = 1, 0
    expected = []
    for k in range(11):
        b_enable, b_increment = a % 2 == 0, a
        expected.append((a, a % 2 == 0, 5, b, b % 2 == 0, 0))
        if k == 10:
            break
        a += 1
        b = (b + b_increment) % 7 if b_enable else b
    got = list(zip(*(rec[c].astype(int) for c in ("a.count", "a.even", "a.tag", "b.count", "b.even", "b.tag"))))
    assert [tuple(int(v) for v in e) for e in expected] == [tuple(g) for g in got]
    assert np.allclose(rec["time"], np.arange(11) * 0.1)
