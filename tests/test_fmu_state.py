"""FMU state: taken at 30 s of the default closed-loop run and restored (after the run
went on to 60 s), the continuation from 30 s to 40 s is bit-identical to the original,
whether the state is restored directly, through its serialized bytes into the same
instances, or into freshly instantiated ones. Corrupt or truncated serialized bytes are
refused with fmi2Error, without a crash."""

from __future__ import annotations

import random

import pytest

from servo_testkit import fmu as fmutk
from servo_testkit import logs
from servo_testkit.cosim import COLUMNS, ClosedLoop, first_difference
from servo_testkit.isolate import run_in_child


def assert_continuation_matches(reference_run, rows):
    ref = reference_run.rows_30_40
    assert len(ref) == reference_run.K_COMPARE_END - reference_run.K_SAVE
    diff = first_difference(rows, ref)
    assert diff is None, f"the restored run differs from the original: {diff}"


def test_the_compared_stretch_is_not_trivial(reference_run):
    """The 30..40 s stretch must move, or comparing it would prove little."""
    col = COLUMNS.index("plant.x_true")
    xs = {r[col] for r in reference_run.rows_30_40}
    assert len(xs) > 1000
    assert reference_run.rows_30_40[0][0] == reference_run.K_SAVE


def test_get_and_set_state_gives_a_bit_identical_continuation(reference_run):
    loop = reference_run.loop
    loop.set_states(reference_run.states_30)
    rows = loop.run(reference_run.K_COMPARE_END, record=True)
    assert_continuation_matches(reference_run, rows)


def test_serialized_state_gives_a_bit_identical_continuation(reference_run):
    loop = reference_run.loop
    states = loop.deserialize(reference_run.serialized_30)
    try:
        loop.set_states(states)
        rows = loop.run(reference_run.K_COMPARE_END, record=True)
    finally:
        loop.free_states(states)
    assert_continuation_matches(reference_run, rows)


def test_serialized_state_restores_into_fresh_instances(reference_run, plant, identifier):
    fresh = ClosedLoop(plant, identifier, name="fresh", step=1e-3, stop_time=60.0)
    try:
        states = fresh.deserialize(reference_run.serialized_30)
        fresh.set_states(states)
        fresh.free_states(states)
        rows = fresh.run(reference_run.K_COMPARE_END, record=True)
    finally:
        fresh.free()
    assert_continuation_matches(reference_run, rows)


def test_serialization_round_trip_is_stable(reference_run):
    """Serializing a state twice gives the same bytes; deserializing and serializing again too."""
    loop = reference_run.loop
    k, plant_bytes, identifier_bytes = reference_run.serialized_30
    again = loop.serialize(reference_run.states_30)
    assert again == reference_run.serialized_30
    states = loop.deserialize(reference_run.serialized_30)
    try:
        assert loop.serialize(states) == reference_run.serialized_30
    finally:
        loop.free_states(states)
    assert len(plant_bytes) > 0 and len(identifier_bytes) > 0


# -- corrupt serialized state ------------------------------------------------------------

def _flip(data: bytes, index: int, mask: int = 0x01) -> bytes:
    b = bytearray(data)
    b[index] ^= mask
    return bytes(b)


SHORT = "bytes is shorter than any serialized state"
LENGTH = "declared payload of"
MAGIC = "not a serialized FMU state of this layer (bad magic)"
CHECKSUM = "checksum mismatch: the bytes were corrupted"

#: Each corruption and the reason the FMU must give for refusing it.
CORRUPTIONS = {
    "empty": (lambda d, other: b"", SHORT),
    "truncated to one byte": (lambda d, other: d[:1], SHORT),
    "truncated to half": (lambda d, other: d[: len(d) // 2], LENGTH),
    "last byte missing": (lambda d, other: d[:-1], LENGTH),
    "one byte appended": (lambda d, other: d + b"\x00", LENGTH),
    "first byte flipped": (lambda d, other: _flip(d, 0, 0xFF), MAGIC),
    "middle bit flipped": (lambda d, other: _flip(d, len(d) // 2), CHECKSUM),
    "last bit flipped": (lambda d, other: _flip(d, len(d) - 1), CHECKSUM),
    "all zeros": (lambda d, other: bytes(len(d)), MAGIC),
    "random bytes": (lambda d, other: random.Random(12121).randbytes(len(d)), MAGIC),
    "the other FMU's state": (lambda d, other: other, "serialized state belongs to another FMU (GUID differs)"),
}


@pytest.fixture(scope="module")
def serialized_samples(fmus):
    """One serialized state per FMU, taken after 100 steps of 1 ms (the plant driven by 1 V)."""
    out = {}
    for name, info in fmus.items():
        fmu = fmutk.ready_slave(info, f"{name}.sample")
        try:
            if name == "ServoPlant":
                fmu.setReal([info.vr("u")], [1.0])
            else:
                fmu.setReal([info.vr("x")], [0.01])
            for k in range(100):
                fmu.doStep(k * 1e-3, 1e-3)
            state = fmu.getFMUstate()
            out[name] = fmu.serializeFMUstate(state)
            fmu.freeFMUstate(state)
        finally:
            fmu.terminate()
            fmu.freeInstance()
    return out


def _deserialize_in_child(info, data: bytes, instance: str):
    fmu = fmutk.ready_slave(info, instance, logging_on=True)
    state_status = fmutk.status_of(fmu.deSerializeFMUstate, data)
    messages = [(m.status, m.category, m.message) for m in logs.messages(instance)]
    fmu.freeInstance()
    return state_status, messages


def test_valid_serialized_bytes_are_accepted(each_fmu, serialized_samples):
    """The control for the corruption tests: the untouched bytes deserialize and set."""

    def child():
        fmu = fmutk.ready_slave(each_fmu, f"{each_fmu.name}.valid", logging_on=True)
        state = fmu.deSerializeFMUstate(serialized_samples[each_fmu.name])
        fmu.setFMUstate(state)
        fmu.freeFMUstate(state)
        fmu.doStep(0.1, 1e-3)
        fmu.freeInstance()
        return True

    assert run_in_child(child, timeout=60) is True


@pytest.mark.parametrize("corruption", CORRUPTIONS)
def test_corrupt_serialized_state_is_refused(each_fmu, serialized_samples, corruption):
    other = next(v for k, v in serialized_samples.items() if k != each_fmu.name)
    corrupt, reason = CORRUPTIONS[corruption]
    data = corrupt(serialized_samples[each_fmu.name], other)
    assert data != serialized_samples[each_fmu.name]
    instance = f"{each_fmu.name}.corrupt"
    status, messages = run_in_child(_deserialize_in_child, each_fmu, data, instance, timeout=60)
    assert status == fmutk.ERROR, (
        f"fmi2DeSerializeFMUstate of {corruption} bytes ({len(data)} bytes) returned "
        f"{logs.STATUS_NAMES[status]}, expected Error; log: {messages}")
    assert any(s >= fmutk.ERROR and text for s, _, text in messages), (
        f"no error message was logged for {corruption} bytes; log: {messages}")
    assert any(s >= fmutk.ERROR and text.startswith("fmi2DeSerializeFMUstate: serialized state refused: ")
               and reason in text for s, _, text in messages), (
        f"{corruption}: no error message gives the reason {reason!r}; log: {messages}")
