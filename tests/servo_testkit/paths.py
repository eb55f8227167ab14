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
