"""Runs shared by the Model Exchange and FMI 3.0 tests: the designs of the issue, terrain
tables of seeds 1-3, a Co-Simulation run as the orchestrator makes it (one 10 s doStep at
the FMU's default tolerance) through either FMI version, and a Model Exchange run under
fmpy's CVode."""
from __future__ import annotations

import math

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from orchestrator import design, terrain

SEEDS = (1, 2, 3)
RUN_TIME = 10.0
# Scaled units (kN/m, kN.s/m, m/s): the default design, a realistic best one, and a soft
# one that strikes the rim and bottoms out often, so that event counts are compared too.
DESIGNS = {
    "default": list(design.DEFAULT),
    "best": [6.849730001996877, 61.69773710559957, 0.7306546683214054, 0.5746600482182633,
             0.524295407160233, 0.5946007940667093, 1.1018725228364814, -1.9608924213691588],
    "soft": [3.0, 9.0, 0.3, 0.3, 0.2, 0.2, 2.0, -2.0],
}
# fmpy's Model Exchange loop runs CVode in its normal mode, which evaluates the model past
# each output point (up to one internal step) and so past the stop time: with the stop time
# defined (fmpy's default) the FMU refuses those fmi2SetTime calls and CVode fails. Model
# Exchange runs under fmpy leave the stop time undefined (docs/fmi.md, Stop time).
ME_UNDER_FMPY = {"set_stop_time": False}
COUNTS = ("rim_strikes", "bottom_outs", "top_outs")
RESULTS = ("int_gap", "int_a1_sq", "n_steps", *COUNTS)
# Everything a Co-Simulation ride ends with: the results, the rejected steps, the zone times
# and the minima, and the state at the end.
ALL_RESULTS = (*RESULTS, "n_rejected", "rim_time", "bottom_time", "airborne_time", "min_x1", "min_x2",
               "y1", "v1", "y2", "v2", "a1")


def terrain_tables(directory) -> dict[int, str]:
    tables = {}
    for seed in SEEDS:
        time, height = terrain.table(seed)
        tables[seed] = str(terrain.write_table(directory / f"seed{seed}.csv", time, height))
    return tables


def start_values(design_name: str, table: str) -> dict:
    return {"terrain_file": table, **design.to_fmu_parameters(DESIGNS[design_name])}


class CoSimulation:
    """One long-lived Co-Simulation instance of an FMU (either version), run after run."""

    def __init__(self, fmu_path, directory):
        self.description = read_model_description(str(fmu_path))
        self.version = 3 if self.description.fmiVersion.startswith("3") else 2
        unzipped = extract(str(fmu_path), str(directory))
        kind = FMU3Slave if self.version == 3 else FMU2Slave
        self.slave = kind(guid=self.description.guid, unzipDirectory=unzipped,
                          modelIdentifier="QuarterBike", instanceName="run")
        self.slave.instantiate()
        self.variables = {v.name: v for v in self.description.modelVariables}

    def _set(self, values):
        for name, value in values.items():
            v = self.variables[name]
            if v.type == "String":
                self.slave.setString([v.valueReference], [value])
            elif v.type in ("Integer", "Int32"):
                (self.slave.setInt32 if self.version == 3 else self.slave.setInteger)([v.valueReference], [value])
            else:
                (self.slave.setFloat64 if self.version == 3 else self.slave.setReal)([v.valueReference], [value])

    def _get(self, name):
        v = self.variables[name]
        if v.type in ("Integer", "Int32"):
            return (self.slave.getInt32 if self.version == 3 else self.slave.getInteger)([v.valueReference])[0]
        return (self.slave.getFloat64 if self.version == 3 else self.slave.getReal)([v.valueReference])[0]

    def run(self, values, steps=(RUN_TIME,), names=RESULTS) -> dict:
        """Reset, set values, initialize at the default tolerance, take the given steps;
        the named results at the end."""
        self.slave.reset()
        self._set(values)
        if self.version == 3:
            self.slave.enterInitializationMode()
        else:
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        t = 0.0
        for h in steps:
            self.slave.doStep(t, h)
            t += h
        return {name: self._get(name) for name in names}

    def free(self):
        self.slave.terminate()
        self.slave.freeInstance()


def model_exchange(fmu_path, values) -> np.ndarray:
    """A run under CVode at rtol 1e-8, sampled every millisecond and at every event."""
    return simulate_fmu(str(fmu_path), fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-8,
                        stop_time=RUN_TIME, output_interval=1e-3, record_events=True, start_values=values,
                        output=["x1", "x2", *RESULTS], **ME_UNDER_FMPY)


def objectives(int_gap, int_a1_sq, run_time=RUN_TIME) -> tuple[float, float]:
    return int_gap / run_time, math.sqrt(int_a1_sq / run_time)


def zone_crossings(result: np.ndarray) -> np.ndarray:
    """When the trajectory enters or leaves a counted zone (rim x2 <= 0, bottom-out x1 <= -1,
    top-out x1 >= 0). Each is a state event, so its time is among the samples."""
    inside = np.column_stack([result["x2"] <= 0.0, result["x1"] <= -1.0, result["x1"] >= 0.0])
    changed = np.any(inside[1:] != inside[:-1], axis=1)
    return np.unique(result["time"][1:][changed])
