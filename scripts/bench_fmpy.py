#!/usr/bin/env python3
"""The fmpy side of `servo-harness bench`: drives ServoPlant.fmu and ServoIdentifier.fmu with
fmpy's FMU2Slave in the harness master's order and prints one JSON line with the wall time per
communication step.

At every communication point t_k = k h (the last one clamped to the stop time, as the harness
master does): get the plant's x, set the identifier's x, get the identifier's u, set the
plant's u; then, unless t_k is the stop time, doStep(t_k, h_k) on the plant, then on the
identifier. Start values are the identify experiment's (plant gamma1 = 26, gamma2 = 10,
b = 3; identifier reference = 1, track = 0). Timed from setupExperiment to terminate, like the
harness's run; instantiation and extraction are not timed.

    python scripts/bench_fmpy.py --plant dist/ServoPlant.fmu --ident dist/ServoIdentifier.fmu \
        --duration 60 --step 0.001 --repeats 1
"""

import argparse
import json
import shutil
import struct
import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

FINAL_PLANT = ["x_true", "v_true"]
FINAL_IDENT = ["gamma1_hat", "gamma2_hat", "b_hat", "gamma1_ls", "gamma2_ls", "b_ls"]


class Unit:
    def __init__(self, path, name):
        self.md = read_model_description(path)
        self.dir = extract(path)
        self.vrs = {v.name: v.valueReference for v in self.md.modelVariables}
        self.name = name

    def instantiate(self):
        fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        fmu.instantiate()
        return fmu

    def cleanup(self):
        shutil.rmtree(self.dir, ignore_errors=True)


def time_grid(duration, h):
    """The master's communication points: t_k = k h, clamped to the stop time."""
    points = [0.0]
    k = 0
    t = 0.0
    while t < duration:
        nxt = (k + 1) * h
        if nxt >= duration or duration - nxt < 1e-9 * h:
            nxt = duration
        points.append(nxt)
        t = nxt
        k += 1
    return points


def run(plant_unit, ident_unit, duration, h):
    plant = plant_unit.instantiate()
    ident = ident_unit.instantiate()
    pv, iv = plant_unit.vrs, ident_unit.vrs
    points = time_grid(duration, h)
    vr_px, vr_pu = [pv["x"]], [pv["u"]]
    vr_ix, vr_iu = [iv["x"]], [iv["u"]]
    get_p, set_p, step_p = plant.getReal, plant.setReal, plant.doStep
    get_i, set_i, step_i = ident.getReal, ident.setReal, ident.doStep

    t0 = time.perf_counter_ns()
    for fmu in (plant, ident):
        fmu.setupExperiment(startTime=0.0, stopTime=duration)
    plant.setReal([pv["gamma1"], pv["gamma2"], pv["b"]], [26.0, 10.0, 3.0])
    ident.setInteger([iv["reference"], iv["track"]], [1, 0])
    for fmu in (plant, ident):
        fmu.enterInitializationMode()
    for fmu in (plant, ident):
        fmu.exitInitializationMode()
    last = len(points) - 1
    for k, t in enumerate(points):
        set_i(vr_ix, get_p(vr_px))
        set_p(vr_pu, get_i(vr_iu))
        if k == last:
            break
        hk = points[k + 1] - t
        step_p(t, hk)
        step_i(t, hk)
    final = plant.getReal([pv[n] for n in FINAL_PLANT]) + ident.getReal([iv[n] for n in FINAL_IDENT])
    for fmu in (plant, ident):
        fmu.terminate()
    wall_ns = time.perf_counter_ns() - t0
    for fmu in (plant, ident):
        fmu.freeInstance()
    return wall_ns / last, final


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plant", required=True)
    ap.add_argument("--ident", required=True)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--repeats", type=int, default=1)
    a = ap.parse_args()
    plant_unit, ident_unit = Unit(a.plant, "plant"), Unit(a.ident, "ident")
    try:
        samples, final = [], None
        for _ in range(max(1, a.repeats)):
            ns, final = run(plant_unit, ident_unit, a.duration, a.step)
            samples.append(ns)
    finally:
        plant_unit.cleanup()
        ident_unit.cleanup()
    # The final values as the bits of each double, so the comparison with the harness is exact.
    bits = [struct.unpack("<Q", struct.pack("<d", v))[0] for v in final]
    print(json.dumps({"samples_ns_per_step": samples, "final": final, "final_bits": bits, "python": sys.version.split()[0]}))


if __name__ == "__main__":
    main()
