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
