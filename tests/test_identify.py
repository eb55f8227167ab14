"""The calibrated plant of `servo-harness identify` in fmpy, as it is.

`ServoPlant-identified.fmu` carries the identified gamma1, gamma2 and b as start values;
fmpy's simulate_fmu sets no start values of its own, so the archive must run with them:
the same trajectory as the packaged ServoPlant with those values set explicitly.
"""

import json
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
from fmpy import simulate_fmu

from servo_testkit import interop, paths

NAMES = ("gamma1", "gamma2", "b")


def test_identified_plant_runs_with_its_start_values_in_fmpy(fmu_dir, tmp_path):
    out = tmp_path / "identified"
    data = paths.REPO_ROOT / "tests" / "data" / "bench" / "nominal.csv"
    interop.harness("identify", data, "--counts-per-rev", "10000", "--out", out, "--dist", fmu_dir)
    summary = json.loads((out / "summary.json").read_text())
    chosen = summary[summary["chosen"]]
    fmu = out / "ServoPlant-identified.fmu"
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
        assert z.read("resources/modelDescription.xml") == z.read("modelDescription.xml")
    starts = {v.get("name"): float(v.find("Real").get("start")) for v in root.iter("ScalarVariable") if v.get("name") in NAMES}
    assert starts == {name: chosen[name] for name in NAMES}

    kwargs = dict(stop_time=2.0, output=["x_true"], output_interval=1e-3)
    identified = simulate_fmu(str(fmu), start_values={"x0": 0.5}, **kwargs)
    explicit = simulate_fmu(str(fmu_dir / "ServoPlant.fmu"), start_values={"x0": 0.5, **starts}, **kwargs)
    default = simulate_fmu(str(fmu_dir / "ServoPlant.fmu"), start_values={"x0": 0.5}, **kwargs)
    assert np.array_equal(identified["x_true"], explicit["x_true"])
    assert not np.array_equal(identified["x_true"], default["x_true"]), "the identified values make a difference"
