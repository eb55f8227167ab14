"""Fixtures shared by all Python tests.

The FMUs under test are the real archives in ``dist/`` (``servo-harness package`` writes
them; ``scripts/test.sh`` runs that first), or in the folder named by ``SERVO_FMU_DIR``.
They are extracted once per session.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import pytest
from fmpy.fmi1 import FMICallException

from servo_testkit import fmu as fmutk
from servo_testkit import interop, logs, paths, report
from servo_testkit.masters import Runs
from servo_testkit.cosim import COLUMNS, ClosedLoop, States


@pytest.fixture(scope="session")
def fmu_dir():
    folder = paths.fmu_dir()
    missing = [f"{name}.fmu" for name in paths.FMU_NAMES if not (folder / f"{name}.fmu").is_file()]
    if missing:
        pytest.fail(
            f"missing {', '.join(missing)} in {folder}: run `cargo run --release -p harness -- package` "
            f"(scripts/test.sh does) or point SERVO_FMU_DIR at a folder holding both FMUs",
            pytrace=False,
        )
    return folder


@pytest.fixture(scope="session")
def ssp_dir(fmu_dir, tmp_path_factory):
    """`servo-harness ssp` of the FMUs under test: identify.ssp and disturbance.ssp."""
    out = tmp_path_factory.mktemp("ssp")
    proc = interop.harness("ssp", "--out", out, "--dist", fmu_dir)
    for name in ("identify", "disturbance"):
        assert (out / f"{name}.ssp").is_file(), proc.stdout
    return out


@pytest.fixture(scope="session")
def runs(ssp_dir, fmu_dir, tmp_path_factory) -> Runs:
    """Runs of the experiments in the harness and in other masters, each made once."""
    return Runs(ssp_dir, fmu_dir, tmp_path_factory.mktemp("master-runs"))


@pytest.fixture(scope="session")
def pythonfmu3_plant(tmp_path_factory):
    """tests/pythonfmu3/PendulumPlant.py built by pythonfmu3 once per session: an FMI 3.0
    plant from another exporter, for any test that runs it (fmpy here, the harness too)."""
    return interop.pythonfmu_build(paths.TESTS_DIR / "pythonfmu3" / "PendulumPlant.py", tmp_path_factory.mktemp("pythonfmu3"),
                                   interop.PENDULUM, tool="pythonfmu3")


@pytest.fixture(scope="session")
def fmus(fmu_dir, tmp_path_factory) -> dict[str, fmutk.FmuInfo]:
    """Both FMUs, extracted once: {"ServoPlant": FmuInfo, "ServoIdentifier": FmuInfo}."""
    root = tmp_path_factory.mktemp("fmus")
    loaded = {}
    for name in paths.FMU_NAMES:
        info = fmutk.load(fmu_dir / f"{name}.fmu", root / name)
        assert info.model_identifier == name, f"{name}.fmu has modelIdentifier {info.model_identifier!r}"
        loaded[name] = info
    return loaded


@pytest.fixture(scope="session")
def plant(fmus) -> fmutk.FmuInfo:
    return fmus["ServoPlant"]


@pytest.fixture(scope="session")
def identifier(fmus) -> fmutk.FmuInfo:
    return fmus["ServoIdentifier"]


@pytest.fixture(params=paths.FMU_NAMES)
def each_fmu(request, fmus) -> fmutk.FmuInfo:
    """Parametrizes a test over both FMUs (function scope, so pytest keeps the file order)."""
    return fmus[request.param]


@dataclass
class ReferenceRun:
    """The default experiment (60 s at 1 ms, all defaults) run once through fmpy.

    The FMU states of both instances are taken at 30 s, at the communication point before
    the values are exchanged; every row from 30 s to 40 s is recorded so that tests can
    compare a restored continuation against it.
    """

    loop: ClosedLoop
    states_30: States
    serialized_30: tuple[int, bytes, bytes]
    rows_30_40: list[tuple]
    rows: list[tuple]  # every 10 ms over 0..60 s, plus the final row at 60 s
    final: dict[str, float]  # identifier outputs read at 60 s
    wall_time: float  # seconds for the 60 000 steps, state snapshot excluded
    # Where the loop stood when the fixture ended: tests that rewind `loop` (test_fmu_state.py)
    # must not change what the others read of the reference run.
    end_step: int
    end_time: float

    K_SAVE = 30_000
    K_COMPARE_END = 40_000
    K_END = 60_000


@pytest.fixture(scope="session")
def reference_run(plant, identifier):
    loop = ClosedLoop(plant, identifier, name="reference", step=1e-3, stop_time=60.0)
    R = ReferenceRun
    try:
        t0 = time.perf_counter()
        rows = loop.run(R.K_SAVE, record=True, record_every=10)
        t_first = time.perf_counter() - t0
        states = loop.get_states()
        serialized = loop.serialize(states)
        t1 = time.perf_counter()
        rows_30_40 = loop.run(R.K_COMPARE_END, record=True)
        rows += rows_30_40[::10]
        rows += loop.run(R.K_END, record=True, record_every=10)
        last = loop.final()
        rows.append(last)
        wall = t_first + (time.perf_counter() - t1)
    except FMICallException as e:
        log = "\n".join(str(m) for name in (loop.plant_name, loop.identifier_name) for m in logs.messages(name)[-10:])
        loop.free()
        pytest.fail(f"the default closed-loop run failed at t = {loop.time:.3f} s: {e}\nlast log messages:\n{log}",
                    pytrace=False)
    except BaseException:
        loop.free()
        raise
    final = {c.removeprefix("identifier."): v for c, v in zip(COLUMNS, last) if c.startswith("identifier.")}
    report.record("fmpy closed loop, 60 000 steps of 1 ms: wall time [s]", wall)
    yield R(loop, states, serialized, rows_30_40, rows, final, wall, loop.k, loop.time)
    loop.free_states(states)
    loop.free()


def pytest_terminal_summary(terminalreporter):
    entries = report.entries()
    if entries:
        terminalreporter.section("servo measurements")
        width = max(len(k) for k, _ in entries)
        for key, value in entries:
            terminalreporter.write_line(f"{key:<{width}}  {value}")
