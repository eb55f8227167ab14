"""Loading the FMUs with fmpy."""

from __future__ import annotations

import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.model_description import ModelDescription

from . import logs

# fmi2Status values
OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)


@dataclass
class FmuInfo:
    """One FMU: the archive, where it was extracted, and its model description."""

    name: str
    path: Path
    unzipdir: Path
    model_description: ModelDescription
    variables: dict = field(default_factory=dict)  # name -> fmpy ScalarVariable

    @property
    def guid(self) -> str:
        return self.model_description.guid

    @property
    def model_identifier(self) -> str:
        return self.model_description.coSimulation.modelIdentifier

    @property
    def binary(self) -> Path:
        return self.unzipdir / "binaries" / "linux64" / f"{self.model_identifier}.so"

    def vr(self, name: str) -> int:
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise KeyError(f"{self.name} has no variable {name!r}") from None

    def vrs(self, names) -> list[int]:
        return [self.vr(n) for n in names]

    def names(self, causality: str | None = None, type_: str | None = None) -> list[str]:
        return [
            v.name
            for v in self.model_description.modelVariables
            if (causality is None or v.causality == causality) and (type_ is None or v.type == type_)
        ]


def load(path: Path, dest: Path) -> FmuInfo:
    """Read the model description of the FMU at ``path`` and extract it into ``dest``."""
    path = Path(path)
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path} is not a zip archive")
    dest.mkdir(parents=True, exist_ok=True)
    unzipdir = Path(extract(str(path), unzipdir=str(dest)))
    md = read_model_description(str(path))
    return FmuInfo(
        name=md.modelName,
        path=path,
        unzipdir=unzipdir,
        model_description=md,
        variables={v.name: v for v in md.modelVariables},
    )


def slave(info: FmuInfo, instance_name: str, logging_on: bool = False) -> FMU2Slave:
    """Load the binary and instantiate it, logging into ``servo_testkit.logs``.

    Instance names should be unique within a test so its log messages can be told apart.
    """
    fmu = FMU2Slave(
        guid=info.guid,
        unzipDirectory=str(info.unzipdir),
        modelIdentifier=info.model_identifier,
        instanceName=instance_name,
    )
    logs.clear(instance_name)
    fmu.instantiate(callbacks=logs.callbacks(), loggingOn=logging_on)
    return fmu


def initialize(fmu: FMU2Slave, start_time: float = 0.0, stop_time: float | None = None, setup=None) -> None:
    """setupExperiment, enter initialization mode, ``setup(fmu)`` if given, exit."""
    fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
    fmu.enterInitializationMode()
    if setup is not None:
        setup(fmu)
    fmu.exitInitializationMode()


def ready_slave(info: FmuInfo, instance_name: str, logging_on: bool = False, **init) -> FMU2Slave:
    """An instance in the step-complete state at time 0, all parameters at their defaults."""
    fmu = slave(info, instance_name, logging_on=logging_on)
    initialize(fmu, **init)
    return fmu


def status_of(call, *args, **kwargs) -> int:
    """Run an fmpy call and return the fmi2Status it met: OK if it returned, else the
    status of the ``FMICallException`` fmpy raised (fmpy raises above fmi2Warning)."""
    try:
        call(*args, **kwargs)
    except FMICallException as e:
        return e.status
    return OK
