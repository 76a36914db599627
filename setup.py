"""The model ships inside the wheel: build_fmu.py and fmu_src/ (kept at the checkout's top,
where the README's `python build_fmu.py` uses them) are copied into the built package as
orchestrator/model/, so an installed orchestrator can build its FMU on first use
(orchestrator/sim/fmu_build.py). Everything else is in pyproject.toml."""
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

MODEL_SUFFIXES = {".c", ".h", ".def"}


def model_files() -> list[Path]:
    return [Path("build_fmu.py"), *sorted(p for p in Path("fmu_src").iterdir() if p.suffix in MODEL_SUFFIXES)]


class BuildPyWithModel(build_py):
    """build_py, plus the model's files as package data of a built (not an editable) package:
    an editable install finds them in the checkout itself."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        target = Path(self.build_lib) / "orchestrator" / "model"
        for source in model_files():
            self.mkpath(str((target / source).parent))
            self.copy_file(str(source), str(target / source))


setup(cmdclass={"build_py": BuildPyWithModel})
