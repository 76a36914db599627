"""A thin test-side FMI master over fmpy: set values by name, step, read, capture the log."""
from __future__ import annotations

import math

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
    fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
from fmpy import calloc, free
from fmpy.fmi1 import FMICallException

OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3


class Unzipped:
    """An FMU extracted once, from which any number of instances are made."""

    def __init__(self, fmu_path, directory):
        self.description = read_model_description(str(fmu_path))
        self.directory = extract(str(fmu_path), str(directory))
        self.variables = {v.name: v for v in self.description.modelVariables}

    def instance(self, name="test", logging_on=False) -> "Instance":
        return Instance(self, name, logging_on)


class Instance:
    def __init__(self, unzipped: Unzipped, name: str, logging_on: bool):
        self.unzipped = unzipped
        self.messages: list[tuple[int, str, str]] = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.slave = FMU2Slave(guid=unzipped.description.guid, unzipDirectory=unzipped.directory,
                               modelIdentifier="QuarterBike", instanceName=name)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)

    def _log(self, environment, name, status, category, message):
        self.messages.append((status, category.decode(), message.decode().replace("%%", "%")))

    def log_text(self) -> str:
        return "\n".join(m for _, _, m in self.messages)

    def vr(self, name: str) -> int:
        return self.unzipped.variables[name].valueReference

    def set(self, **values) -> int:
        """Set variables by name; returns the FMI status instead of raising."""
        for name, value in values.items():
            kind = self.unzipped.variables[name].type
            setter = {"Real": self.slave.setReal, "Integer": self.slave.setInteger,
                      "String": self.slave.setString}[kind]
            status = call(setter, [self.vr(name)], [value])
            if status != OK:
                return status
        return OK

    def start(self, rtol=1e-6, start_time=0.0, **values) -> int:
        """Reset-free start: set values, set up the experiment, initialize."""
        for step in (lambda: self.set(**values),
                     lambda: call(self.slave.setupExperiment, tolerance=rtol, startTime=start_time),
                     lambda: call(self.slave.enterInitializationMode),
                     lambda: call(self.slave.exitInitializationMode)):
            status = step()
            if status != OK:
                return status
        return OK

    def step(self, t: float, h: float) -> int:
        return call(self.slave.doStep, t, h)

    def get(self, *names):
        values = []
        for name in names:
            kind = self.unzipped.variables[name].type
            getter = {"Real": self.slave.getReal, "Integer": self.slave.getInteger,
                      "String": self.slave.getString}[kind]
            values.append(getter([self.vr(name)])[0])
        return values[0] if len(values) == 1 else values

    def objectives(self, run_time: float) -> tuple[float, float]:
        """Ground following and ride comfort from the FMU's accumulators."""
        int_gap, int_a1_sq = self.get("int_gap", "int_a1_sq")
        return int_gap / run_time, math.sqrt(int_a1_sq / run_time)

    def free(self):
        self.slave.freeInstance()


def call(function, *args, **kwargs) -> int:
    """Run an fmpy call and return the FMI status (fmpy raises on Discard and Error)."""
    try:
        function(*args, **kwargs)
    except FMICallException as error:
        return error.status
    return OK
