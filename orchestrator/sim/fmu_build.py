"""Where the FMU comes from: the model's build script and C sources, and the place an FMU is
built on first use.

In a checkout they are `build_fmu.py` and `fmu_src/` at its top, and FMUs go to its `build/`,
as the README says. An installed wheel carries the same files as package data in
`orchestrator/model/` (setup.py copies them there), and builds its FMUs into a user cache
folder named after the sources' GUID, so an upgraded package never reuses a stale FMU.
"""
from __future__ import annotations

import functools
import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

CHECKOUT = Path(__file__).resolve().parents[2]
PACKAGE_DATA = Path(__file__).resolve().parents[1] / "model"
BUILD_SCRIPT = "build_fmu.py"
FMU_NAMES = {2: "QuarterBike.fmu", 3: "QuarterBike-fmi3.fmu"}


class FmuBuildError(RuntimeError):
    """No model sources to build from, or the build failed."""


def is_checkout() -> bool:
    """True when the package runs from a checkout (an editable install or the source tree)."""
    return (CHECKOUT / BUILD_SCRIPT).is_file() and (CHECKOUT / "fmu_src").is_dir()


def source_root() -> Path:
    """The folder holding build_fmu.py and fmu_src/: the checkout's top, else the package data."""
    if is_checkout():
        return CHECKOUT
    if (PACKAGE_DATA / BUILD_SCRIPT).is_file() and (PACKAGE_DATA / "fmu_src").is_dir():
        return PACKAGE_DATA
    raise FmuBuildError(f"the model's sources are missing: neither {CHECKOUT} (a checkout) nor "
                        f"{PACKAGE_DATA} (an installed package) holds {BUILD_SCRIPT} and fmu_src/; "
                        f"reinstall the package, or name a built FMU with --fmu or $QUARTERBIKE_FMU")


@functools.cache
def builder() -> ModuleType:
    """The build script as a module (registered as `build_fmu`, which its dataclasses need)."""
    if "build_fmu" in sys.modules:
        return sys.modules["build_fmu"]
    spec = importlib.util.spec_from_file_location("build_fmu", source_root() / BUILD_SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["build_fmu"] = module
    spec.loader.exec_module(module)
    return module


def cache_folder() -> Path:
    """$XDG_CACHE_HOME/quarterbike-tuning/fmu-<GUID of the sources> (~/.cache by default)."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "quarterbike-tuning" / f"fmu-{builder().source_guid().strip('{}')}"


def default_fmu(fmi_version: int = 2) -> Path:
    """Where the FMU of fmi_version lives when no command names one: build/ in a checkout,
    else the user cache folder."""
    folder = CHECKOUT / "build" if is_checkout() else cache_folder()
    return folder / FMU_NAMES[fmi_version]


def build(output: Path | None = None, fmi_version: int = 2) -> Path:
    """Build and validate the FMU at output (default: default_fmu(fmi_version)); errors name
    what failed."""
    output = Path(output) if output is not None else default_fmu(fmi_version)
    script = builder()
    try:
        return script.build(output, fmi_version=fmi_version)
    except script.BuildError as error:
        raise FmuBuildError(f"building the FMI {fmi_version}.0 FMU at {output} failed: {error}") from None


def build_on_first_use(output: Path, fmi_version: int = 2) -> Path:
    """output, built there first when it does not exist yet (said on stderr: it takes seconds)."""
    if not output.is_file():
        print(f"building {output} (first use) ...", file=sys.stderr)
        build(output, fmi_version)
    return output
