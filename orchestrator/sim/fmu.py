"""The FMI layer of the orchestrator: load the QuarterBike FMU (FMI 2.0 or 3.0
Co-Simulation) once per process with fmpy and run it fast.

A ride resets a long-lived instance, sets parameters, and takes a single doStep over the
whole ride when only the score is needed: the objectives come from the FMU's
accumulators, so Python does a dozen FMI calls per ride, not one per millisecond.
Traces (every output at a chosen interval) take one doStep per sample and are only
recorded when asked for. Fmi2Calls and Fmi3Calls are the two dialects of the same dozen
calls; the rides above them cannot tell which FMI version they drive.
"""
from __future__ import annotations

import ctypes
import functools
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2LastSuccessfulTime)
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64

from . import fmu_build
from .outcomes import RideOutcome, objectives

# The outputs a trace records, in the FMU's order.
TRACE_OUTPUTS = ("y1", "v1", "a1", "y2", "v2", "a2", "yg", "x1", "x2", "v_net", "b1",
                 "k1_mod", "k2_mod", "gap", "int_gap", "int_a1_sq")
# The ride events a ride reports (docs/fmu_variables.md), as RideOutcome fields.
EVENT_REALS = ("rim_time", "bottom_time", "airborne_time", "min_x1", "min_x2")
EVENT_INTEGERS = ("rim_strikes", "bottom_outs", "top_outs")
# Read once at the end of a run: one GetReal and one GetInteger.
REAL_ACCUMULATORS = ("int_gap", "int_a1_sq", *EVENT_REALS)
INTEGER_ACCUMULATORS = ("n_steps", "n_rejected", *EVENT_INTEGERS)


class FmuNotFound(FileNotFoundError):
    pass


class FmuUnsupported(ValueError):
    """An FMU this layer cannot drive (not FMI 2.0 or 3.0 Co-Simulation)."""


FMU_VARIABLE = "QUARTERBIKE_FMU"     # the FMU to use when a command names none


def locate_fmu(path: str | Path | None = None, build_if_missing: bool = True) -> Path:
    """The FMU to use: the given path (which must exist), else $QUARTERBIKE_FMU, else the
    default place (fmu_build.default_fmu); those two are built on first use."""
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise FmuNotFound(f"FMU '{path}' does not exist; build it with `python -m orchestrator build-fmu "
                              f"--out {path}` or leave the FMU setting out to use {fmu_build.default_fmu()}")
        return path
    path = Path(os.environ.get(FMU_VARIABLE) or fmu_build.default_fmu())
    if not path.is_file() and not build_if_missing:
        raise FmuNotFound(f"no FMU at {path}; build it with `python -m orchestrator build-fmu`")
    try:
        return fmu_build.build_on_first_use(path)
    except fmu_build.FmuBuildError as error:
        raise FmuNotFound(str(error)) from None


class QuarterBikeFmu:
    """The FMU extracted and described once per process; instances come from here."""

    def __init__(self, path: str | Path | None = None):
        self.path = locate_fmu(path)
        self.description = read_model_description(str(self.path))
        self._scratch = tempfile.TemporaryDirectory(prefix="quarterbike-")
        self.directory = extract(str(self.path), self._scratch.name)
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.fmi_major = self.description.fmiVersion.split(".")[0]
        if self.fmi_major not in FMI_CALLS or self.description.coSimulation is None:
            raise FmuUnsupported(f"FMU '{self.path}' is FMI {self.description.fmiVersion} without "
                              f"Co-Simulation; the orchestrator drives FMI 2.0 or 3.0 Co-Simulation FMUs")

    @functools.lru_cache(maxsize=64)
    def value_references(self, names: tuple[str, ...]) -> ctypes.Array:
        """A ctypes array of the value references of names (cached: runs reuse it)."""
        try:
            return (ctypes.c_uint * len(names))(*(self.variables[n].valueReference for n in names))
        except KeyError as error:
            raise KeyError(f"the FMU has no variable {error}; its variables are "
                           f"{', '.join(self.variables)}") from None

    def instance(self, name: str = "run") -> "FmuInstance":
        return FmuInstance(self, name)


class Fmi2Calls:
    """The FMI 2.0 Co-Simulation calls a ride makes, on fmpy's FMU2Slave. Arguments are
    ctypes arrays built once, so a ride costs a dozen foreign calls and no conversions."""

    def __init__(self, fmu: "QuarterBikeFmu", name: str, log):
        self._callbacks = fmi2CallbackFunctions()
        # FMI 2.0 messages are printf formats: a literal % comes as %%.
        self._callbacks.logger = fmi2CallbackLoggerTYPE(
            lambda environment, instance, status, category, message: log(message.replace(b"%%", b"%")))
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.slave = FMU2Slave(guid=fmu.description.guid, unzipDirectory=fmu.directory,
                               modelIdentifier=fmu.description.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=False)
        self.c = self.slave.component

    def reset(self):
        self.slave.fmi2Reset(self.c)

    def set_reals(self, refs, values):
        self.slave.fmi2SetReal(self.c, refs, len(refs), values)

    def set_integers(self, refs, values):
        self.slave.fmi2SetInteger(self.c, refs, len(refs), values)

    def set_strings(self, refs, values):
        self.slave.fmi2SetString(self.c, refs, len(refs), values)

    def initialize(self, rtol: float):
        self.slave.fmi2SetupExperiment(self.c, 1, rtol, 0.0, 0, 0.0)
        self.slave.fmi2EnterInitializationMode(self.c)
        self.slave.fmi2ExitInitializationMode(self.c)

    def do_step(self, time: float, step: float):
        self.slave.fmi2DoStep(self.c, time, step, 1)

    def get_reals(self, refs, buffer):
        self.slave.fmi2GetReal(self.c, refs, len(refs), buffer)

    def get_integers(self, refs, buffer):
        self.slave.fmi2GetInteger(self.c, refs, len(refs), buffer)

    def last_successful_time(self) -> float:
        value = ctypes.c_double(0.0)
        self.slave.fmi2GetRealStatus(self.c, fmi2LastSuccessfulTime, ctypes.byref(value))
        return value.value

    def free(self):
        self.slave.freeInstance()


class Fmi3Calls:
    """The same calls in FMI 3.0 Co-Simulation, on fmpy's FMU3Slave. FMI 3.0 has no
    separate status query: a doStep reports the last time it reached itself."""

    def __init__(self, fmu: "QuarterBikeFmu", name: str, log):
        self.slave = FMU3Slave(guid=fmu.description.guid, unzipDirectory=fmu.directory,
                               modelIdentifier=fmu.description.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(logMessage=lambda env, status, category, message: log(message))
        self.c = self.slave.component
        self._flags = [fmi3Boolean() for _ in range(3)]    # eventHandlingNeeded, terminate, earlyReturn
        self._reached = fmi3Float64(0.0)
        # doStep's four outputs, made once: a trace takes one doStep per sample.
        self._step_outputs = (*(ctypes.byref(flag) for flag in self._flags), ctypes.byref(self._reached))

    def reset(self):
        self.slave.fmi3Reset(self.c)
        self._reached.value = 0.0

    def set_reals(self, refs, values):
        self.slave.fmi3SetFloat64(self.c, refs, len(refs), values, len(values))

    def set_integers(self, refs, values):
        self.slave.fmi3SetInt32(self.c, refs, len(refs), values, len(values))

    def set_strings(self, refs, values):
        self.slave.fmi3SetString(self.c, refs, len(refs), values, len(values))

    def initialize(self, rtol: float):
        self.slave.fmi3EnterInitializationMode(self.c, True, rtol, 0.0, False, 0.0)
        self.slave.fmi3ExitInitializationMode(self.c)

    def do_step(self, time: float, step: float):
        self.slave.fmi3DoStep(self.c, time, step, True, *self._step_outputs)

    def get_reals(self, refs, buffer):
        self.slave.fmi3GetFloat64(self.c, refs, len(refs), buffer, len(buffer))

    def get_integers(self, refs, buffer):
        self.slave.fmi3GetInt32(self.c, refs, len(refs), buffer, len(buffer))

    def last_successful_time(self) -> float:
        return self._reached.value

    def free(self):
        self.slave.fmi3FreeInstance(self.c)


FMI_CALLS = {"2": Fmi2Calls, "3": Fmi3Calls}      # by the major version of fmiVersion


class FmuInstance:
    """One FMI instance reused for many rides (reset between them), with its own log."""

    def __init__(self, fmu: QuarterBikeFmu, name: str):
        self.fmu = fmu
        self.messages: list[str] = []
        self.calls = FMI_CALLS[fmu.fmi_major](fmu, name, self._log)
        self._fresh = True
        self._real_refs = fmu.value_references(REAL_ACCUMULATORS)
        self._integer_refs = fmu.value_references(INTEGER_ACCUMULATORS)
        self._trace_refs = fmu.value_references(TRACE_OUTPUTS)

    def _log(self, message: bytes):
        self.messages.append(message.decode(errors="replace"))

    def ride(self, reals: dict[str, float], integers: dict[str, int], terrain_file: str,
             duration: float, rtol: float, trace_interval: float | None = None) -> RideOutcome:
        """Simulate [0, duration]. Failures are outcomes with a reason, not exceptions."""
        self.messages.clear()
        started = time.perf_counter()
        samples: list[np.ndarray] = []
        try:
            self._start(reals, integers, terrain_file, rtol)
            if trace_interval is None:
                self.calls.do_step(0.0, duration)
            else:
                self._record(duration, trace_interval, samples)
            failure = None
        except FMICallException as error:
            failure = self.messages[-1] if self.messages else str(error)
        (int_gap, int_a1_sq, *event_reals), (steps, rejected, *event_counts) = self._accumulators()
        gf, rc = (math.inf, math.inf) if failure else objectives(int_gap, int_a1_sq, duration)
        if failure is None and not (math.isfinite(gf) and math.isfinite(rc)):
            failure = "the run produced non-finite objectives"
        trace = None
        if trace_interval is not None:
            trace = pd.DataFrame(np.array(samples).reshape(-1, 1 + len(TRACE_OUTPUTS)),
                                 columns=("time", *TRACE_OUTPUTS))
        events = {**dict(zip(EVENT_REALS, event_reals)), **dict(zip(EVENT_INTEGERS, event_counts))}
        return RideOutcome(gf, rc, failure is not None, failure or "", steps, rejected,
                          time.perf_counter() - started, self._time_reached(duration, failure), trace,
                          **events)

    def initial_outputs(self, reals: dict[str, float], integers: dict[str, int],
                        terrain_file: str, rtol: float) -> dict[str, float]:
        """Every trace output right after initialization (e.g. the static equilibrium)."""
        self.messages.clear()
        try:
            self._start(reals, integers, terrain_file, rtol)
            buffer = (ctypes.c_double * len(TRACE_OUTPUTS))()
            self.calls.get_reals(self._trace_refs, buffer)
        except FMICallException as error:
            raise RuntimeError(self.messages[-1] if self.messages else str(error)) from None
        return dict(zip(TRACE_OUTPUTS, buffer))

    def _start(self, reals, integers, terrain_file, rtol):
        if not self._fresh:
            self.calls.reset()
        self._fresh = False
        refs = self.fmu.value_references
        self.calls.set_reals(refs(tuple(reals)), (ctypes.c_double * len(reals))(*reals.values()))
        self.calls.set_integers(refs(tuple(integers)), (ctypes.c_int32 * len(integers))(*integers.values()))
        self.calls.set_strings(refs(("terrain_file",)), (ctypes.c_char_p * 1)(terrain_file.encode()))
        self.calls.initialize(rtol)

    def _record(self, duration: float, interval: float, samples: list[np.ndarray]) -> None:
        """Append (time, outputs...) every interval; on a failure the samples so far remain."""
        n = max(1, round(duration / interval))
        times = np.linspace(0.0, duration, n + 1)
        buffer = (ctypes.c_double * len(TRACE_OUTPUTS))()
        for k in range(n + 1):
            if k:
                self.calls.do_step(times[k - 1], times[k] - times[k - 1])
            self.calls.get_reals(self._trace_refs, buffer)
            samples.append(np.concatenate(([times[k]], buffer)))

    def _accumulators(self) -> tuple[list[float], list[int]]:
        """REAL_ACCUMULATORS and INTEGER_ACCUMULATORS as the FMU has them now; NaN and 0
        where it has none (after a failed start, or in a state that refuses the call)."""
        reals = (ctypes.c_double * len(REAL_ACCUMULATORS))()
        integers = (ctypes.c_int32 * len(INTEGER_ACCUMULATORS))()
        try:
            self.calls.get_reals(self._real_refs, reals)
        except FMICallException:
            reals[:] = [math.nan] * len(reals)
        try:
            self.calls.get_integers(self._integer_refs, integers)
        except FMICallException:
            integers[:] = [0] * len(integers)
        return list(reals), list(integers)

    def _time_reached(self, duration: float, failure: str | None) -> float:
        if failure is None:
            return duration
        try:
            return self.calls.last_successful_time()
        except FMICallException:
            return 0.0

    def free(self):
        self.calls.free()
