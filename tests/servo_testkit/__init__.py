"""Helpers shared by the Python tests: locating and loading the FMUs, a process-wide FMU
logger, running a piece of a test in a forked child (so a crashing FMU fails one test
instead of killing pytest), and the two-FMU closed loop.

Tests import the submodules directly, e.g. ``from servo_testkit.cosim import ClosedLoop``.
"""
