"""Where things are."""

import os
from pathlib import Path

TESTS_DIR = Path(__file__).resolve().parent.parent
REPO_ROOT = TESTS_DIR.parent

#: The two FMUs the project builds; the names are also their modelIdentifiers.
FMU_NAMES = ("ServoPlant", "ServoIdentifier")


def fmu_dir() -> Path:
    """Folder holding ServoPlant.fmu and ServoIdentifier.fmu.

    ``dist/`` at the repository root (what ``servo-harness package`` writes), unless the
    environment variable ``SERVO_FMU_DIR`` names another folder.
    """
    override = os.environ.get("SERVO_FMU_DIR")
    return Path(override).resolve() if override else REPO_ROOT / "dist"


def release_bin(name: str) -> Path:
    """A binary of the workspace's release build: ``$CARGO_TARGET_DIR/release/NAME``, or
    ``target/release/NAME`` at the repository root (a relative ``CARGO_TARGET_DIR`` is taken
    from the root, as cargo does)."""
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO_ROOT / "target"))
    if not target.is_absolute():
        target = REPO_ROOT / target
    return target / "release" / name
