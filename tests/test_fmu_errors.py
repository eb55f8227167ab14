"""Illegal calls are refused with fmi2Error and a log message through the logger
callback, and the process lives on: NaN inputs, unknown value references,
fmi2DoStep before initialization, non-positive step sizes.

Every case runs in a forked child (servo_testkit.isolate), so a crash fails that case
with the signal's name. After the refused call the child frees the instance, then
checks that a new instance of the same FMU still instantiates, initializes and steps.
"""

from __future__ import annotations

import math
import re

import pytest

from servo_testkit import fmu as fmutk
from servo_testkit import logs, paths
from servo_testkit.isolate import run_in_child

REAL_INPUTS = {
    "ServoPlant": ("u", "d"),
    "ServoIdentifier": ("x", "xd_in", "xd_dot_in", "xd_ddot_in"),
}


def _still_works(info) -> bool:
    name = f"{info.name}.afterwards"
    fmu = fmutk.ready_slave(info, name)
    fmu.doStep(0.0, 1e-3)
    values = fmu.getReal([info.vr(info.names(causality="output", type_="Real")[0])])
    fmu.terminate()
    fmu.freeInstance()
    return all(math.isfinite(v) for v in values)


def _outcome(info, instance, status, fmu) -> dict:
    messages = [(m.status, m.category, m.message) for m in logs.messages(instance)]
    fmu.freeInstance()
    return {"status": status, "messages": messages, "alive": _still_works(info)}


def check(outcome: dict, what: str, about: str) -> None:
    """The call was refused with fmi2Error, an error message saying why (``about``, a
    regular expression for that one refusal, see the ``*_reason`` functions) arrived, and
    the FMU library still works."""
    status = outcome["status"]
    log = "\n".join(f"  {logs.STATUS_NAMES[s]} [{c}] {m}" for s, c, m in outcome["messages"]) or "  (nothing)"
    assert status == fmutk.ERROR, f"{what} returned {logs.STATUS_NAMES[status]}, expected Error; log:\n{log}"
    errors = [m for s, _, m in outcome["messages"] if s >= fmutk.ERROR]
    assert errors, f"{what}: no message with status Error reached the logger; log:\n{log}"
    assert any(re.search(about, m) for m in errors), (
        f"{what}: no error message says why (expected /{about}/); log:\n{log}")
    assert outcome["alive"], f"after {what}, a new instance did not work"


# -- NaN inputs ----------------------------------------------------------------------------

def _nan_input(info, name):
    instance = f"{info.name}.nan.{name}"
    fmu = fmutk.ready_slave(info, instance, logging_on=True)
    fmu.doStep(0.0, 1e-3)
    status = fmutk.status_of(fmu.setReal, [info.vr(name)], [math.nan])
    return _outcome(info, instance, status, fmu)


def nan_reason(name: str) -> str:
    return re.escape(f'fmi2SetReal: value NaN for "{name}" is not finite')


@pytest.mark.parametrize("fmu_name,input_name", [(f, i) for f, ins in REAL_INPUTS.items() for i in ins])
def test_nan_input_is_an_error(fmus, fmu_name, input_name):
    info = fmus[fmu_name]
    assert info.variables[input_name].causality == "input"
    outcome = run_in_child(_nan_input, info, input_name, timeout=60)
    check(outcome, f"{fmu_name}: fmi2SetReal({input_name} = NaN)", nan_reason(input_name))


# -- unknown value references ------------------------------------------------------------------

ACCESSORS = {
    "getReal": lambda fmu, vr: fmu.getReal([vr]),
    "setReal": lambda fmu, vr: fmu.setReal([vr], [1.0]),
    "getInteger": lambda fmu, vr: fmu.getInteger([vr]),
    "setInteger": lambda fmu, vr: fmu.setInteger([vr], [1]),
    "getBoolean": lambda fmu, vr: fmu.getBoolean([vr]),
    "setBoolean": lambda fmu, vr: fmu.setBoolean([vr], [True]),
    "getString": lambda fmu, vr: fmu.getString([vr]),
    "setString": lambda fmu, vr: fmu.setString([vr], ["x"]),
}


def unknown_vr(info) -> int:
    return max(v.valueReference for v in info.model_description.modelVariables) + 1000


def _unknown_vr(info, accessor, vr):
    instance = f"{info.name}.unknown-vr.{accessor}"
    fmu = fmutk.ready_slave(info, instance, logging_on=True)
    status = fmutk.status_of(ACCESSORS[accessor], fmu, vr)
    return _outcome(info, instance, status, fmu)


def unknown_vr_reason(accessor: str, vr: int) -> str:
    function = f"fmi2{accessor[0].upper()}{accessor[1:]}"
    return re.escape(f"{function}: unknown value reference {vr} for type {accessor[3:]}")


@pytest.mark.parametrize("accessor", ACCESSORS)
def test_unknown_value_reference_is_an_error(each_fmu, accessor):
    vr = unknown_vr(each_fmu)
    outcome = run_in_child(_unknown_vr, each_fmu, accessor, vr, timeout=60)
    check(outcome, f"{each_fmu.name}: fmi2{accessor[0].upper()}{accessor[1:]}(vr={vr})",
          unknown_vr_reason(accessor, vr))


# -- fmi2DoStep before initialization -------------------------------------------------------------

STAGES = ("instantiated", "after setupExperiment", "initialization mode")


def _step_early(info, stage):
    instance = f"{info.name}.early-step"
    fmu = fmutk.slave(info, instance, logging_on=True)
    if stage != "instantiated":
        fmu.setupExperiment(startTime=0.0)
    if stage == "initialization mode":
        fmu.enterInitializationMode()
    status = fmutk.status_of(fmu.doStep, 0.0, 1e-3)
    return _outcome(info, instance, status, fmu)


def early_step_reason(stage: str) -> str:
    state = "initialization mode" if stage == "initialization mode" else "instantiated"
    return re.escape(f"fmi2DoStep: not allowed in state {state}") + "$"


@pytest.mark.parametrize("stage", STAGES)
def test_do_step_before_initialization_is_an_error(each_fmu, stage):
    outcome = run_in_child(_step_early, each_fmu, stage, timeout=60)
    check(outcome, f"{each_fmu.name}: fmi2DoStep when {stage}", early_step_reason(stage))


# -- non-positive step sizes ------------------------------------------------------------------------

def _bad_step(info, h):
    instance = f"{info.name}.bad-step"
    fmu = fmutk.ready_slave(info, instance, logging_on=True)
    fmu.doStep(0.0, 1e-3)
    status = fmutk.status_of(fmu.doStep, 1e-3, h)
    return _outcome(info, instance, status, fmu)


def bad_step_reason(h: float) -> str:
    # Python's "g" format writes these sizes as Rust's Display does: 0, -0.001, -1.
    return re.escape(f"fmi2DoStep: communicationStepSize {h:g} must be finite and > 0")


@pytest.mark.parametrize("h", [0.0, -1e-3, -1.0], ids=["zero", "minus-1ms", "minus-1s"])
def test_non_positive_step_size_is_an_error(each_fmu, h):
    outcome = run_in_child(_bad_step, each_fmu, h, timeout=60)
    check(outcome, f"{each_fmu.name}: fmi2DoStep(t=0.001, h={h})", bad_step_reason(h))


# -- control: each reason matches its own refusal and no other ------------------------------

#: The reasons above, each with the message the FMUs give for it.
REASONS = {
    "nan": (nan_reason("u"), 'fmi2SetReal: value NaN for "u" is not finite'),
    "unknown vr": (unknown_vr_reason("getReal", 1017), "fmi2GetReal: unknown value reference 1017 for type Real"),
    "early step": (early_step_reason("instantiated"), "fmi2DoStep: not allowed in state instantiated"),
    "early step in initialization": (early_step_reason("initialization mode"),
                                     "fmi2DoStep: not allowed in state initialization mode"),
    "step size": (bad_step_reason(-1e-3), "fmi2DoStep: communicationStepSize -0.001 must be finite and > 0"),
}

#: Refusals for other reasons, which a check must not take for the one it expects.
OTHER_REFUSALS = [
    "fmi2DoStep: not allowed in state error",
    "fmi2DoStep: internal error (panic: x); the instance is now in the error state",
    "fmi2DoStep: currentCommunicationPoint 0.001 differs from the FMU's time 0",
    "fmi2DoStep: step to 0.002 passes the stopTime 0.001",
    'fmi2SetReal: value inf for "u" is not finite',
    'fmi2SetReal: value NaN for "d" is not finite',
    "fmi2GetReal: unknown value reference 1018 for type Real",
    "fmi2GetInteger: unknown value reference 1017 for type Integer",
    "fmi2DoStep: communicationStepSize 0 must be finite and > 0",
]


@pytest.mark.parametrize("case", REASONS)
def test_each_reason_matches_only_its_own_refusal(case):
    pattern, message = REASONS[case]
    assert re.search(pattern, message), (pattern, message)
    others = [m for m in OTHER_REFUSALS + [msg for _, msg in REASONS.values()] if m != message]
    wrongly = [m for m in others if re.search(pattern, m)]
    assert not wrongly, f"/{pattern}/ also matches {wrongly}"


# -- the logger -------------------------------------------------------------------------------------

def _log_categories(info):
    instance = f"{info.name}.categories"
    fmu = fmutk.ready_slave(info, instance, logging_on=False)
    fmu.doStep(0.0, 1e-3)
    quiet = [(m.status, m.category, m.message) for m in logs.messages(instance)]
    fmu.setDebugLogging(True, ["logCalls"])
    fmu.doStep(1e-3, 1e-3)
    loud = [(m.status, m.category, m.message) for m in logs.messages(instance)][len(quiet):]
    fmu.terminate()
    fmu.freeInstance()
    return quiet, loud


def test_log_categories_switch_the_call_log(each_fmu):
    """With logging off nothing is logged for a legal step; after
    fmi2SetDebugLogging(on, ["logCalls"]) the next fmi2DoStep is logged under logCalls."""
    declared = [c.name for c in each_fmu.model_description.logCategories]
    assert "logCalls" in declared, f"logCalls is not a declared log category: {declared}"
    quiet, loud = run_in_child(_log_categories, each_fmu, timeout=60)
    assert not [m for m in quiet if m[1] == "logCalls"], f"logCalls messages while logging was off: {quiet}"
    assert any(c == "logCalls" for _, c, _ in loud), f"no logCalls message after enabling it: {loud}"
    assert "fmi2DoStep" in [m for _, c, m in loud if c == "logCalls"], loud


def test_fmu_names_are_the_expected_ones():
    """Guards the parametrization above: the interface's two FMUs."""
    assert set(REAL_INPUTS) == set(paths.FMU_NAMES)
