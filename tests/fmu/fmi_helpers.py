"""A thin test-side FMI master over fmpy: set values by name, step, read, capture the log."""
from __future__ import annotations

import ctypes
import math
import struct

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \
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

    def instance(self, name="test", logging_on=False, resource_location=None,
                 model_exchange=False) -> "Instance":
        return Instance(self, name, logging_on, resource_location, model_exchange)


class Instance:
    """resource_location (a URI) replaces the unzipped resources/: then instantiation may be
    refused, leaving slave.component None, instead of raising. model_exchange makes a Model
    Exchange instance (slave is then fmpy's FMU2Model)."""

    def __init__(self, unzipped: Unzipped, name: str, logging_on: bool, resource_location=None,
                 model_exchange=False):
        self.unzipped = unzipped
        self.messages: list[tuple[int, str, str]] = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        kind = FMU2Model if model_exchange else FMU2Slave
        self.slave = kind(guid=unzipped.description.guid, unzipDirectory=unzipped.directory,
                          modelIdentifier="QuarterBike", instanceName=name)
        if resource_location is None:
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        else:
            self.slave.callbacks = self._callbacks
            self.slave.component = self.slave.fmi2Instantiate(
                name.encode(), 1, unzipped.description.guid.encode(), resource_location.encode(),
                ctypes.byref(self._callbacks), False, logging_on)       # 1: fmi2CoSimulation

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

    def start(self, rtol=1e-6, start_time=0.0, stop_time=None, **values) -> int:
        """Reset-free start: set values, set up the experiment (stop_time None: undefined),
        initialize."""
        for step in (lambda: self.set(**values),
                     lambda: call(self.slave.setupExperiment, tolerance=rtol, startTime=start_time,
                                  stopTime=stop_time),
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
        if self.slave.component is not None:
            self.slave.freeInstance()
        else:
            self.slave.freeLibrary()


def call(function, *args, **kwargs) -> int:
    """Run an fmpy call and return the FMI status (fmpy raises on Discard and Error)."""
    try:
        function(*args, **kwargs)
    except FMICallException as error:
        return error.status
    return OK


# ---- The serialized FMU state (the byte table of docs/robustness.md) ------------------------

SIMULATION_STATES = 6          # y1 v1 y2 v2 and the two objective integrals
PHASE_INSTANTIATED, PHASE_STEP_COMPLETE = 1, 4
STATE_FORMAT_VERSION = 5
ME_STATES = 9                  # variables.def CONTINUOUS_STATE entries
INTERFACE_CO_SIMULATION, INTERFACE_MODEL_EXCHANGE = 1, 2
EVENT_TIMES = ("rim_time", "bottom_time", "airborne_time")
EVENT_COUNTS = ("rim_strikes", "bottom_outs", "top_outs")


def fnv1a64(data: bytes) -> int:
    value = 0xcbf29ce484222325
    for byte in data:
        value = ((value ^ byte) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return value


class StateLayout:
    """Offset and struct format of every field of a serialized state, built from the
    documented order and variables.def, so tests can change one field and reseal the
    checksum to reach the checks behind it."""

    def __init__(self):
        import build_fmu
        parameters = [(v.name, "<d" if v.kind == "REAL_PARAMETER" else "<i")
                      for v in build_fmu.parse_variables().variables
                      if v.kind in ("REAL_PARAMETER", "INTEGER_PARAMETER")]
        fields = [("magic", "8s"), ("version", "<I"), ("size", "<I"), ("guid", "40s"),
                  ("phase", "<I"), ("started", "B"), ("start_time", "<d"), *parameters,
                  ("rtol", "<d"), ("table_in_use", "B"), ("table_rows", "<Q"),
                  ("table_checksum", "<Q"), ("table_cursor", "<Q"), ("y_ground", "<d"),
                  ("y_ground_slope", "<d"), ("input_time", "<d"), ("n", "<i"),
                  ("n_controlled", "<i"), ("t", "<d"),
                  *[(f"y{i}", "<d") for i in range(SIMULATION_STATES)], ("h", "<d"),
                  *[(f"f0_{i}", "<d") for i in range(SIMULATION_STATES)], ("f0_valid", "B"),
                  ("previous_error", "<d"), ("n_accepted", "<q"), ("n_rejected", "<q"),
                  *[(name, "<d") for name in EVENT_TIMES], *[(name, "<q") for name in EVENT_COUNTS],
                  ("min_x1", "<d"), ("min_x2", "<d"), ("events_t", "<d"), ("events_x1", "<d"),
                  ("events_x2", "<d"), ("int_gap", "<d"), ("int_a1_sq", "<d"),
                  # Model Exchange's part, after Co-Simulation's
                  ("interface", "<I"), ("me_time", "<d"), *[(f"me_x{i}", "<d") for i in range(ME_STATES)],
                  *[(f"me_{name}", "<d") for name in EVENT_TIMES], *[(f"me_{name}", "<q") for name in EVENT_COUNTS],
                  ("me_min_x1", "<d"), ("me_min_x2", "<d"), ("me_events_t", "<d"), ("me_events_x1", "<d"),
                  ("me_events_x2", "<d"),
                  # format version 5: the experiment's stop time and terrain_file's identity
                  ("stop_time_defined", "B"), ("stop_time", "<d"), ("terrain_file_hash", "<Q"),
                  ("checksum", "<Q")]
        self.fields, offset = {}, 0
        for name, fmt in fields:
            self.fields[name] = (offset, fmt)
            offset += struct.calcsize(fmt)
        self.size = offset
        self.header_size = self.fields["phase"][0]

    def read(self, data: bytes, name: str):
        offset, fmt = self.fields[name]
        return struct.unpack_from(fmt, data, offset)[0]

    def patched(self, data: bytes, name: str, value, reseal: bool = True) -> bytes:
        """data with one field replaced, and the checksum recomputed unless reseal is False."""
        offset, fmt = self.fields[name]
        changed = bytearray(data)
        struct.pack_into(fmt, changed, offset, value)
        return self.resealed(changed) if reseal else bytes(changed)

    def resealed(self, data: bytes) -> bytes:
        changed = bytearray(data)
        struct.pack_into("<Q", changed, len(changed) - 8, fnv1a64(changed[:-8]))
        return bytes(changed)
