"""An SSP 1.0 archive of a study's tunings (docs/ssp.md): the quarter-bike FMU as the one
component of a system, one parameter set (.ssv) per tuning in SI units with the study's
model constants, solver parameters and terrain, and the study's plausibility verdict of
each tuning in its set's description and annotation.

Drawn from the study's files alone (reports/table2.csv, evaluations.csv, config.toml) and
the FMU's modelDescription.xml, read from the zip: nothing here loads fmpy or simulates,
except `fmpy_parameter_set`, which imports fmpy when called.
"""
from __future__ import annotations

import io
import math
import re
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pandas as pd

from .. import design, terrain
from ..analysis.tunings import read_design_csv
from ..problem import START_MODES, EvaluationSettings, TuningProblem, format_seed_list, numbered_repeats
from ..study import config as study_config
from ..study.folder import StudyFolder, find_study
from .formatting import weighting_label, weighting_text
from ..study.reading import NotAStudyError, load_study

COMPONENT = "QuarterBike"
FMU_ENTRY = f"resources/{COMPONENT}.fmu"
SSD_ENTRY = "SystemStructure.ssd"
GENERATOR = "python -m orchestrator ssp"
ANNOTATION_TYPE = "org.quarterbike.orchestrator"
VERDICT_COLUMNS = ("plausible", "implausible_reasons", "active_limits")
ZIP_TIME = (1980, 1, 1, 0, 0, 0)      # fixed, so that the same study gives the same bytes

NAMESPACES = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "qb": "urn:quarterbike:orchestrator:ssp",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
for _prefix, _uri in NAMESPACES.items():
    ET.register_namespace(_prefix, _uri)

# FMI 2.0 and 3.0 type names -> the SSP's.
SSP_TYPES = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer", "String": "String"}


def tag(prefixed: str) -> str:
    """'ssd:System' -> '{http://...}System' for ElementTree."""
    prefix, name = prefixed.split(":")
    return f"{{{NAMESPACES[prefix]}}}{name}"


# --------------------------------------------------------------------------- what is exported

@dataclass(frozen=True)
class Tuning:
    """One parameter set to be: a design (scaled units) and what the study says of it."""
    name: str                 # the .ssv file's stem and the ParameterSet's name
    design: np.ndarray
    plausible: bool | None    # None: not judged
    verdict: str              # one line: 'plausible', 'implausible: <reasons>', 'not judged: ...'
    origin: str               # where the design comes from, for the description
    details: dict             # annotation attributes (weighting, run, score, active limits)


@dataclass(frozen=True)
class Export:
    """Everything an archive is made of, besides the FMU."""
    title: str
    tunings: list[Tuning]
    problem: TuningProblem
    skipped: list[str]        # tunings left out, and why (e.g. a weighting with no stable run)


def verdict_of(plausible, reasons, active="") -> tuple[bool | None, str]:
    """The study's verdict as a flag and one line of text; a design the study did not judge
    says so rather than passing for plausible."""
    flag = _flag(plausible)
    if flag is None:
        return None, "not judged: the study gives no plausibility verdict for this design"
    limits = f"; on the [constraints] limits {active}" if _text(active) else ""
    if flag:
        return True, f"plausible{limits}"
    return False, f"IMPLAUSIBLE: {_text(reasons) or 'breaks the plausibility rules'}{limits}"


def _flag(value) -> bool | None:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    text = _text(value).lower()
    return {"true": True, "1": True, "1.0": True, "false": False, "0": False, "0.0": False}.get(text)


def _text(value) -> str:
    return "" if value is None or (isinstance(value, float) and math.isnan(value)) else str(value).strip()


def study_export(directory: str | Path) -> Export:
    """Table 2's best of each weighting and the study's start design."""
    folder = _study_folder(directory)
    table2 = _table2_of(folder)
    tunings, skipped = [], []
    for _, row in table2.iterrows():
        best = _best_tuning(row)
        if best is None:
            skipped.append(f"weighting {weighting_text(row['w_gf'], row['w_rc'])}: no stable run, no design")
        else:
            tunings.append(best)
    tunings.append(_start_tuning(folder))
    return Export(f"study {folder.name}", tunings, folder.problem, skipped)


def _study_folder(directory) -> StudyFolder:
    try:
        return StudyFolder(directory).require()
    except FileNotFoundError as error:        # NotAStudyFolder: a ValueError's one line
        raise ValueError(str(error)) from None


def _table2_of(folder: StudyFolder) -> pd.DataFrame:
    """reports/table2.csv as the study's reports wrote it, read by the one design-CSV reader."""
    path = folder.reports_dir / "table2.csv"
    if not path.is_file():
        raise ValueError(f"{folder.directory} has no Table 2 ({path} is missing): write it with "
                         f"`python -m orchestrator report {folder.directory}`")
    return read_design_csv(path, keep=VERDICT_COLUMNS)


def _best_tuning(row: pd.Series) -> Tuning | None:
    x = row[list(design.NAMES)].to_numpy(dtype=float)
    if not np.isfinite(x).all():
        return None
    plausible, verdict = verdict_of(row["plausible"], row["implausible_reasons"], row["active_limits"])
    weighting = weighting_text(row["w_gf"], row["w_rc"])
    origin = (f"Table 2's best of weighting {weighting}: {row['optimizer']} run {row['run_id']}, "
              f"score {row['saved_score']:.6g}")
    details = {"weighting": weighting, "optimizer": row["optimizer"], "run_id": row["run_id"],
               "score": repr(float(row["saved_score"])), "active_limits": _text(row["active_limits"])}
    return Tuning(f"best_{weighting_label(row['w_gf'], row['w_rc'])}", x, plausible, verdict, origin, details)


def _start_tuning(folder: StudyFolder) -> Tuning:
    """The study's start design, judged as the study judged it where it evaluated it."""
    x = np.array(folder.problem.start, dtype=float)
    plausible, verdict = _verdict_in_evaluations(folder.directory, x)
    return Tuning("start", x, plausible, verdict, "the study's start design ([study] start)",
                  {"role": "start"})


def _verdict_in_evaluations(directory: Path, x: np.ndarray) -> tuple[bool | None, str]:
    try:
        evaluations = load_study(directory).evaluations
    except NotAStudyError:
        evaluations = pd.DataFrame()
    if evaluations.empty or "plausible" not in evaluations.columns:
        return verdict_of(None, "")
    same = (evaluations[list(design.NAMES)].to_numpy(dtype=float) == x).all(axis=1)
    if not same.any():
        return None, "not judged: the study evaluated no point at this design"
    row = evaluations[same].iloc[0]
    return verdict_of(row["plausible"], row.get("implausible_reasons", ""))


def csv_export(path: str | Path, study_dir: str | Path | None = None) -> Export:
    """Every row of a design CSV, on the problem of study_dir, else of the study the file
    lies in, else the paper's."""
    path = Path(path)
    table = read_design_csv(path, keep=VERDICT_COLUMNS)
    folder = _study_folder(study_dir) if study_dir else find_study(path)
    problem = folder.problem if folder else study_config.problem_of(study_config.load(None))
    names = numbered_repeats((_file_name(label, i) for i, label in enumerate(table["label"])), mark="_")
    tunings = []
    for name, (i, row) in zip(names, table.iterrows()):
        plausible, verdict = verdict_of(row["plausible"], row["implausible_reasons"], row["active_limits"])
        if plausible is None:
            verdict = f"not judged: {path.name} gives no plausibility verdict for this row"
        tunings.append(Tuning(name, row[list(design.NAMES)].to_numpy(dtype=float), plausible, verdict,
                              f"{path.name} row {i} ({row['label']})",
                              {"label": str(row["label"]), "row": str(i)}))
    where = f"study {folder.name}" if folder else "the paper's problem"
    return Export(f"{path.name} on {where}", tunings, problem, [])


def _file_name(label: str, row: int) -> str:
    """A label as a file stem: letters, digits, '.', '-' and '_'; the row number without one."""
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", str(label)).strip("._")
    return stem or f"row{row}"


# --------------------------------------------------------------------------- the FMU's interface

@dataclass(frozen=True)
class Variable:
    name: str
    causality: str
    type: str            # the SSP's: Real, Integer, String
    unit: str


@dataclass(frozen=True)
class FmuInterface:
    fmi_version: str
    variables: dict[str, Variable]
    units: list[ET.Element]      # the FMU's <Unit> elements, with their <BaseUnit>

    def of_causality(self, causality: str) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == causality]


def read_interface(fmu: Path) -> FmuInterface:
    """The FMU's variables and units, from modelDescription.xml in the zip (FMI 2.0 or 3.0)."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            root = ET.fromstring(archive.read("modelDescription.xml"))
    except (zipfile.BadZipFile, KeyError) as error:
        raise ValueError(f"'{fmu}' is not an FMU ({error})") from None
    variables = {}
    for element in root.find("ModelVariables"):
        typed = element if element.tag != "ScalarVariable" else next(iter(element))  # FMI 2.0 nests the type
        kind = SSP_TYPES.get(typed.tag)
        if kind and element.get("causality") in ("parameter", "input", "output"):
            variables[element.get("name")] = Variable(element.get("name"), element.get("causality"), kind,
                                                      typed.get("unit", ""))
    definitions = root.find("UnitDefinitions")
    units = [] if definitions is None else list(definitions)
    return FmuInterface(root.get("fmiVersion"), variables, units)


# --------------------------------------------------------------------------- parameter values

def terrain_spec(settings: EvaluationSettings) -> terrain.TerrainSpec:
    """The terrain the study traces on: its terrain's own speed if ridden, else its first speed."""
    speed = settings.terrain.speed if settings.terrain.speed in settings.ridden_speeds else settings.ridden_speeds[0]
    return settings.terrain_at(speed)


def terrain_file_name(seed: int) -> str:
    return f"terrain_seed{seed}.csv"


def terrain_csv(seed: int, settings: EvaluationSettings) -> bytes:
    """The trace seed's table exactly as the study's rides read it (terrain.write_table)."""
    time, height = terrain.table(seed, terrain_spec(settings))
    buffer = io.StringIO()
    np.savetxt(buffer, np.column_stack((time, height)), delimiter=",", header="time,y_ground",
               comments="", fmt="%.17g")
    return buffer.getvalue().encode()


def parameter_values(x, problem: TuningProblem) -> dict[str, float | int | str]:
    """The FMU parameters of design x on the problem, as the study's evaluator sets them: the
    design in SI units, the model constants, abs_tol, start_mode, max_steps, solver_version,
    terrain_file."""
    s = problem.settings
    return {**design.to_fmu_parameters(x), **asdict(s.model), "abs_tol": s.solver.abs_tol,
            "start_mode": START_MODES[s.start_mode], "max_steps": s.solver.max_steps,
            "solver_version": s.solver.version, "terrain_file": terrain_file_name(problem.trace_seed)}


def _value_text(value) -> str:
    """Exact text of a value: repr of a float reads back as the same double."""
    return repr(float(value)) if isinstance(value, float) else str(value)


# --------------------------------------------------------------------------- the XML files

def _typed(parent: ET.Element, namespace: str, variable: Variable, value=None) -> ET.Element:
    element = ET.SubElement(parent, tag(f"{namespace}:{variable.type}"))
    if value is not None:
        element.set("value", _value_text(value))
    if variable.type == "Real" and variable.unit:
        element.set("unit", variable.unit)
    return element


def _units(parent: ET.Element, namespace: str, interface: FmuInterface, used: set[str]) -> None:
    """The FMU's unit definitions that are used, as ssc:Unit elements."""
    chosen = [u for u in interface.units if u.get("name") in used]
    if not chosen:
        return
    units = ET.SubElement(parent, tag(f"{namespace}:Units"))
    for unit in chosen:
        element = ET.SubElement(units, tag("ssc:Unit"), name=unit.get("name"))
        base = unit.find("BaseUnit")
        ET.SubElement(element, tag("ssc:BaseUnit"), dict(base.attrib) if base is not None else {})


def _annotation(parent: ET.Element, namespace: str, element_name: str, attributes: dict) -> None:
    """An ssc:Annotation of our type in the file's own <Annotations> (ssd: or ssv:)."""
    annotations = ET.SubElement(parent, tag(f"{namespace}:Annotations"))
    annotation = ET.SubElement(annotations, tag("ssc:Annotation"), type=ANNOTATION_TYPE)
    ET.SubElement(annotation, tag(f"qb:{element_name}"), {k: str(v) for k, v in attributes.items()})


def parameter_set_xml(tuning: Tuning, problem: TuningProblem, interface: FmuInterface) -> bytes:
    """One .ssv: the parameters in SI units, named as the FMU's variables (the binding is
    on the component), the verdict in the description and the annotation."""
    values = parameter_values(tuning.design, problem)
    root = ET.Element(tag("ssv:ParameterSet"), version="1.0", name=tuning.name,
                      description=f"{tuning.verdict}. {tuning.origin}", generationTool=GENERATOR)
    parameters = ET.SubElement(root, tag("ssv:Parameters"))
    for name, value in values.items():
        variable = _fmu_parameter(interface, name)
        _typed(ET.SubElement(parameters, tag("ssv:Parameter"), name=name), "ssv", variable, value)
    _units(root, "ssv", interface, {_fmu_parameter(interface, n).unit for n in values})
    verdict = {"plausible": "not judged" if tuning.plausible is None else str(tuning.plausible).lower(),
               "verdict": tuning.verdict, "origin": tuning.origin, **tuning.details}
    _annotation(root, "ssv", "Tuning", verdict)
    return _document(root)


def _fmu_parameter(interface: FmuInterface, name: str) -> Variable:
    variable = interface.variables.get(name)
    if variable is None or variable.causality != "parameter":
        raise ValueError(f"the FMU has no parameter '{name}': it is not the quarter-bike FMU "
                         f"this orchestrator builds (python build_fmu.py)")
    return variable


def system_xml(export: Export, interface: FmuInterface, bound: Tuning) -> bytes:
    """SystemStructure.ssd: the FMU as the one component of a system with no connectors and no
    connections (the form libcosim, ecos and fmpy all load, docs/ssp.md), and the bound
    parameter set on the component. An FMI 2.0 component lists its outputs and the
    parameters the sets give as connectors; an FMI 3.0 one lists none (SSP 1.0's connector
    types describe FMI 1.0 and 2.0 variables, and a connector is needed only by a connection)."""
    s = export.problem.settings
    root = ET.Element(tag("ssd:SystemStructureDescription"), version="1.0", name=COMPONENT,
                      description=f"Tunings of {export.title}", generationTool=GENERATOR)
    system = ET.SubElement(root, tag("ssd:System"), name="QuarterBikeSystem",
                           description="the quarter-bike FMU alone; it reads its terrain from the table "
                                       "that terrain_file names, so its y_ground input is left unconnected")
    component = ET.SubElement(ET.SubElement(system, tag("ssd:Elements")), tag("ssd:Component"),
                              name=COMPONENT, source=FMU_ENTRY, implementation="CoSimulation")
    listed = []
    if interface.fmi_version.startswith("2."):
        names = list(parameter_values(bound.design, export.problem))
        listed = interface.of_causality("output") + [_fmu_parameter(interface, n) for n in names]
        _connectors(component, listed)
    bindings = ET.SubElement(component, tag("ssd:ParameterBindings"))
    ET.SubElement(bindings, tag("ssd:ParameterBinding"), source=f"resources/{bound.name}.ssv")
    _units(root, "ssd", interface, {v.unit for v in listed if v.type == "Real"})
    experiment = ET.SubElement(root, tag("ssd:DefaultExperiment"), startTime="0.0", stopTime=repr(float(s.duration)))
    _ride_in_one_step(experiment, s.duration)
    _annotation(root, "ssd", "Study", {
        "title": export.title, "parameterSets": " ".join(t.name for t in export.tunings),
        "boundParameterSet": bound.name, "relativeTolerance": repr(s.solver.rtol),
        "traceSeed": export.problem.trace_seed, "seeds": format_seed_list(s.seeds),
        "terrain": terrain.describe(terrain_spec(s), export.problem.trace_seed)})
    return _document(root)


def _ride_in_one_step(experiment: ET.Element, duration: float) -> None:
    """libcosim's fixed-step algorithm (its annotation type) with the ride as its one step,
    as the study rides: libcosim takes its algorithm from here when given no step size."""
    annotations = ET.SubElement(experiment, tag("ssd:Annotations"))
    annotation = ET.SubElement(annotations, tag("ssc:Annotation"), type="com.opensimulationplatform")
    ET.SubElement(ET.SubElement(annotation, tag("osp:Algorithm")), tag("osp:FixedStepAlgorithm"),
                  baseStepSize=repr(float(duration)))


def _connectors(parent: ET.Element, variables: list[Variable]) -> None:
    connectors = ET.SubElement(parent, tag("ssd:Connectors"))
    for variable in variables:
        _typed(ET.SubElement(connectors, tag("ssd:Connector"), name=variable.name, kind=variable.causality),
               "ssc", variable)


def _document(root: ET.Element) -> bytes:
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


# --------------------------------------------------------------------------- the archive

def fmu_with_terrain(fmu: Path, name: str, table: bytes) -> bytes:
    """The FMU with the terrain table added to its resources/, so that terrain_file = name
    resolves in any importer (the FMU reads relative names against its own resources); every
    other entry is copied unchanged."""
    with zipfile.ZipFile(fmu) as source:
        files = {info.filename: source.read(info) for info in source.infolist() if not info.is_dir()}
    files[f"resources/{name}"] = table
    return _zip_bytes(files)


def _zip_bytes(files: dict[str, bytes]) -> bytes:
    """A deterministic zip: sorted entries, fixed timestamps and permissions."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name in sorted(files):
            entry = zipfile.ZipInfo(name, date_time=ZIP_TIME)
            entry.external_attr = 0o644 << 16
            entry.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(entry, files[name])
    return buffer.getvalue()


def bound_tuning(export: Export, bind: str | None = None) -> Tuning:
    """The set the SSD binds: `bind` by its name, else `start` for a study, else the first."""
    names = [t.name for t in export.tunings]
    if bind is None:
        bind = "start" if "start" in names else names[0]
    if bind not in names:
        raise ValueError(f"--bind {bind}: the archive has no parameter set of that name; "
                         f"its sets are {', '.join(names)}")
    return export.tunings[names.index(bind)]


def archive_files(export: Export, fmu: Path, bind: str | None = None) -> dict[str, bytes]:
    """Every entry of the archive by name; the SSD binds the set named `bind` (bound_tuning)."""
    if not export.tunings:
        raise ValueError(f"{export.title}: no tuning to export")
    bound = bound_tuning(export, bind)
    interface = read_interface(fmu)
    table_name = terrain_file_name(export.problem.trace_seed)
    table = terrain_csv(export.problem.trace_seed, export.problem.settings)
    files = {SSD_ENTRY: system_xml(export, interface, bound), FMU_ENTRY: fmu_with_terrain(fmu, table_name, table),
             f"resources/{table_name}": table}
    for tuning in export.tunings:
        files[f"resources/{tuning.name}.ssv"] = parameter_set_xml(tuning, export.problem, interface)
    return files


def write_ssp(export: Export, fmu: str | Path, out: str | Path, bind: str | None = None) -> Path:
    """Write the archive at out (a .ssp file), replacing it whole or not at all."""
    out = Path(out)
    data = _zip_bytes(archive_files(export, Path(fmu), bind))
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.name + ".partial")
    partial.write_bytes(data)
    partial.replace(out)
    return out


def summary(export: Export, out: Path, fmu: Path, bind: str | None = None) -> str:
    """What the command prints: each parameter set with its verdict, and which one is bound."""
    bound = bound_tuning(export, bind).name
    lines = [f"{out}: SSP 1.0 archive of {export.title}, FMU {fmu}, "
             f"terrain seed {export.problem.trace_seed} bound to terrain_file, parameter set {bound} bound"]
    lines += [f"  {t.name}.ssv{' (bound)' if t.name == bound else ''}: {t.verdict}" for t in export.tunings]
    lines += [f"  left out: {reason}" for reason in export.skipped]
    return "\n".join(lines)


# --------------------------------------------------------------------------- fmpy

def fmpy_parameter_set(archive: str | Path, name: str):
    """The set `name` of the archive as fmpy's simulate_ssp takes it: names prefixed with the
    component (fmpy matches '<component>.<variable>' and ignores the SSD's bindings), and
    without terrain_file (fmpy 0.3's simulate_ssp sets no String; it raises on one)."""
    from fmpy.ssp.ssd import read_ssv
    parameter_set = read_ssv(str(archive), resource=f"resources/{name}.ssv", validate=True)
    numeric = [p for p in parameter_set.parameters if p.type != "String"]
    for parameter in numeric:
        parameter.name = f"{COMPONENT}.{parameter.name}"
    parameter_set.parameters = numeric
    return parameter_set
