"""The project's Model Exchange test FMUs (``tests/test-fmus/me``, FMI 2.0 and 3.0) run by
``servo-harness run`` (Dormand-Prince 5(4)) and by fmpy's ``simulate_fmu(...,
fmi_type="ModelExchange")`` (CVODE) at the same relative tolerance 1e-6, each against the
exact solution or closed form, and against each other within a stated bound (the figures in
the comments were measured; each bound is a few times the larger of the two errors).
``target/release/write-me-fmus`` (built with the workspace) writes the archives.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu

from servo_testkit import docs, interop, paths

TOLERANCE = 1e-6
VERSIONS = ["", "-fmi3"]
DOC = paths.REPO_ROOT / "docs" / "interoperability.md"


def documented(model: str, harness_error: float, fmpy_error: float):
    """docs/interoperability.md's table gives these errors, to two significant digits."""
    row = docs.table(DOC, "| model | exact or reference |")
    cells = next(v for k, v in row.items() if k.startswith(model))
    for cell, value in zip(cells[1:3], (harness_error, fmpy_error)):
        assert cell == f"{value:.1e}".replace("e-0", "e-"), f"{DOC.name}, {model}: {cell!r} where the test measured {value:.1e}"


@pytest.fixture(scope="module")
def me_fmus(tmp_path_factory):
    exe = paths.release_bin("write-me-fmus")
    if not exe.is_file():
        pytest.fail(f"{exe} is missing: run `cargo build --release --workspace` (scripts/test.sh does)", pytrace=False)
    out = tmp_path_factory.mktemp("me-fmus")
    interop.run([exe, out])
    return out


def harness(fmu, out, stop, step, record, tolerance=TOLERANCE, solver='"dopri5"'):
    """The unit `m` of `fmu` run by the harness, recording `record`; `solver` as TOML."""
    columns = ", ".join(f'"m.{r}"' for r in record)
    exp = out / "me.toml"
    exp.write_text(
        f'stop = {stop}\nstep = {step}\ntolerance = {tolerance}\nsolver = {solver}\nrecord = [{columns}]\n\n'
        f'[[fmu]]\nname = "m"\npath = "{fmu}"\ninterface = "me"\n'
    )
    return interop.harness_run(exp, out / "out")


def fmpy_me(fmu, stop, step, record, **kw):
    return simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=stop, output_interval=step,
                        relative_tolerance=TOLERANCE, output=record, **kw)


def on_grid(result, step):
    """fmpy's rows at the output grid, the last of each time (fmpy adds rows at events)."""
    t = result["time"]
    _, first_reversed = np.unique(t[::-1], return_index=True)
    last = len(t) - 1 - first_reversed
    return result[[i for i in sorted(last) if abs(t[i] / step - round(t[i] / step)) < 1e-9]]


@pytest.mark.parametrize("version", VERSIONS)
def test_dahlquist_against_the_exact_solution_and_fmpy(me_fmus, tmp_path, version):
    fmu = me_fmus / f"Dahlquist{version}.fmu"
    h = harness(fmu, tmp_path, 10.0, 0.1, ["x"])
    exact = np.exp(-h["time"])
    f = on_grid(fmpy_me(fmu, 10.0, 0.1, ["x"]), 0.1)
    assert np.array_equal(f["time"], h["time"])
    # The harness: 1.1e-9 (its steps are cut at the 0.1 s points); CVODE: 4.4e-6.
    print(f"Dahlquist{version}: harness {np.max(np.abs(h['m.x'] - exact)):.2e}, fmpy {np.max(np.abs(f['x'] - exact)):.2e}")
    assert np.max(np.abs(h["m.x"] - exact)) <= TOLERANCE
    assert np.max(np.abs(f["x"] - exact)) <= 1e-5
    documented("Dahlquist", np.max(np.abs(h["m.x"] - exact)), np.max(np.abs(f["x"] - exact)))
    assert np.max(np.abs(h["m.x"] - f["x"])) <= 1e-5
    # Control: at 1e-3 the harness's error is beyond the 1e-6 bound.
    loose = harness(fmu, tmp_path, 10.0, 1.0, ["x"], tolerance=1e-3)
    assert np.max(np.abs(loose["m.x"] - np.exp(-loose["time"]))) > TOLERANCE


def bounce_times(n, e=0.7):
    """h(0) = 1, g = 9.81: t1 = sqrt(2 / g), then 2 e^k t1 apart."""
    t1 = np.sqrt(2 / 9.81)
    times = [t1]
    for k in range(1, n):
        times.append(times[-1] + 2 * e ** k * t1)
    return np.array(times)


@pytest.mark.parametrize("version", VERSIONS)
def test_bouncing_ball_against_the_closed_form_and_fmpy(me_fmus, tmp_path, version):
    fmu = me_fmus / f"BouncingBall{version}.fmu"
    h = harness(fmu, tmp_path, 3.0, 0.01, ["h", "v", "bounces"])
    r = fmpy_me(fmu, 3.0, 0.01, ["h", "v", "bounces"])
    changed = np.nonzero(np.diff(r["bounces"]))[0] + 1
    fmpy_bounces = r["time"][changed]
    # Both see the 11 bounces before the ball rests (the harness's times are checked against
    # the closed form to 5e-9 s in master/tests/model_exchange.rs); CVODE's are 1.1e-4 s off.
    print(f"BouncingBall{version}: fmpy's bounces off the closed form by {np.max(np.abs(fmpy_bounces - bounce_times(11))):.2e} s")
    assert h["m.bounces"][-1] == r["bounces"][-1] == 11
    assert np.max(np.abs(fmpy_bounces - bounce_times(11))) < 1e-3
    # Control: with e = 0.69 the closed form is further off than the bound.
    assert np.max(np.abs(fmpy_bounces - bounce_times(11, e=0.69))) > 1e-3
    f = on_grid(r, 0.01)
    # The height at the 0.01 s points: within 1.2e-5 of each other (measured).
    assert np.max(np.abs(np.interp(f["time"], h["time"], h["m.h"]) - f["h"])) < 1e-4


@pytest.mark.parametrize("version", VERSIONS)
def test_van_der_pol_against_a_reference_and_fmpy(me_fmus, tmp_path, version):
    fmu = me_fmus / f"VanDerPol{version}.fmu"
    reference = harness(fmu, tmp_path, 20.0, 0.1, ["x0", "x1"], tolerance=1e-12)
    h = harness(fmu, tmp_path, 20.0, 0.1, ["x0", "x1"])
    f = on_grid(fmpy_me(fmu, 20.0, 0.1, ["x0", "x1"]), 0.1)
    worst = lambda a, b: max(np.max(np.abs(a[f"m.{n}"] - b[n])) for n in ("x0", "x1"))
    ref = {n: reference[f"m.{n}"] for n in ("x0", "x1")}
    # Against the 1e-12 run: the harness 3.1e-5, CVODE 1.1e-4; between them 1.3e-4.
    print(f"VanDerPol{version}: harness {worst(h, ref):.2e}, fmpy {worst({f'm.{n}': f[n] for n in ('x0', 'x1')}, ref):.2e}")
    assert worst(h, ref) < 1e-4
    documented("VanDerPol", worst(h, ref), worst({f"m.{n}": f[n] for n in ("x0", "x1")}, ref))
    assert worst({f"m.{n}": f[n] for n in ("x0", "x1")}, ref) < 5e-4
    assert worst(h, {n: f[n] for n in ("x0", "x1")}) < 5e-4
    # Control: mu = 1.01 moves the trajectory beyond the bound.
    other = on_grid(fmpy_me(fmu, 20.0, 0.1, ["x0", "x1"], start_values={"mu": 1.01}), 0.1)
    assert worst(h, {n: other[n] for n in ("x0", "x1")}) > 5e-4


@pytest.mark.parametrize("version", VERSIONS)
def test_stair_time_events_are_exact_in_both(me_fmus, tmp_path, version):
    fmu = me_fmus / f"Stair{version}.fmu"
    h = harness(fmu, tmp_path, 3.0, 0.3, ["x", "y"])
    assert np.array_equal(h["m.y"], np.floor(h["time"] / 0.5))
    r = fmpy_me(fmu, 3.0, 0.3, ["x", "y"])
    steps = sorted(set(r["time"][np.nonzero(np.diff(r["y"]))[0] + 1]))
    assert steps == [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]


@pytest.mark.parametrize("version", VERSIONS)
def test_a_unit_without_states_in_both(me_fmus, tmp_path, version):
    """Ticker has no continuous state and answers any state-vector call with an error (control:
    fmpy's fmi*GetContinuousStates on it fails), as FMUs without states may: it validates, and
    the harness and fmpy count its time events alike."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model
    from fmpy.validation import validate_fmu

    fmu = me_fmus / f"Ticker{version}.fmu"
    assert validate_fmu(str(fmu)) == []
    h = harness(fmu, tmp_path, 3.0, 0.3, ["y"])
    assert np.array_equal(h["m.y"], np.floor(h["time"] / 0.5))
    r = on_grid(fmpy_me(fmu, 3.0, 0.3, ["y"]), 0.3)
    assert np.array_equal(r["y"], h["m.y"])
    md = read_model_description(str(fmu))
    unzipdir = extract(str(fmu))
    cls = FMU3Model if version else FMU2Model
    m = cls(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="Ticker", instanceName="control")
    m.instantiate()
    with pytest.raises(Exception, match="GetContinuousStates"):
        if version:
            m.getContinuousStates(None, 0)
        else:
            m.fmi2GetContinuousStates(m.component, None, 0)
    m.freeInstance()


def test_step_events_in_both(me_fmus, tmp_path):
    """FMI 2.0 only: fmpy 0.3's FMI 3.0 Model Exchange loop does not act on the step events
    fmi3CompletedIntegratorStep asks for (its y stays 0). A step event comes at the end of
    an integrator step: with 0.5 s communication steps and x' = 1 both solvers step to the
    points, and reach the levels 0.3, 0.6, 0.9 and 1.2 one at a time at 0.5, 1, 1.5 and 2 s."""
    fmu = me_fmus / "StepEvent.fmu"
    h = harness(fmu, tmp_path, 2.0, 0.5, ["y"])
    r = fmpy_me(fmu, 2.0, 0.5, ["y"])
    assert h["m.y"][-1] == r["y"][-1] == 4
    # Control: RK4 steps of 0.1 s end at (or just past) each level, so all six are handled.
    rk4 = harness(fmu, tmp_path, 2.0, 0.5, ["y"], solver='{ method = "rk4", step = 0.1 }')
    assert rk4["m.y"][-1] == 6


def test_info_shows_the_model_exchange_interface(me_fmus):
    out = interop.harness("info", me_fmus / "BouncingBall.fmu").stdout
    assert out.splitlines()[0] == "BouncingBall (FMI 2.0, Model Exchange)", out
    assert "BouncingBall.so (35 of 35 functions resolved)" in out and "continuous states: 2 (h, v)" in out, out
