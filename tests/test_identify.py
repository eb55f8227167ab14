"""The calibrated plant of `servo-harness identify` in fmpy, as it is.

`ServoPlant-identified.fmu` (FMI 2.0) and `fmi3/ServoPlant-identified.fmu` (FMI 3.0) carry
the identified gamma1, gamma2 and b as start values; fmpy's simulate_fmu sets no start values
of its own, so each archive must run with them: the same trajectory as the packaged ServoPlant
of its version with those values set explicitly.
"""

import json
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu

from servo_testkit import interop, paths

NAMES = ("gamma1", "gamma2", "b")


def read_starts(fmu, fmi3: bool) -> dict[str, float]:
    """The start values of NAMES in the archive's description (both copies of it equal)."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        assert z.read("resources/modelDescription.xml") == z.read("modelDescription.xml")
    assert root.get("fmiVersion") == ("3.0" if fmi3 else "2.0")
    if fmi3:
        return {v.get("name"): float(v.get("start")) for v in root.iter("Float64") if v.get("name") in NAMES}
    return {v.get("name"): float(v.find("Real").get("start")) for v in root.iter("ScalarVariable") if v.get("name") in NAMES}


@pytest.fixture(scope="module")
def identified(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("identify") / "identified"
    data = paths.REPO_ROOT / "tests" / "data" / "bench" / "nominal.csv"
    interop.harness("identify", data, "--counts-per-rev", "10000", "--out", out, "--dist", fmu_dir)
    summary = json.loads((out / "summary.json").read_text())
    return out, summary[summary["chosen"]]


@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_identified_plant_runs_with_its_start_values_in_fmpy(identified, fmu_dir, version):
    """Either version of the calibrated plant runs in fmpy with the identified values: the
    trajectory of the packaged plant of that version with the values set explicitly."""
    out, chosen = identified
    fmi3 = version == "fmi3"
    fmu = out / "fmi3" / "ServoPlant-identified.fmu" if fmi3 else out / "ServoPlant-identified.fmu"
    packaged = fmu_dir / "fmi3" / "ServoPlant.fmu" if fmi3 else fmu_dir / "ServoPlant.fmu"
    starts = read_starts(fmu, fmi3)
    assert starts == {name: chosen[name] for name in NAMES}

    kwargs = dict(stop_time=2.0, output=["x_true"], output_interval=1e-3)
    identified_run = simulate_fmu(str(fmu), start_values={"x0": 0.5}, **kwargs)
    explicit = simulate_fmu(str(packaged), start_values={"x0": 0.5, **starts}, **kwargs)
    default = simulate_fmu(str(packaged), start_values={"x0": 0.5}, **kwargs)
    assert len(identified_run) == 2001
    assert np.array_equal(identified_run["x_true"], explicit["x_true"])
    assert not np.array_equal(identified_run["x_true"], default["x_true"]), "the identified values make a difference"


def test_both_versions_of_the_identified_plant_run_the_same_trajectory(identified):
    out, _ = identified
    kwargs = dict(stop_time=2.0, output=["x_true"], output_interval=1e-3, start_values={"x0": 0.5})
    fmi2 = simulate_fmu(str(out / "ServoPlant-identified.fmu"), **kwargs)
    fmi3 = simulate_fmu(str(out / "fmi3" / "ServoPlant-identified.fmu"), **kwargs)
    assert np.array_equal(fmi2["x_true"], fmi3["x_true"])
