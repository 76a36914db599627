"""A study folder: where its files are, and the one reader of its config.toml.

Every command given a study (report, simulate, terrain, compare) reads the study's
problem here, so that it scores a design exactly as the study did. A path inside a study
folder (one of its CSVs, its reports/ folder) finds the study by walking up to the
nearest config.toml (`find_study`).
"""
from __future__ import annotations

import functools
from pathlib import Path

from ..problem import TuningProblem
from . import config as study_config

CONFIG_FILE = "config.toml"


class NotAStudyFolder(FileNotFoundError):
    """The folder does not exist or holds no study config."""


class StudyFolder:
    """The files of one study, and its resolved config and problem (read once)."""

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)

    def __repr__(self) -> str:
        return f"StudyFolder({str(self.directory)!r})"

    # ---- files -----------------------------------------------------------------------------
    @property
    def config_path(self) -> Path:
        return self.directory / CONFIG_FILE

    @property
    def evaluations_path(self) -> Path:
        return self.directory / "evaluations.csv"

    @property
    def runs_path(self) -> Path:
        return self.directory / "runs.csv"

    @property
    def terrain_dir(self) -> Path:
        return self.directory / "terrain"

    @property
    def traces_dir(self) -> Path:
        return self.directory / "traces"

    @property
    def reports_dir(self) -> Path:
        return self.directory / "reports"

    def has_config(self) -> bool:
        return self.config_path.is_file()

    # ---- the config and the problem --------------------------------------------------------
    @functools.cached_property
    def config(self) -> dict:
        """The study's resolved config; a ConfigError naming the file when it cannot be read."""
        self.require()
        return study_config.load_saved(self.config_path)

    @property
    def problem(self) -> TuningProblem:
        return study_config.problem_of(self.config)

    @property
    def name(self) -> str:
        return self.config["study"]["name"]

    def require(self) -> "StudyFolder":
        """Self, or NotAStudyFolder saying what is missing."""
        if not self.directory.exists():
            raise NotAStudyFolder(f"study folder '{self.directory}' does not exist; a study is made by "
                                  f"`python -m orchestrator run` under results/<study name>/")
        if not self.directory.is_dir():
            raise NotAStudyFolder(f"'{self.directory}' is a file, not a study folder")
        if not self.has_config():
            raise NotAStudyFolder(f"{self.directory} is not a study folder: it has no {CONFIG_FILE} "
                                  f"(start a study with `python -m orchestrator run`)")
        return self

    def config_or_none(self, notes: list[str]) -> dict | None:
        """The resolved config, or None with a note saying why (for the reports of a folder
        whose config is missing or unreadable: they fall back on the defaults)."""
        if not self.has_config():
            notes.append(f"no {CONFIG_FILE}: the study name is the directory's and every setting the default")
            return None
        try:
            return self.config
        except study_config.ConfigError as error:
            notes.append(f"{CONFIG_FILE} could not be read ({error}); defaults are used")
            return None


def find_study(path: str | Path) -> StudyFolder | None:
    """The study folder holding path (a file or folder inside it, or the folder itself), found
    by walking up to the nearest config.toml; None outside any study."""
    path = Path(path).resolve()
    for folder in (path, *path.parents) if path.is_dir() else path.parents:
        if (folder / CONFIG_FILE).is_file():
            return StudyFolder(folder)
    return None
