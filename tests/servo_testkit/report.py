"""Numbers the tests measure, printed in pytest's terminal summary ("servo measurements").

    from servo_testkit import report
    report.record("fmpy loop: wall time [s]", 4.2)
"""

from __future__ import annotations

_entries: list[tuple[str, str]] = []


def record(key: str, value) -> None:
    if isinstance(value, float):
        value = f"{value:.6g}"
    _entries.append((key, str(value)))


def entries() -> list[tuple[str, str]]:
    return list(_entries)
