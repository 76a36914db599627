"""Build the QuarterBike FMU (Model Exchange and Co-Simulation) from fmu_src/.

    python build_fmu.py [--fmi-version 2|3] [--out build/QuarterBike.fmu] [--cc gcc]

Compiles the C sources with the system C compiler against the FMI headers that ship
inside the installed fmpy package, generates modelDescription.xml from the one variable
list (fmu_src/variables.def), packs binary, sources and a demo terrain table into the
FMU, and validates the result with fmpy. FMI 2.0 (build/QuarterBike.fmu) is the default;
--fmi-version 3 writes build/QuarterBike-fmi3.fmu. The same sources give a byte-identical
FMU, so rebuilding is idempotent.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

ROOT = Path(__file__).resolve().parent
SOURCE_DIR = ROOT / "fmu_src"
DEFAULT_OUTPUT = ROOT / "build" / "QuarterBike.fmu"
DEFAULT_OUTPUT_FMI3 = ROOT / "build" / "QuarterBike-fmi3.fmu"
MODEL_IDENTIFIER = "QuarterBike"
# One run without FMI (what bench/c_loop.c links), then the FMI-free instance core that
# every FMI version shares, then one thin layer per version.
SIMULATION_SOURCES = ["simulation.c", "model.c", "dopri5.c", "dense_ride.c", "ride_events.c", "quartic.c",
                      "terrain_table.c", "variables.c"]
CORE_SOURCES = ["fmu_instance.c", "model_exchange.c", *SIMULATION_SOURCES, "resource_uri.c",
                "fmu_state.c"]
LAYER_SOURCES = {2: "fmi2_functions.c", 3: "fmi3_functions.c"}
C_SOURCES = [LAYER_SOURCES[2], *CORE_SOURCES]          # FMI 2.0
FMI3_C_SOURCES = [LAYER_SOURCES[3], *CORE_SOURCES]


def c_sources(fmi_version: int = 2) -> list[str]:
    return C_SOURCES if fmi_version == 2 else FMI3_C_SOURCES
DEMO_TERRAIN = "demo_terrain.csv"
DEMO_TERRAIN_SEED = 1
CFLAGS = ["-std=c11", "-O2", "-Wall", "-Wextra", "-ffp-contract=off"]
# The FMU's shared object exports the FMI functions alone: the core's functions are hidden,
# and the FMI headers declare each fmi2*/fmi3* function with FMI2_Export / FMI3_Export
# (visibility "default"), so those stay. Only the FMU gets this: the harnesses, the fuzz
# targets and bench/c_loop.c link the sources into executables, and a test loads
# terrain_table.c alone as a library.
FMU_CFLAGS = ["-fvisibility=hidden"]

# Base-unit exponents (kg, m, s) of every unit variables.def uses.
UNITS = {
    "1": {}, "m": {"m": 1}, "m/s": {"m": 1, "s": -1}, "m/s2": {"m": 1, "s": -2},
    "kg": {"kg": 1}, "N/m": {"kg": 1, "s": -2}, "N.s/m": {"kg": 1, "s": -1},
    "s/m": {"s": 1, "m": -1}, "s": {"s": 1}, "m2/s3": {"m": 2, "s": -3}, "m2/s4": {"m": 2, "s": -4},
}
LOG_CATEGORIES = {
    "logStatusWarning": "Warnings (e.g. the run passes the end of the terrain table); only with logging on",
    "logStatusDiscard": "Why a doStep was discarded (always reported)",
    "logStatusError": "Errors: bad arguments, calls in the wrong state, bad parameters or tables (always reported)",
}


class BuildError(RuntimeError):
    """A build step failed; the message says what to do about it."""


# ---- The variable list ------------------------------------------------------------------

@dataclass
class Variable:
    kind: str                 # the macro name in variables.def
    name: str
    value_reference: int
    description: str
    start: str | None = None
    unit: str | None = None
    attributes: dict = field(default_factory=dict)   # min / max of the type element

    @property
    def type_name(self) -> str:
        return {"INTEGER_PARAMETER": "Integer", "INTEGER_OUTPUT": "Integer",
                "STRING_PARAMETER": "String"}.get(self.kind, "Real")

    @property
    def causality(self) -> str:
        return self.kind.split("_")[-1].lower()


@dataclass
class ModelInfo:
    variables: list[Variable]
    default_experiment: dict[str, str]
    states: list[tuple[str, str]] = field(default_factory=list)   # (state, its derivative)
    event_indicators: list[str] = field(default_factory=list)
    independent: Variable | None = None                           # FMI 3.0's time
    fmi3_descriptions: dict[str, str] = field(default_factory=dict)   # where FMI 3.0's differs

    def by_name(self) -> dict[str, Variable]:
        return {v.name: v for v in self.variables}


_ENTRY = re.compile(r"^(REAL_PARAMETER|INTEGER_PARAMETER|STRING_PARAMETER|REAL_INPUT|REAL_OUTPUT|"
                    r"INTEGER_OUTPUT|INDEPENDENT|CONTINUOUS_STATE|EVENT_INDICATOR|DEFAULT_EXPERIMENT|"
                    r"FMI3_DESCRIPTION)"
                    r"\s*\((.*)\)\s*$")
_ARGUMENT = re.compile(r'\s*("(?:[^"\\]|\\.)*"|[^,]+?)\s*(?:,|$)')
# The declared bounds of variables.def's bound column; the FMU accepts exactly these values,
# the bound included (fmu_src/variables.c within_bound). A positive parameter's min is the
# smallest positive normal double, so that zero is outside the declared range.
_SMALLEST_POSITIVE = repr(sys.float_info.min)            # 2.2250738585072014e-308
_BOUNDS = {"ANY": {}, "POSITIVE": {"min": _SMALLEST_POSITIVE}, "NONNEGATIVE": {"min": "0"},
           "NEGATIVE": {"max": "-" + _SMALLEST_POSITIVE}}


def _arguments(text: str) -> list[str]:
    return [a[1:-1] if a.startswith('"') else a for a in _ARGUMENT.findall(text)]


def parse_variables(path: Path = SOURCE_DIR / "variables.def") -> ModelInfo:
    """Read variables.def: the entries at the start of a line, outside comments."""
    info = ModelInfo([], {})
    for number, line in enumerate(path.read_text().splitlines(), 1):
        match = _ENTRY.match(line.strip())
        if not match or line.startswith("#"):
            continue
        kind, args = match.group(1), _arguments(match.group(2))
        try:
            if kind == "DEFAULT_EXPERIMENT":
                info.default_experiment = dict(zip(("startTime", "stopTime", "tolerance", "stepSize"),
                                                   args, strict=True))
            elif kind == "CONTINUOUS_STATE":
                state, derivative = args
                info.states.append((state, derivative))
            elif kind == "EVENT_INDICATOR":
                (variable,) = args
                info.event_indicators.append(variable)
            elif kind == "FMI3_DESCRIPTION":
                name, description = args
                info.fmi3_descriptions[name] = description
            elif kind == "INDEPENDENT":
                name, vr, unit, description = args
                info.independent = Variable(kind, name, int(vr), description, unit=unit)
            else:
                info.variables.append(_variable(kind, args))
        except (ValueError, KeyError) as error:
            raise BuildError(f"{path}:{number}: malformed {kind} entry ({error})") from error
    _check_model_exchange(path, info)
    return info


def _check_model_exchange(path: Path, info: ModelInfo) -> None:
    """Unique value references (time's included); states, derivatives and indicators are
    Real outputs."""
    references = [v.value_reference for v in info.variables]
    references += [info.independent.value_reference] if info.independent else []
    if len(set(references)) != len(references):
        raise BuildError(f"{path}: value references are not unique")
    by_name = info.by_name()
    named = [name for pair in info.states for name in pair] + info.event_indicators
    for name in info.fmi3_descriptions:
        if name not in by_name:
            raise BuildError(f"{path}: FMI3_DESCRIPTION of '{name}', which is not a variable")
    for name in named:
        if name not in by_name or by_name[name].kind != "REAL_OUTPUT":
            raise BuildError(f"{path}: '{name}' (a state, derivative or event indicator) is not a Real output")


def _variable(kind: str, args: list[str]) -> Variable:
    if kind == "REAL_PARAMETER":
        name, vr, start, unit, bound, description = args
        return Variable(kind, name, int(vr), description, start, unit, dict(_BOUNDS[bound]))
    if kind == "INTEGER_PARAMETER":
        name, vr, start, low, high, description = args
        return Variable(kind, name, int(vr), description, start, attributes={"min": low, "max": high})
    if kind == "STRING_PARAMETER":
        name, vr, start, description = args
        return Variable(kind, name, int(vr), description, start)
    if kind == "REAL_INPUT":
        name, vr, start, unit, description = args
        return Variable(kind, name, int(vr), description, start, unit)
    if kind == "REAL_OUTPUT":
        name, vr, unit, description = args
        return Variable(kind, name, int(vr), description, unit=unit)
    name, vr, description = args
    return Variable(kind, name, int(vr), description)


# ---- modelDescription.xml ---------------------------------------------------------------

def _number(text: str) -> str:
    """C literal to XML number: '1.0e-6' stays, '6000.0' becomes '6000'."""
    value = float(text)
    return repr(int(value)) if value.is_integer() and abs(value) < 1e15 else repr(value)


DESCRIPTION = ("Quarter-bike suspension: frame and wheel masses, nonlinear spring, "
               "four-regime damper and tire, rolling over tabulated terrain")


def _units_categories_experiment(root: ET.Element, info: ModelInfo) -> None:
    """The elements both FMI versions write alike, in the schema's order."""
    units = ET.SubElement(root, "UnitDefinitions")
    independent = [info.independent] if info.independent and root.get("fmiVersion") == "3.0" else []
    for unit in sorted({v.unit for v in info.variables + independent if v.unit}):
        ET.SubElement(ET.SubElement(units, "Unit", {"name": unit}), "BaseUnit",
                      {k: str(e) for k, e in UNITS[unit].items()})
    categories = ET.SubElement(root, "LogCategories")
    for name, description in LOG_CATEGORIES.items():
        ET.SubElement(categories, "Category", {"name": name, "description": description})
    ET.SubElement(root, "DefaultExperiment", {k: _number(v) for k, v in info.default_experiment.items()})


def _finish(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def model_description(info: ModelInfo, guid: str) -> bytes:
    """FMI 2.0: Model Exchange and Co-Simulation, each listing its sources."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": MODEL_IDENTIFIER, "guid": guid, "description": DESCRIPTION,
        "generationTool": "build_fmu.py", "variableNamingConvention": "flat",
        "numberOfEventIndicators": str(len(info.event_indicators))})
    me = ET.SubElement(root, "ModelExchange", {
        "modelIdentifier": MODEL_IDENTIFIER, "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true"})
    cosim = ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": MODEL_IDENTIFIER, "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": "true", "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true"})
    for interface in (me, cosim):
        sources = ET.SubElement(interface, "SourceFiles")
        for name in C_SOURCES:
            ET.SubElement(sources, "File", {"name": name})
    _units_categories_experiment(root, info)

    index = {v.name: i for i, v in enumerate(info.variables, 1)}
    derivative_of = {derivative: state for state, derivative in info.states}
    variables = ET.SubElement(root, "ModelVariables")
    for v in info.variables:
        element = _scalar_variable(v)
        if v.name in derivative_of:
            element[0].set("derivative", str(index[derivative_of[v.name]]))
        variables.append(element)
    outputs = [index[v.name] for v in info.variables if v.causality == "output"]
    structure = ET.SubElement(root, "ModelStructure")
    sections = {"Outputs": outputs, "Derivatives": [index[d] for _, d in info.states],
                "InitialUnknowns": outputs}
    for section, indices in sections.items():
        element = ET.SubElement(structure, section)
        for i in indices:
            ET.SubElement(element, "Unknown", {"index": str(i)})
    return _finish(root)


FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "String": "String"}


def model_description_fmi3(info: ModelInfo, token: str) -> bytes:
    """FMI 3.0: Model Exchange and Co-Simulation (sources in sources/buildDescription.xml)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": MODEL_IDENTIFIER, "instantiationToken": token,
        "description": DESCRIPTION, "generationTool": "build_fmu.py",
        "variableNamingConvention": "flat"})
    state_flags = {"canGetAndSetFMUState": "true", "canSerializeFMUState": "true"}
    ET.SubElement(root, "ModelExchange", {"modelIdentifier": MODEL_IDENTIFIER,
                                          "needsCompletedIntegratorStep": "true", **state_flags})
    ET.SubElement(root, "CoSimulation", {"modelIdentifier": MODEL_IDENTIFIER,
                                         "canHandleVariableCommunicationStepSize": "true", **state_flags})
    _units_categories_experiment(root, info)

    by_name = info.by_name()
    derivative_of = {derivative: state for state, derivative in info.states}
    variables = ET.SubElement(root, "ModelVariables")
    time = info.independent
    ET.SubElement(variables, "Float64", {"name": time.name, "valueReference": str(time.value_reference),
                                         "description": time.description, "causality": "independent",
                                         "variability": "continuous", "unit": time.unit})
    for v in info.variables:
        element = _fmi3_variable(v)
        element.set("description", info.fmi3_descriptions.get(v.name, v.description))
        if v.name in derivative_of:
            element.set("derivative", str(by_name[derivative_of[v.name]].value_reference))
        variables.append(element)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [v.value_reference for v in info.variables if v.causality == "output"]
    sections = [("Output", outputs),
                ("ContinuousStateDerivative", [by_name[d].value_reference for _, d in info.states]),
                ("InitialUnknown", outputs),
                ("EventIndicator", [by_name[z].value_reference for z in info.event_indicators])]
    for tag, references in sections:
        for vr in references:
            ET.SubElement(structure, tag, {"valueReference": str(vr)})
    return _finish(root)


def _fmi3_variable(v: Variable) -> ET.Element:
    element = _scalar_variable(v)
    typed = element[0]
    attributes = dict(element.attrib)
    fmi3 = ET.Element(FMI3_TYPES[v.type_name], attributes)
    start = typed.attrib.pop("start", None)
    if v.type_name == "String":
        if start is not None:
            ET.SubElement(fmi3, "Start", {"value": start})
    elif start is not None:
        fmi3.set("start", start)
    for key, value in typed.attrib.items():
        fmi3.set(key, value)
    return fmi3


def build_description(sources: list[str]) -> bytes:
    """FMI 3.0's sources/buildDescription.xml: what `fmpy compile` and other tools build from."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    configuration = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": MODEL_IDENTIFIER})
    source_set = ET.SubElement(configuration, "SourceFileSet", {"language": "C11"})
    for name in sources:
        ET.SubElement(source_set, "SourceFile", {"name": name})
    return _finish(root)


def _scalar_variable(v: Variable) -> ET.Element:
    if v.causality == "parameter":
        attributes = {"causality": "parameter", "variability": "fixed", "initial": "exact"}
    elif v.causality == "input":
        attributes = {"causality": "input", "variability": "continuous"}
    else:
        attributes = {"causality": "output",
                      "variability": "continuous" if v.type_name == "Real" else "discrete"}
    element = ET.Element("ScalarVariable", {"name": v.name, "valueReference": str(v.value_reference),
                                            "description": v.description, **attributes})
    typed = {}
    if v.start is not None:
        typed["start"] = v.start if v.type_name == "String" else _number(v.start)
    if v.unit:
        typed["unit"] = v.unit
    typed.update(v.attributes)
    ET.SubElement(element, v.type_name, typed)
    return element


# How the ride-event outputs are counted (fmu_src/ride_events.c), for the variable docs.
RIDE_EVENT_NOTES = """\
## Ride events

In Co-Simulation, `rim_time`, `rim_strikes`, `bottom_time`, `bottom_outs`, `top_outs`,
`airborne_time`, `min_x1` and `min_x2` cover the run since its start (`fmu_src/ride_events.c`);
`fmi2Reset` clears them and the FMU state carries them. How they are found depends on
`solver_version`: version 2 (the default) follows the integrator's dense output inside every
step, version 1 counts on its accepted steps. In Model Exchange the host integrates the three
times as states and the counts change at state events (docs/fmi.md).

- **Zones.** Rim: x2 <= 0 (tire fully compressed). Bottom-out: x1 <= -1 (suspension past full
  compression). Top-out: x1 >= 0 (past full extension). Airborne: x2 > 1 (gap > 0).
- **Entries** (`rim_strikes`, `bottom_outs`, `top_outs`): version 2, a crossing into the zone,
  wherever inside a step it falls; version 1, an accepted point inside the zone whose previous
  accepted point is outside it. The initial point counts when it is inside: a design whose
  static equilibrium is on the rim has `rim_strikes` = 1 at t = 0, and the unloaded start
  (`start_mode` 1, x1 = 0) is a top-out.
- **Times** (`rim_time`, `bottom_time`, `airborne_time`): version 2, the lengths between the
  crossings; version 1, x1 and x2 taken as linear in time between two accepted points.
- **Minima** (`min_x1`, `min_x2`): version 2, of the whole trajectory; version 1, over the
  accepted points, the initial one included.
- **Resolution.** Version 2 finds every crossing of the dense output, a quartic in time per
  state (x2 a quartic on each linear piece of the terrain table), from rigorous range bounds,
  so one 10 s `doStep` counts what 0.1 ms steps count. Version 1 misses an excursion that
  begins and ends within one accepted step (no entry, no time): on the default design and
  terrain (seeds 1-20, rtol 1e-5) a 10 s run takes about 2280 accepted steps, 4.4 ms each on
  average, and a master stepping every 1 ms caps them at 1 ms. A jump of the `y_ground` input
  shows at the next accepted point.
"""


def variables_markdown(info: ModelInfo) -> str:
    """The variable table for the documentation (docs/fmu_variables.md is this, verbatim)."""
    lines = ["# QuarterBike FMU variables", "",
             "Generated from `fmu_src/variables.def` by `python build_fmu.py --docs docs/fmu_variables.md`;",
             "a test keeps this file equal to the list. Parameters are `fixed`: set them before",
             "initialization (after `fmi2Reset` for a new run). A parameter accepts exactly the values",
             "from its min to its max, both included (docs/fmi.md, Parameter bounds).", "",
             "| name | causality | type | unit | start | min | max | description |",
             "|---|---|---|---|---|---|---|---|"]
    for v in info.variables:
        start = "" if v.start is None else (f'"{v.start}"' if v.type_name == "String" else _number(v.start))
        low, high = v.attributes.get("min", ""), v.attributes.get("max", "")
        lines.append(f"| `{v.name}` | {v.causality} | {v.type_name} | {v.unit or ''} | {start} | {low} | {high} "
                     f"| {v.description} |")
    experiment = ", ".join(f"{k} {_number(v)}" for k, v in info.default_experiment.items())
    time = info.independent
    lines += ["", f"DefaultExperiment: {experiment}.", "",
              f"FMI 3.0 adds the independent variable `{time.name}` (Float64, {time.unit}, value reference "
              f"{time.value_reference}); every other variable keeps its name and value reference, Reals as "
              "Float64 and Integers as Int32.",
              *[f"Its description of `{name}`: {text}." for name, text in info.fmi3_descriptions.items()], "",
              "## Model Exchange", "",
              "Continuous states, in the order of the state vector, each with the output that is its "
              "derivative:", "", "| # | state | derivative |", "|---|---|---|"]
    lines += [f"| {i} | `{state}` | `{derivative}` |" for i, (state, derivative) in enumerate(info.states)]
    lines += ["", "Event indicators, in order (a state event where one crosses zero):", ""]
    lines += [f"{i}. `{name}`" for i, name in enumerate(info.event_indicators)]
    return "\n".join(lines + ["", "See docs/fmi.md for what each FMU offers.", "", RIDE_EVENT_NOTES])


# ---- Compiling --------------------------------------------------------------------------

def fmi_headers(fmi_version: int = 2) -> Path:
    """The FMI headers (2.0 or 3.0) inside the installed fmpy package."""
    try:
        import fmpy
    except ImportError as error:
        raise BuildError("fmpy is not installed: run `pip install -e .` first") from error
    headers = Path(fmpy.__file__).parent / "c-code"
    if not (headers / f"fmi{fmi_version}Functions.h").is_file():
        raise BuildError(f"fmpy {fmpy.__version__} ships no FMI {fmi_version}.0 headers in {headers}; "
                         "upgrade it with `pip install -U fmpy`")
    return headers


def find_compiler(requested: str | None = None) -> str:
    candidates = [requested] if requested else [os.environ.get("CC"), "cc", "gcc", "clang"]
    for candidate in filter(None, candidates):
        if shutil.which(candidate):
            return candidate
    raise BuildError("no C compiler found" + (f" ('{requested}' is not on PATH)" if requested else "")
                     + ": install one (e.g. `apt-get install gcc`) or name it with --cc or $CC")


def compile_c(sources: list[Path], output: Path, include_dirs: list[Path], *, shared: bool,
              compiler: str | None = None, extra_flags: list[str] = ()) -> Path:
    """Compile sources into a shared library or an executable; raise BuildError on failure."""
    output.parent.mkdir(parents=True, exist_ok=True)
    command = [find_compiler(compiler), *CFLAGS, *extra_flags,
               *(["-shared", "-fPIC"] if shared else []),
               *[f"-I{d}" for d in include_dirs], *map(str, sources), "-o", str(output), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise BuildError(f"compilation failed:\n{' '.join(command)}\n{result.stderr}")
    return output


def source_guid() -> str:
    """A GUID that changes exactly when the sources or the variable list change."""
    digest = hashlib.sha256()
    for path in sorted(SOURCE_DIR.iterdir()):
        if path.is_file():
            digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return "{" + str(uuid.UUID(bytes=digest.digest()[:16], version=5)) + "}"


def write_guid_header(directory: Path, guid: str) -> Path:
    path = directory / "guid.h"
    path.write_text("/* Generated by build_fmu.py: the GUID of modelDescription.xml. */\n"
                    f'#define QUARTERBIKE_GUID "{guid}"\n')
    return path


# ---- Packing and validating -------------------------------------------------------------

def _platform(fmi_version: int = 2) -> tuple[str, str]:
    """The binaries/ folder of this platform (FMI 3.0 names it by a tuple) and the library suffix."""
    from fmpy import platform, platform_tuple, sharedLibraryExtension
    return (platform if fmi_version == 2 else platform_tuple), sharedLibraryExtension


def _write_zip(archive: Path, files: dict[str, bytes]) -> None:
    """A deterministic zip: sorted entries, fixed timestamps."""
    archive.parent.mkdir(parents=True, exist_ok=True)
    temporary = archive.with_suffix(f".fmu.partial{os.getpid()}")  # concurrent builds never share it
    with zipfile.ZipFile(temporary, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            entry = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            entry.external_attr = 0o644 << 16
            entry.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(entry, files[name])
    temporary.replace(archive)


def demo_terrain_csv(directory: Path) -> Path:
    sys.path.insert(0, str(ROOT))
    from orchestrator import terrain
    time, height = terrain.table(DEMO_TERRAIN_SEED)
    return terrain.write_table(directory / DEMO_TERRAIN, time, height)


def validate(fmu: Path) -> None:
    """fmpy's model-description validation, then a one-second run of each interface on the
    demo table."""
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu
    problems = validate_fmu(str(fmu))
    if problems:
        raise BuildError("fmpy rejects the FMU:\n  " + "\n  ".join(problems))
    import numpy as np
    for interface in ("CoSimulation", "ModelExchange"):
        # fmpy's CVode evaluates the model past the stop time, which the FMU refuses once it
        # is defined: Model Exchange runs without one (docs/fmi.md, Stop time).
        result = simulate_fmu(str(fmu), stop_time=1.0, output_interval=0.1, fmi_type=interface,
                              start_values={"terrain_file": DEMO_TERRAIN}, output=["y1", "int_a1_sq"],
                              set_stop_time=interface == "CoSimulation")
        if not np.isfinite(np.array(result.tolist(), dtype=float)).all():
            raise BuildError(f"the FMU ran ({interface}) but produced NaN outputs on the demo terrain")


def build(output: Path | None = None, compiler: str | None = None, check: bool = True,
          fmi_version: int = 2) -> Path:
    """Build the FMI 2.0 (default) or 3.0 FMU at output (default: its place in build/)."""
    if fmi_version not in LAYER_SOURCES:
        raise BuildError(f"FMI version {fmi_version} is not supported (2 or 3)")
    output = output or (DEFAULT_OUTPUT if fmi_version == 2 else DEFAULT_OUTPUT_FMI3)
    info = parse_variables()
    guid = source_guid()
    platform, extension = _platform(fmi_version)
    sources = c_sources(fmi_version)
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        write_guid_header(scratch, guid)
        binary = compile_c([SOURCE_DIR / s for s in sources], scratch / (MODEL_IDENTIFIER + extension),
                           [SOURCE_DIR, scratch, fmi_headers(fmi_version)], shared=True, compiler=compiler,
                           extra_flags=FMU_CFLAGS)
        description = (model_description(info, guid) if fmi_version == 2
                       else model_description_fmi3(info, guid))
        files = {
            "modelDescription.xml": description,
            f"binaries/{platform}/{MODEL_IDENTIFIER}{extension}": binary.read_bytes(),
            f"resources/{DEMO_TERRAIN}": demo_terrain_csv(scratch).read_bytes(),
            "sources/guid.h": (scratch / "guid.h").read_bytes(),
        }
        if fmi_version == 3:
            files["sources/buildDescription.xml"] = build_description(sources)
        # This version's layer and the shared core; the other version's layer stays out.
        other_layers = set(LAYER_SOURCES.values()) - {LAYER_SOURCES[fmi_version]}
        for path in sorted(SOURCE_DIR.iterdir()):
            if path.suffix in {".c", ".h", ".def"} and path.name not in other_layers:
                files[f"sources/{path.name}"] = path.read_bytes()
        _write_zip(output, files)
    if check:
        validate(output)
    return output


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmi-version", type=int, choices=sorted(LAYER_SOURCES), default=2,
                        help="FMI version (default %(default)s)")
    parser.add_argument("--out", type=Path, help=f"FMU to write (default: {DEFAULT_OUTPUT.relative_to(ROOT)}, "
                        f"or {DEFAULT_OUTPUT_FMI3.relative_to(ROOT)} for FMI 3.0)")
    parser.add_argument("--cc", help="C compiler (default: $CC, cc, gcc or clang)")
    parser.add_argument("--no-validate", action="store_true", help="skip the fmpy validation")
    parser.add_argument("--docs", type=Path, help="also write the variable table (Markdown) here")
    args = parser.parse_args(argv)
    if args.docs:
        args.docs.write_text(variables_markdown(parse_variables()))
    try:
        fmu = build(args.out, args.cc, check=not args.no_validate, fmi_version=args.fmi_version)
    except BuildError as error:
        print(f"build_fmu: {error}", file=sys.stderr)
        return 1
    print(f"built and validated {fmu}" if not args.no_validate else f"built {fmu}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
