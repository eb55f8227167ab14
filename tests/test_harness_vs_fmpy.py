"""The harness's master and a Python loop driving the same FMUs with fmpy produce the same
trajectories, for the same ordering and step (master/README.md, "The master's calling
sequence"): the paper's identification experiment file, run by ``servo-harness run``,
against ``servo_testkit.cosim.ClosedLoop``'s exchange over the same 60 s at 1 ms.

"The same step" means what the harness does: communication points t_k = k h and steps
t_{k+1} - t_k (which differ from h in the last bits; a loop stepping by exactly h drifts
from the harness by about 1e-11 over 60 s, through the DAC's rounding). The harness records
after it has propagated the connections at t_k, so its ``plant.u_applied`` is already the
DAC output of u_k, which the fmpy loop, recording before it sets u, sees at t_{k+1}.
"""

from __future__ import annotations

import csv
import subprocess

import pytest

from servo_testkit import paths
from fmpy.fmi2 import fmi2True

from servo_testkit.cosim import COLUMNS, ClosedLoop

HARNESS = paths.release_bin("servo-harness")
EXPERIMENT = paths.REPO_ROOT / "harness" / "experiments" / "identify.toml"
STEPS = 60_000

#: ClosedLoop's column -> the harness's CSV column.
SHARED = {c: c.replace("identifier.", "ident.") for c in COLUMNS[1:]
          if c.replace("identifier.", "ident.") in {
              "plant.x", "plant.x_true", "plant.v_true", "plant.u_applied",
              "ident.u", "ident.xd", "ident.xe",
              "ident.gamma1_hat", "ident.gamma2_hat", "ident.b_hat",
              "ident.gamma1_ls", "ident.gamma2_ls", "ident.b_ls"}}


@pytest.fixture(scope="module")
def harness_rows(fmu_dir, tmp_path_factory):
    if not HARNESS.is_file():
        pytest.fail(f"{HARNESS} is missing: build it with `cargo build --release -p harness` "
                    "(scripts/test.sh does)", pytrace=False)
    out = tmp_path_factory.mktemp("harness")
    proc = subprocess.run(
        [str(HARNESS), "run", str(EXPERIMENT), "--out", str(out),
         "--fmu", f"plant={fmu_dir / 'ServoPlant.fmu'}", "--fmu", f"ident={fmu_dir / 'ServoIdentifier.fmu'}"],
        capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, f"servo-harness run failed:\n{proc.stdout}\n{proc.stderr}"
    with (out / "identify.csv").open(newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


@pytest.fixture(scope="module")
def fmpy_rows(plant, identifier):
    loop = ClosedLoop(plant, identifier, name="vs-harness", step=1e-3, stop_time=60.0)
    h = loop.h
    p, i = loop.plant, loop.identifier
    rows = []
    try:
        for k in range(STEPS):
            rows.append(loop.exchange(record=True))
            t, t_next = k * h, (k + 1) * h
            p.fmi2DoStep(p.component, t, t_next - t, fmi2True)
            i.fmi2DoStep(i.component, t, t_next - t, fmi2True)
            loop.k = k + 1
        rows.append(loop.final())
    finally:
        loop.free()
    return rows


def test_both_runs_cover_the_same_communication_points(harness_rows, fmpy_rows):
    assert len(harness_rows) == len(fmpy_rows) == STEPS + 1
    for k in (0, 1, 12_345, STEPS):
        assert harness_rows[k]["time"] == pytest.approx(k * 1e-3, abs=1e-12)


def test_harness_trajectories_equal_the_fmpy_loop(harness_rows, fmpy_rows):
    assert len(SHARED) == 13, SHARED
    worst = {}
    for k, row_h in enumerate(harness_rows):
        values_p = dict(zip(COLUMNS, fmpy_rows[k]))
        if k + 1 < len(fmpy_rows):
            values_p["plant.u_applied"] = dict(zip(COLUMNS, fmpy_rows[k + 1]))["plant.u_applied"]
        for ours, theirs in SHARED.items():
            if theirs == "plant.u_applied" and k == len(harness_rows) - 1:
                continue
            diff = abs(row_h[theirs] - values_p[ours])
            if diff > worst.get(theirs, (-1.0,))[0]:
                worst[theirs] = (diff, k)
    largest = max(d for d, _ in worst.values())
    print("largest difference harness vs fmpy over 60 s:", largest,
          {name: d for name, (d, _) in worst.items() if d > 0})
    # Bit for bit: the CSV holds the shortest text that reads back as the same double.
    bad = {name: w for name, w in worst.items() if w[0] > 0.0}
    assert not bad, f"harness and fmpy differ (difference, step): {bad}"
    # The runs move: equality of two constant trajectories would prove nothing.
    assert max(abs(r["plant.x_true"]) for r in harness_rows) > 0.1
    assert abs(harness_rows[-1]["ident.gamma1_hat"] - 13.0) > 5.0
