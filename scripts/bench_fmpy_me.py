#!/usr/bin/env python3
"""The fmpy side of `servo-harness bench`'s Model Exchange figures: fmpy's own Model Exchange
simulation of ServoPlant.fmu (`simulate_fmu(..., fmi_type="ModelExchange")`), with CVODE at the
bench's relative tolerance and with fmpy's fixed-step Euler at the communication step. The
plant alone, from x0 = 1 rad under u = 0.5 V, x, x_true and v_true recorded at every output
point (one per communication step, events not recorded), as the harness's plant-alone runs.

Timed around `simulate_fmu` on the archive extracted once, with its model description read
once (so the figure is instantiation to termination, as the harness's); prints one JSON line:
per solver, the wall time per recorded point of every repeat, the rows and the final x_true.

    python scripts/bench_fmpy_me.py --plant dist/ServoPlant.fmu --duration 60 --step 0.001 \
        --tolerance 1e-6 --repeats 1
"""

import argparse
import json
import shutil
import time

from fmpy import extract, read_model_description, simulate_fmu

START = {"x0": 1.0, "u": 0.5}
OUTPUT = ["x", "x_true", "v_true"]
SOLVERS = ("CVode", "Euler")


def simulate(unzipdir, md, solver, args):
    return simulate_fmu(
        unzipdir,
        validate=False,
        model_description=md,
        fmi_type="ModelExchange",
        stop_time=args.duration,
        solver=solver,
        step_size=args.step if solver == "Euler" else None,
        relative_tolerance=args.tolerance,
        output_interval=args.step,
        record_events=False,
        start_values=START,
        output=OUTPUT,
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", required=True)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--step", type=float, default=1e-3)
    ap.add_argument("--tolerance", type=float, default=1e-6)
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    md = read_model_description(args.plant)
    unzipdir = extract(args.plant)
    out = {}
    try:
        for solver in SOLVERS:
            samples, result = [], None
            for _ in range(max(1, args.repeats)):
                t0 = time.perf_counter_ns()
                result = simulate(unzipdir, md, solver, args)
                samples.append((time.perf_counter_ns() - t0) / len(result))
            out[solver.lower()] = {
                "samples_ns_per_point": samples,
                "rows": len(result),
                "final_x_true": float(result["x_true"][-1]),
            }
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
