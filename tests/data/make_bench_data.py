#!/usr/bin/env python3
"""Recorded closed-loop runs of a servo bench, and broken files, for `servo-harness identify`.

The simulated bench has dynamics the identifier's model x'' = -gamma1 sin x - gamma2 x' + b u
does not: an armature time constant (the current lags the voltage, q' = (u - q) / tau_e and
x'' = ... + b q), Coulomb friction (c tanh(x' / 1e-3)), a constant disturbance d, encoder
quantization with Gaussian noise, a 12-bit DAC with saturation, and sampling instants that
jitter (each step 1 ms +- 20 %, recorded as they happened). Its PD loop is the identifier's:
u = kp (xd - x) - kd v with v from w'' + 1100 w' + 300000 w = 300000 x (first-order hold on
x), and the command computed at t_k is applied from t_{k+1} on (one sample of computation
delay, the identifier's default u_delay = 1). The reference holds a normal value (std
0.15 rad) for 0.1 s at a time.

Pure Python 3 (no packages); deterministic. Run from the repository root:
    python3 tests/data/make_bench_data.py
"""

import math
import os
import random

HERE = os.path.dirname(os.path.abspath(__file__))
COUNTS_PER_REV = 10000
RAD_PER_COUNT = 2 * math.pi / COUNTS_PER_REV
KP, KD, A1, A0 = 20.0, 1.3, 1100.0, 300000.0
U_MAX, DAC_BITS = 5.0, 12
SUBSTEP = 1e-4


def dac(u):
    levels = 2 ** DAC_BITS
    step = 2 * U_MAX / levels
    code = round(max(-U_MAX, min(U_MAX, u)) / step)
    return max(-levels / 2, min(levels / 2 - 1, code)) * step


def rk4(f, y, h):
    k1 = f(0.0, y)
    k2 = f(h / 2, [a + h / 2 * b for a, b in zip(y, k1)])
    k3 = f(h / 2, [a + h / 2 * b for a, b in zip(y, k2)])
    k4 = f(h, [a + h * b for a, b in zip(y, k3)])
    return [a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(y, k1, k2, k3, k4)]


def run(truth, seconds, seed, tau_e=0.5e-3, coulomb=0.3, d=0.0, noise_counts=1.0, jitter=0.2):
    """Rows (t, x in counts, xd in rad, u applied in V) of one closed-loop run."""
    g1, g2, b = truth
    rng = random.Random(seed)
    plant = [0.0, 0.0, 0.0]  # x, v, q (current, in volts)
    t, ref_index, xd = 0.0, -1, 0.0
    x_meas = round(rng.gauss(0.0, noise_counts))
    w = [x_meas * RAD_PER_COUNT, 0.0]
    previous_x, command, rows = x_meas * RAD_PER_COUNT, 0.0, []
    while t <= seconds:
        if int(t / 0.1 + 1e-9) > ref_index:
            ref_index = int(t / 0.1 + 1e-9)
            xd = rng.gauss(0.0, 0.15)
        applied = dac(command)  # computed at the previous sample
        rows.append((t, x_meas, xd, applied))
        v = w[1]
        command = KP * (xd - x_meas * RAD_PER_COUNT) - KD * v
        h = 1e-3 * (1.0 + jitter * (2 * rng.random() - 1))

        def servo(_, y):
            x, xv, q = y
            friction = coulomb * math.tanh(xv / 1e-3)
            return [xv, -g1 * math.sin(x) - g2 * xv + b * q + d - friction, (applied - q) / tau_e]

        n = math.ceil(h / SUBSTEP - 1e-9)
        for _ in range(n):
            plant = rk4(servo, plant, h / n)
        t += h
        x_meas = round(plant[0] / RAD_PER_COUNT + rng.gauss(0.0, noise_counts))
        x_new = x_meas * RAD_PER_COUNT
        x_old = previous_x

        def velocity_filter(s, y):
            xs = x_old + (x_new - x_old) * s / h  # first-order hold over the step
            return [y[1], A0 * (xs - y[0]) - A1 * y[1]]

        s0 = 0.0
        for _ in range(n):
            w = rk4(lambda s, y, s0=s0: velocity_filter(s0 + s, y), w, h / n)
            s0 += h / n
        previous_x = x_new
    return rows


def write(name, rows, header="t [s],x [counts],xd [rad],u [V]"):
    with open(os.path.join(HERE, "bench", name), "w") as f:
        f.write(header + "\n")
        for t, x, xd, u in rows:
            f.write(f"{t:.7f},{x:d},{xd:.6f},{u:.6f}\n")


def write_bad(name, text):
    with open(os.path.join(HERE, "bad", name), "w") as f:
        f.write(text)


def bad_files():
    head = "t [s],x [rad],xd [rad]\n"
    good = "0.000,0.0,0.1\n0.001,0.0001,0.1\n0.002,0.0003,0.1\n"
    write_bad("empty.csv", "")
    write_bad("missing_column.csv", "t [s],x [rad]\n0.000,0.0\n0.001,0.0\n")
    write_bad("duplicate_column.csv", "t [s],x [rad],xd [rad],x [deg]\n0.000,0.0,0.1,0.0\n")
    write_bad("non_numeric.csv", head + good + "0.003,0.0006,high\n")
    write_bad("nan.csv", head + good + "0.003,NaN,0.1\n")
    write_bad("inf.csv", head + good + "0.003,0.0006,inf\n")
    write_bad("backwards.csv", head + good + "0.0015,0.0006,0.1\n")
    write_bad("standing_still.csv", head + good + "0.002,0.0006,0.1\n")
    write_bad("unknown_unit.csv", "t [s],x [grad],xd [rad]\n" + good)
    write_bad("ragged.csv", head + good + "0.003,0.0006\n")
    write_bad("header_only.csv", head)
    rows = "".join(f"{k * 1e-3:.3f},0.0,0.1\n" for k in range(50))
    rows += "".join(f"{0.5 + k * 1e-3:.3f},0.0,0.1\n" for k in range(50))
    write_bad("gap.csv", head + rows)


def main():
    paper = (26.0, 10.0, 3.0)
    write("nominal.csv", run(paper, 30.0, seed=1))
    write("disturbed.csv", run(paper, 30.0, seed=2, d=0.5))
    write("unmodelled.csv", run(paper, 30.0, seed=3, tau_e=5e-3, coulomb=3.0, noise_counts=3.0))
    # The same benches run again with other seeds (another reference, noise and jitter): logs
    # the estimates are validated on without having been identified from (--validate).
    write("nominal_validation.csv", run(paper, 30.0, seed=11))
    write("disturbed_validation.csv", run(paper, 30.0, seed=12, d=0.5))
    write("unmodelled_validation.csv", run(paper, 30.0, seed=13, tau_e=5e-3, coulomb=3.0, noise_counts=3.0))
    # A log with two gaps of 0.4 s (the logger dropped samples), for --split-gaps.
    rows = run(paper, 20.0, seed=4)
    write("gaps.csv", [r for r in rows if not (6.0 <= r[0] < 6.4 or 13.0 <= r[0] < 13.4)])
    bad_files()


if __name__ == "__main__":
    main()
