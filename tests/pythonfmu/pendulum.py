"""The servo plant in Python, with no FMI in it: the physics and the variables that the
pythonfmu plant (FMI 2.0, ``PendulumPlant.py`` beside this file) and the pythonfmu3 plant
(FMI 3.0, ``tests/pythonfmu3/PendulumPlant.py``) wrap, each with its exporter's types.

    x'' = -gamma1 sin(x) - gamma2 x' + b sat(u) + d - coulomb sign(x')

Integrated over each communication step by a line-for-line port of
``fmu-src/servo-models/src/rk4.rs`` (``integrate`` and ``substep_count``, with its series of
the stage offsets to 7th order and the default ``max_substep`` of 1 ms), the same
floating-point operations in the same order, so with ideal sensing (``counts_per_rev = 0``,
``dac_bits = 0``) this plant and ServoPlant follow the same trajectory up to the rounding of
``sin``/``cos`` (both call the C library's).

Not ported: measurement noise (``noise_counts``, ``seed``); those parameters are absent.
Both builds take this file as a project file (``pythonfmu build -f PendulumPlant.py pendulum.py``).
"""

import math

MAX_SUBSTEPS = 1e8
SERIES_MAX_DELTA = 2e-2
REFRESH_SUBSTEPS = 16


def round_half_away(v):
    """Rust's f64::round: halves away from zero."""
    t = float(math.trunc(v))
    if abs(v - t) >= 0.5:
        t += math.copysign(1.0, v)
    return t


def substep_count(h, max_substep):
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"step size must be finite and > 0, got {h}")
    if not (math.isfinite(max_substep) and max_substep > 0.0):
        raise ValueError(f"max_substep must be finite and > 0, got {max_substep}")
    ratio = h / max_substep
    if ratio > MAX_SUBSTEPS:
        raise ValueError(f"step size {h} needs {ratio:.3e} substeps of at most {max_substep}")
    nearest = round_half_away(ratio)
    n = nearest if abs(ratio - nearest) <= 1e-9 * max(nearest, 1.0) else float(math.ceil(ratio))
    return int(max(n, 1.0))


def sin_cosm1_small(d):
    S3 = -1.0 / 6.0
    S5 = 1.0 / 120.0
    S7 = -1.0 / 5040.0
    C2 = -0.5
    C4 = 1.0 / 24.0
    C6 = -1.0 / 720.0
    d2 = d * d
    s = d + (d * d2) * (S3 + d2 * (S5 + d2 * S7))
    cm1 = d2 * (C2 + d2 * (C4 + d2 * C6))
    return s, cm1


def stage_poly(gs, gc, b0, tau_pow):
    return (
        b0,
        gc * tau_pow[1],
        -gs * tau_pow[2],
        -gc * tau_pow[3],
        gs * tau_pow[4],
        gc * tau_pow[5],
        -gs * tau_pow[6],
        -gc * tau_pow[7],
    )


def poly_eval(b, w):
    w2 = w * w
    w4 = w2 * w2
    p01 = b[0] + b[1] * w
    p23 = b[2] + b[3] * w
    p45 = b[4] + b[5] * w
    p67 = b[6] + b[7] * w
    return (p01 + w2 * p23) + w4 * (p45 + w2 * p67)


def sign(v):
    return float((v > 0.0) - (v < 0.0))


def powers(tau):
    t2 = tau * tau
    t4 = t2 * t2
    return (
        1.0,
        tau,
        t2 * 0.5,
        t2 * tau * (1.0 / 6.0),
        t4 * (1.0 / 24.0),
        t4 * tau * (1.0 / 120.0),
        t4 * t2 * (1.0 / 720.0),
        t4 * t2 * tau * (1.0 / 5040.0),
    )


def integrate(gamma1, gamma2, b, coulomb, state, u, d, h, n):
    """rk4::integrate: n equal RK4 substeps over h with u and d held."""
    dt = h / float(n)
    half = 0.5 * dt
    sixth = dt / 6.0
    drive = b * u + d
    tau_half, tau_full, tau_unit = powers(half), powers(dt), powers(1.0)
    w_half, w_full = SERIES_MAX_DELTA / half, SERIES_MAX_DELTA / dt

    def friction(w):
        return coulomb * sign(w) if coulomb != 0.0 else 0.0

    x, v = state
    gs, gc = 0.0, 0.0
    for i in range(n):
        if i % REFRESH_SUBSTEPS == 0:
            s, co = math.sin(x), math.cos(x)
            gs, gc = -gamma1 * s, -gamma1 * co
        b0 = gs + drive
        a1 = b0 - gamma2 * v - friction(v)
        v2 = v + half * a1
        if abs(v) <= w_half:
            sd, cdm1 = sin_cosm1_small(half * v)
            g2 = b0 + (gs * cdm1 + gc * sd)
        else:
            g2 = -gamma1 * math.sin(x + half * v) + drive
        a2 = g2 - gamma2 * v2 - friction(v2)
        v3 = v + half * a2
        p_half = stage_poly(gs, gc, b0, tau_half)
        p_full = stage_poly(gs, gc, b0, tau_full)

        def stage(p, w_max, tau, w_prev, w):
            if abs(w_prev) <= w_max:
                g = poly_eval(p, w_prev)
            else:
                g = -gamma1 * math.sin(x + tau * w_prev) + drive
            return g - gamma2 * w - friction(w)

        a3 = stage(p_half, w_half, half, v2, v3)
        v4 = v + dt * a3
        a4 = stage(p_full, w_full, dt, v3, v4)
        dx = dt * v + (sixth * dt) * ((a1 + a2) + a3)
        nxt = x + dx
        v += sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        if abs(dx) <= SERIES_MAX_DELTA:
            dgs = poly_eval(stage_poly(gs, gc, 0.0, tau_unit), dx)
            dgc = poly_eval(stage_poly(gc, -gs, 0.0, tau_unit), dx)
            gs, gc = gs + dgs, gc + dgc
        else:
            s, co = math.sin(nxt), math.cos(nxt)
            gs, gc = -gamma1 * s, -gamma1 * co
        x = nxt
    return x, v


def dac(u, u_max, bits):
    """quantize::dac: saturation at +-u_max, then 2**bits levels (bits = 0: saturation only)."""
    clamped = max(-u_max, min(u_max, u))
    if bits <= 0:
        return clamped
    levels = float(1 << bits)
    step = 2.0 * u_max / levels
    half = 0.5 * levels
    code = max(-half, min(half - 1.0, round_half_away(clamped / step)))
    return code * step


def encoder(x, counts_per_rev):
    if counts_per_rev <= 0:
        return x
    step = (2.0 * math.pi) / float(counts_per_rev)
    return round_half_away(x / step) * step



#: ServoPlant's variables that this plant has, as (name, causality, variability, type), in
#: the order both FMUs register them; causality and variability are the names FMI 2.0 and
#: FMI 3.0 share (each exporter's enums have members of these names).
VARIABLES = (
    ("x", "output", "continuous", float),
    ("x_true", "output", "continuous", float),
    ("v_true", "output", "continuous", float),
    ("u_applied", "output", "continuous", float),
    ("u", "input", "continuous", float),
    ("d", "input", "continuous", float),
    *((name, "parameter", "fixed", float) for name in ("gamma1", "gamma2", "b", "x0", "v0", "u_max", "coulomb", "max_substep")),
    ("counts_per_rev", "parameter", "fixed", int),
    ("dac_bits", "parameter", "fixed", int),
    ("steps", "output", "discrete", int),
)

#: The inputs each output depends on directly (the exporters' default is "every input"):
#: only u_applied, through the DAC. x would otherwise close an algebraic loop with the
#: identifier's u.
DEPENDENCIES = {"x": (), "x_true": (), "v_true": (), "u_applied": ("u",), "steps": ()}


class Pendulum:
    """The plant's parameters, inputs, state and step; an FMU class inherits it beside its
    exporter's slave class, calls ``reset`` from its constructor and registers ``VARIABLES``
    (with ``getter(name)`` for the outputs computed on reading)."""

    def reset(self):
        self.u = 0.0
        self.d = 0.0
        self.gamma1 = 26.0
        self.gamma2 = 10.0
        self.b = 3.0
        self.x0 = 0.0
        self.v0 = 0.0
        self.u_max = 5.0
        self.coulomb = 0.0
        self.max_substep = 1e-3
        self.counts_per_rev = 10000
        self.dac_bits = 12
        self.x_true = 0.0
        self.v_true = 0.0
        self.steps = 0

    def getter(self, name):
        """The function that computes a measured output, or None for a stored value."""
        computed = {
            "x": lambda: encoder(self.x_true, self.counts_per_rev),
            "u_applied": lambda: dac(self.u, self.u_max, self.dac_bits),
        }
        return computed.get(name)

    def start(self):
        """At the end of initialization: the state from the initial-value parameters."""
        self.x_true = float(self.x0)
        self.v_true = float(self.v0)

    def advance(self, step_size):
        """One communication step with u and d held."""
        n = substep_count(step_size, self.max_substep)
        u = dac(self.u, self.u_max, self.dac_bits)
        self.x_true, self.v_true = integrate(
            self.gamma1, self.gamma2, self.b, self.coulomb, (self.x_true, self.v_true), u, self.d, step_size, n
        )
        self.steps += 1
