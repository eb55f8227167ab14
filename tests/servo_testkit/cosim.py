"""The two-FMU closed loop, driven through fmpy's FMU2Slave.

At each communication point t_k = k h the master reads the plant's measured position
``x``, sets it as the identifier's input ``x``, reads the identifier's voltage ``u`` (which
depends directly on ``x``), sets it as the plant's input ``u``, then steps both FMUs over
[t_k, t_k + h]. Time is always computed as ``k * h`` from an integer step count, so a run
and its restored continuation see bit-identical communication points.

Value references are resolved once and the ctypes arrays are allocated once; the loop
calls fmpy's raw ``fmi2GetReal``/``fmi2SetReal``/``fmi2DoStep`` wrappers, which still check
every status (fmpy raises ``FMICallException`` on fmi2Error and worse).
"""

from __future__ import annotations

from ctypes import c_double, c_uint
from dataclasses import dataclass

from fmpy.fmi2 import fmi2True

from . import fmu as fmutk

PLANT_RECORDED = ("x", "x_true", "v_true", "u_applied")
IDENTIFIER_RECORDED = (
    "u", "xd", "v", "xe",
    "gamma1_hat", "gamma2_hat", "b_hat",
    "gamma1_ls", "gamma2_ls", "b_ls",
)
#: Column names of a recorded row: the step index, then plant, then identifier outputs.
COLUMNS = ("k",) + tuple(f"plant.{n}" for n in PLANT_RECORDED) + tuple(f"identifier.{n}" for n in IDENTIFIER_RECORDED)

#: Plant parameters of the default experiment (ServoPlant defaults, docs/interface.md).
PLANT_TRUTH = {"gamma1": 26.0, "gamma2": 10.0, "b": 3.0}

ESTIMATES = ("gamma1_hat", "gamma2_hat", "b_hat", "gamma1_ls", "gamma2_ls", "b_ls")


def _vr_array(vrs):
    return (c_uint * len(vrs))(*vrs)


@dataclass
class States:
    """FMU states of both instances at step ``k`` (fmpy's fmi2FMUstate handles)."""

    k: int
    plant: object
    identifier: object


class ClosedLoop:
    def __init__(self, plant: fmutk.FmuInfo, identifier: fmutk.FmuInfo, name: str = "loop",
                 step: float = 1e-3, stop_time: float | None = None, logging_on: bool = False,
                 plant_setup=None, identifier_setup=None):
        self.name = name
        self.h = step
        self.k = 0
        self.plant_info, self.identifier_info = plant, identifier
        self.plant_name, self.identifier_name = f"{name}.plant", f"{name}.identifier"
        self.plant = fmutk.slave(plant, self.plant_name, logging_on=logging_on)
        self.identifier = fmutk.slave(identifier, self.identifier_name, logging_on=logging_on)
        fmutk.initialize(self.plant, stop_time=stop_time, setup=plant_setup)
        fmutk.initialize(self.identifier, stop_time=stop_time, setup=identifier_setup)

        self._p_x = _vr_array([plant.vr("x")])
        self._p_u = _vr_array([plant.vr("u")])
        self._i_x = _vr_array([identifier.vr("x")])
        self._i_u = _vr_array([identifier.vr("u")])
        self._p_rec = _vr_array(plant.vrs(PLANT_RECORDED))
        self._i_rec = _vr_array(identifier.vrs(IDENTIFIER_RECORDED))  # "u" first
        self._x = (c_double * 1)()
        self._u = (c_double * 1)()
        self._p_vals = (c_double * len(PLANT_RECORDED))()
        self._i_vals = (c_double * len(IDENTIFIER_RECORDED))()
        self._freed = False

    @property
    def time(self) -> float:
        return self.k * self.h

    # -- one communication point -------------------------------------------------------

    def exchange(self, record: bool = False):
        """Pass x from the plant to the identifier and u back, at the current time.

        With ``record`` it returns the row (see ``COLUMNS``) read at this point.
        """
        p, i = self.plant, self.identifier
        pc, ic = p.component, i.component
        if record:
            p.fmi2GetReal(pc, self._p_rec, len(PLANT_RECORDED), self._p_vals)
            self._x[0] = self._p_vals[0]
            i.fmi2SetReal(ic, self._i_x, 1, self._x)
            i.fmi2GetReal(ic, self._i_rec, len(IDENTIFIER_RECORDED), self._i_vals)
            self._u[0] = self._i_vals[0]
            p.fmi2SetReal(pc, self._p_u, 1, self._u)
            return (self.k, *self._p_vals, *self._i_vals)
        p.fmi2GetReal(pc, self._p_x, 1, self._x)
        i.fmi2SetReal(ic, self._i_x, 1, self._x)
        i.fmi2GetReal(ic, self._i_u, 1, self._u)
        p.fmi2SetReal(pc, self._p_u, 1, self._u)
        return None

    def run(self, k_end: int, record: bool = False, record_every: int = 1) -> list[tuple]:
        """Exchange and step from the current step ``self.k`` up to ``k_end``.

        Returns the rows recorded at the communication points ``k`` with
        ``k % record_every == 0`` (before stepping from there), if ``record``.
        """
        rows = []
        h = self.h
        p, i = self.plant, self.identifier
        pc, ic = p.component, i.component
        p_step, i_step = p.fmi2DoStep, i.fmi2DoStep
        exchange = self.exchange
        k = self.k
        try:
            for k in range(self.k, k_end):
                if record and k % record_every == 0:
                    self.k = k
                    rows.append(exchange(record=True))
                else:
                    exchange()
                t = k * h
                p_step(pc, t, h, fmi2True)
                i_step(ic, t, h, fmi2True)
        except BaseException:
            self.k = k  # where it failed
            raise
        self.k = k_end
        return rows

    def final(self) -> tuple:
        """Exchange at the current time and return the row read there (no step)."""
        return self.exchange(record=True)

    # -- FMU state ---------------------------------------------------------------------

    def get_states(self) -> States:
        return States(self.k, self.plant.getFMUstate(), self.identifier.getFMUstate())

    def set_states(self, states: States) -> None:
        self.plant.setFMUstate(states.plant)
        self.identifier.setFMUstate(states.identifier)
        self.k = states.k

    def free_states(self, states: States) -> None:
        self.plant.freeFMUstate(states.plant)
        self.identifier.freeFMUstate(states.identifier)

    def serialize(self, states: States) -> tuple[int, bytes, bytes]:
        return (states.k, self.plant.serializeFMUstate(states.plant),
                self.identifier.serializeFMUstate(states.identifier))

    def deserialize(self, serialized: tuple[int, bytes, bytes]) -> States:
        k, plant_bytes, identifier_bytes = serialized
        return States(k, self.plant.deSerializeFMUstate(plant_bytes),
                      self.identifier.deSerializeFMUstate(identifier_bytes))

    # -- end -----------------------------------------------------------------------------

    def free(self) -> None:
        if self._freed:
            return
        self._freed = True
        for fmu in (self.plant, self.identifier):
            try:
                fmu.terminate()
            finally:
                fmu.freeInstance()


def first_difference(rows_a: list[tuple], rows_b: list[tuple]) -> str | None:
    """None if the two trajectories are bit-identical, else where they first differ."""
    if len(rows_a) != len(rows_b):
        return f"lengths differ: {len(rows_a)} vs {len(rows_b)} rows"
    for a, b in zip(rows_a, rows_b):
        if a != b:
            diffs = [f"{c}: {x!r} vs {y!r}" for c, x, y in zip(COLUMNS, a, b) if x != y]
            return f"first difference at step k={a[0]}: " + "; ".join(diffs)
    return None
