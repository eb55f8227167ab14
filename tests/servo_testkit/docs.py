"""Figures the documents print, read back so that a test can check them against what it
measured: a document cannot keep a number the code no longer gives."""

from __future__ import annotations

import math
from pathlib import Path


def table(doc: Path, header_start: str) -> dict[str, list[str]]:
    """The Markdown table whose header row starts with ``header_start``: its rows by their
    first cell (backticks removed), each the list of the other cells."""
    lines = doc.read_text(encoding="utf-8").splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith(header_start)]
    assert len(starts) == 1, f"{doc.name}: {len(starts)} tables start with {header_start!r}"
    rows = {}
    for line in lines[starts[0] + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        rows[cells[0].strip("`")] = cells[1:]
    assert rows, f"{doc.name}: the table {header_start!r} has no rows"
    return rows


def rounds_to(value: float, text: str) -> bool:
    """Whether ``value`` rounded to the decimals of ``text`` (for example ``"9.46"``) is
    ``text``'s number: what a document means when it prints a measured value."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return math.isclose(round(value, decimals), float(text), rel_tol=0.0, abs_tol=10.0 ** -(decimals + 6))


def rounds_to_printed(printed: float, printed_decimals: int, text: str) -> bool:
    """Whether ``text`` is the rounding of some value that prints as ``printed`` with
    ``printed_decimals`` decimals: the check for a document that gives fewer digits than a
    script prints (25.997115 may be 25.99711 or 25.99712 at five decimals)."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    slack = 0.5 * 10.0 ** -decimals + 0.5 * 10.0 ** -printed_decimals
    return abs(printed - float(text)) <= slack * (1 + 1e-9)


def assert_states(doc: Path, text: str) -> None:
    """Fails unless the document, read with line breaks as spaces, contains ``text``."""
    flat = " ".join(doc.read_text(encoding="utf-8").split())
    assert " ".join(text.split()) in flat, f"{doc.name} does not say {text!r}, which this test measured: update it"
