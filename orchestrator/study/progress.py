"""Progress of a study on the terminal: an overall bar and one bar per run (calls done,
best score so far, rate, ETA). Silent when standard error is not a terminal."""
from __future__ import annotations

import sys
import time

from tqdm import tqdm


class StudyProgress:
    def __init__(self, runs: dict, budget: int, enabled: bool | None = None):
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.started = time.perf_counter()
        self.points = 0
        self.bars = {}
        if not self.enabled:
            return
        total = budget * len(runs)
        done = sum(r.search.calls for r in runs.values())
        self.overall = tqdm(total=total, initial=done, desc="study", unit="call", position=0,
                            dynamic_ncols=True)
        for position, (run_id, run) in enumerate(runs.items(), 1):
            self.bars[run_id] = tqdm(total=budget, initial=run.search.calls, desc=f"{run_id:<22}",
                                     unit="call", position=position, leave=True, dynamic_ncols=True)

    def simulated(self, wall_time: float) -> None:
        """A point came back from a worker."""
        self.points += 1
        if self.enabled:
            rate = self.points / max(time.perf_counter() - self.started, 1e-9)
            self.overall.set_postfix_str(f"{rate:.1f} points/s simulated", refresh=False)

    def update(self, run) -> None:
        if not self.enabled:
            return
        bar = self.bars[run.spec.run_id]
        bar.update(run.search.calls - bar.n)
        bar.set_postfix_str(f"best {run.search.best_f:.5g}", refresh=False)
        self.overall.update(sum(b.n for b in self.bars.values()) - self.overall.n)

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        if self.enabled:
            self.overall.close()
