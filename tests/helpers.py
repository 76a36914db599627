"""What many test files do: run a study from a config written for the test."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path


def run_config(config: Path, *flags: str) -> subprocess.CompletedProcess:
    """`python -m orchestrator run --config config --no-progress *flags`, which must succeed."""
    done = subprocess.run([sys.executable, "-m", "orchestrator", "run", "--config", str(config), "--no-progress",
                           *flags], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done


def cli(*args, timeout: float = 600, **options) -> subprocess.CompletedProcess:
    """`python -m orchestrator *args` in a process of its own, its output captured as text;
    options go to subprocess.run (cwd, env)."""
    return subprocess.run([sys.executable, "-m", "orchestrator", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, **options)
