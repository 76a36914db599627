"""`run`'s naming of a study folder: --quick is named after its config, and a name that is
taken is refused with the way to resume it or to choose another."""
from __future__ import annotations

import argparse

import pytest

from orchestrator import cli
from orchestrator.study import config
from orchestrator.study.runner import Study, StudyExists


def quick_args(config_path=None):
    return argparse.Namespace(config=config_path)


def test_quick_without_a_config_is_quick():
    assert cli._quick_name(quick_args()) == "quick"


def test_quick_with_a_config_is_named_after_the_study(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('[study]\nname = "realistic"\n')
    assert cli._quick_name(quick_args(str(path))) == "realistic-quick"


def test_a_taken_name_names_resume_and_name(tmp_path):
    folder = tmp_path / "results" / "quick"
    folder.mkdir(parents=True)
    (folder / "evaluations.csv").write_text("run_id\n")
    with pytest.raises(StudyExists) as error:
        Study.create(config.load(None), folder)
    message = str(error.value)
    assert f"`run --resume {folder}`" in message and "`--name NEW`" in message
