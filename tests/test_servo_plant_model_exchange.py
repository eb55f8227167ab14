"""ServoPlant as Model Exchange, under fmpy: both archives (FMI 2.0 and 3.0) validate with
both interfaces; fmpy's own Model Exchange simulation (CVODE, its event handling) follows the
co-simulation plant within the integration tolerance; and the Model Exchange plant,
integrated by a fixed-step loop of its own ME calls, under the co-simulation identifier
identifies the servo within 0.3 % of the truth."""

from __future__ import annotations

import shutil
from ctypes import byref, c_double

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2EventInfo, fmi2True
from fmpy.validation import validate_fmu
from servo_testkit import paths, report

STOP = 2.0
#: fmpy's CVODE at this relative tolerance against the co-simulation plant (RK4 at 1 ms,
#: 1e-12 rad from the exact solution): the worst |x_true| difference over the 2 s swing
#: from x0 = 1 rad is 5e-6 rad; the bound is twice that.
RTOL, BOUND = 1e-8, 1e-5
START = {"x0": 1.0, "u": 0.5}


def archive(version: int):
    folder = paths.fmu_dir() / "fmi3" if version == 3 else paths.fmu_dir()
    path = folder / "ServoPlant.fmu"
    if not path.exists():
        pytest.fail(f"{path} is missing: run `servo-harness package` first")
    return str(path)


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_validates_both_interfaces(version):
    path = archive(version)
    assert validate_fmu(path) == []
    md = read_model_description(path)
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier == "ServoPlant"
    states = [(d.variable.name, d.variable.derivative.name) for d in md.derivatives]
    assert states == [("der(x_true)", "x_true"), ("der(v_true)", "v_true")]
    assert md.numberOfEventIndicators == 1


def last_row_per_time(result):
    """fmpy records a row before and after each event at its time: keep the one after."""
    times = result["time"]
    keep = np.append(times[1:] != times[:-1], True)
    return result[keep]


def simulate(version, fmi_type, **start):
    return simulate_fmu(archive(version), fmi_type=fmi_type, stop_time=STOP, output_interval=1e-3,
                        relative_tolerance=RTOL, start_values={**START, **start},
                        output=["x", "x_true", "v_true"])


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_model_exchange_follows_the_co_simulation_plant(version):
    cs = simulate(version, "CoSimulation")
    me = last_row_per_time(simulate(version, "ModelExchange"))
    assert np.array_equal(me["time"], cs["time"])
    worst = np.max(np.abs(me["x_true"] - cs["x_true"]))
    equal = np.mean(me["x"] == cs["x"])
    report.record(f"FMI {version}.0 ME (CVODE, rtol {RTOL:g}) vs CS over {STOP:g} s: max |x_true| difference", f"{worst:.2e} rad")
    report.record(f"FMI {version}.0 ME vs CS: encoder readings equal", f"{100 * equal:.2f} %")
    assert worst < BOUND
    assert equal > 0.99
    # Control: a plant 0.2 % heavier (gamma1 26.05) is well outside the bound.
    other = last_row_per_time(simulate(version, "ModelExchange", gamma1=26.05))
    assert np.max(np.abs(other["x_true"] - cs["x_true"])) > 10 * BOUND


class MePlant:
    """The FMI 2.0 Model Exchange plant, stepped by classical RK4 over its own derivatives
    with an event update at every communication point (where its encoder samples)."""

    def __init__(self, path):
        md = read_model_description(path)
        self.unzipdir = extract(path)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Model(guid=md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me_plant")
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.x = (c_double * 2)()
        self.dx = (c_double * 2)()
        self.info = fmi2EventInfo()

    def event(self, t):
        f = self.fmu
        f.fmi2SetTime(f.component, t)
        self.info.newDiscreteStatesNeeded = fmi2True
        while self.info.newDiscreteStatesNeeded:
            f.fmi2NewDiscreteStates(f.component, byref(self.info))

    def step(self, t, h, u):
        """From event mode at t (after `event(t)`) to event mode at t + h."""
        f, c, x, dx = self.fmu, self.fmu.component, self.x, self.dx
        f.fmi2EnterContinuousTimeMode(c)
        f.setReal([self.vr["u"]], [u])
        f.fmi2GetContinuousStates(c, x, 2)
        x0 = (x[0], x[1])

        def deriv(time, s0, s1):
            x[0], x[1] = s0, s1
            f.fmi2SetTime(c, time)
            f.fmi2SetContinuousStates(c, x, 2)
            f.fmi2GetDerivatives(c, dx, 2)
            return dx[0], dx[1]

        k1 = deriv(t, *x0)
        k2 = deriv(t + h / 2, x0[0] + h / 2 * k1[0], x0[1] + h / 2 * k1[1])
        k3 = deriv(t + h / 2, x0[0] + h / 2 * k2[0], x0[1] + h / 2 * k2[1])
        k4 = deriv(t + h, x0[0] + h * k3[0], x0[1] + h * k3[1])
        new = [x0[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(2)]
        x[0], x[1] = new
        f.fmi2SetTime(c, t + h)
        f.fmi2SetContinuousStates(c, x, 2)
        assert f.completedIntegratorStep() == (False, False), "no step event, no termination"
        f.fmi2EnterEventMode(c)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


def test_the_model_exchange_plant_under_the_co_simulation_identifier_identifies_the_servo():
    h, steps = 1e-3, 60_000
    plant = MePlant(archive(2))
    path = str(paths.fmu_dir() / "ServoIdentifier.fmu")
    md = read_model_description(path)
    unzipdir = extract(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ident = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="ServoIdentifier", instanceName="ident")
    ident.instantiate()
    ident.setupExperiment(startTime=0.0)
    ident.enterInitializationMode()
    ident.exitInitializationMode()
    x_vr, u_vr = [plant.vr["x"]], [vr["u"]]
    for k in range(steps):
        t = k * h
        plant.event(t)
        x = plant.fmu.getReal(x_vr)
        ident.setReal([vr["x"]], x)
        u, = ident.getReal(u_vr)
        plant.step(t, h, u)
        ident.doStep(t, h)
    truth = {"gamma1": 26.0, "gamma2": 10.0, "b": 3.0}
    names = [f"{p}_{m}" for m in ("hat", "ls") for p in truth]
    final = dict(zip(names, ident.getReal([vr[n] for n in names])))
    plant.close()
    ident.terminate()
    ident.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)
    for name, value in final.items():
        error = value / truth[name.rsplit("_", 1)[0]] - 1
        report.record(f"ME plant (RK4 loop over fmpy's FMU2Model) + CS identifier: {name} at 60 s", f"{value:.6g} ({100 * error:+.3f}%)")
        assert abs(error) < 3e-3, (name, value)


@pytest.mark.parametrize("version", [2, 3])
def test_coulomb_friction_stops_the_shaft_at_a_state_event(version):
    """A lightly damped swing under Coulomb friction: fmpy locates the friction indicator's
    zero crossings, the shaft sticks (velocity exactly 0, indicator positive: the net force is
    within the friction's reach) near where the co-simulation plant's RK4 of sign(v) ends up
    chattering around v = 0."""
    start = {"x0": 1.0, "gamma2": 0.5, "coulomb": 2.0}
    kw = dict(stop_time=3.0, output_interval=1e-3, output=["x_true", "v_true", "friction_indicator"])
    me = simulate_fmu(archive(version), fmi_type="ModelExchange", relative_tolerance=RTOL, start_values=start, **kw)
    cs = simulate_fmu(archive(version), fmi_type="CoSimulation", start_values=start, **kw)
    # fmpy records a row before and after each event: the encoder's time event at every output
    # point (all but the first) and the state events; these are the rows beyond the first kind.
    events = len(me) - (2 * len(cs) - 1)
    report.record(f"FMI {version}.0 ME with coulomb = 2: stuck at x_true", f"{me['x_true'][-1]:.5f} rad (CS {cs['x_true'][-1]:.5f}), {events} rows at state events")
    assert me["v_true"][-1] == 0.0 and me["friction_indicator"][-1] > 0.0
    assert abs(me["x_true"][-1] - cs["x_true"][-1]) < 1e-3
    assert 0 < events < 50, "a few state events, no chattering"
    # Control: without friction the same swing is still moving at 3 s.
    free = simulate_fmu(archive(version), fmi_type="ModelExchange", relative_tolerance=RTOL, start_values={**start, "coulomb": 0.0}, **kw)
    assert abs(free["v_true"][-1]) > 1e-2


def test_bench_measures_fmpys_model_exchange_simulation_beside_the_harness():
    """`bench` times fmpy's own Model Exchange simulation of the plant (CVODE and fmpy's Euler)
    beside the harness's integrators on the same runs: fmpy's CVODE ends where the harness's
    dopri5 does within the tolerance, and the two explicit Eulers at the communication step
    end on the same value to rounding (they take the same steps of the same model)."""
    import json
    from servo_testkit import interop

    proc = interop.run([interop.harness_bin(), "bench", "--no-build", "--dist", paths.fmu_dir(), "--duration", "0.2",
                        "--repeats", "1", "--latency-steps", "1000", "--json"])
    me = json.loads(proc.stdout)["model_exchange"]
    assert me["fmpy_note"] is None, me["fmpy_note"]
    ours = {p["path"]: p for p in me["plant_alone"]}
    assert list(ours) == ["co-simulation", "me euler", "me rk4", "me dopri5"]
    fmpy = {f["solver"]: f for f in me["fmpy"]}
    assert sorted(fmpy) == ["cvode", "euler"]
    # CVODE at rtol 1e-6 ends 6.7e-6 rad from dopri5 (and from the co-simulation plant's RK4).
    assert abs(fmpy["cvode"]["final_x_true"] - ours["me dopri5"]["final_x_true"]) < 2e-5
    assert abs(fmpy["euler"]["final_x_true"] - ours["me euler"]["final_x_true"]) < 1e-12
    # Euler is not RK4: the comparison above would see a different integrator.
    assert abs(ours["me euler"]["final_x_true"] - ours["me rk4"]["final_x_true"]) > 1e-6
    for f in fmpy.values():
        assert f["ns_per_point"] > 0 and f["over_harness"] > 0
