"""A study's progress, on a terminal and off it.

On a terminal: one bar for the study (calls done, points simulated per second, time left)
and, on request, one bar per run; they are cleared when the study ends, leaving nothing
behind. Off a terminal (a log file, CI): a plain line at most every 10 % of the calls or
every 30 s, whichever comes first, with the calls done of the total, the points simulated,
the time elapsed and the time left. `enabled=False` (--no-progress) silences both.
"""
from __future__ import annotations

import sys
import time

from tqdm import tqdm

LINE_EVERY_SHARE = 0.10      # of the calls
LINE_EVERY_SECONDS = 30.0


def duration_text(seconds: float) -> str:
    """'42 s', '3 min 5 s', '1 h 02 min'."""
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    minutes, seconds = divmod(round(seconds), 60)
    if minutes < 60:
        return f"{minutes} min {seconds} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


class StudyProgress:
    def __init__(self, runs: dict, budget: int, enabled: bool | None = None, run_bars: bool = False,
                 stream=None, clock=time.monotonic):
        self.stream = stream or sys.stderr
        self.enabled = enabled is not False
        self.on_terminal = self.enabled and self.stream.isatty()
        self.clock = clock
        self.total = budget * len(runs)
        self.done_at_start = sum(r.search.calls for r in runs.values())
        self.done = self.done_at_start
        self.points = 0
        self.started = self.last_line_time = clock()
        self.last_line_calls = self.done
        self.bars = {}
        self.overall = None
        if self.on_terminal:
            self.overall = tqdm(total=self.total, initial=self.done, desc="study", unit="call", leave=False,
                                dynamic_ncols=True, file=self.stream)
            if run_bars:
                for position, (run_id, run) in enumerate(runs.items(), 1):
                    self.bars[run_id] = tqdm(total=budget, initial=run.search.calls, desc=f"{run_id:<22}",
                                             unit="call", position=position, leave=False, dynamic_ncols=True,
                                             file=self.stream)

    def simulated(self, wall_time: float) -> None:
        """A point came back from a worker."""
        self.points += 1
        if self.overall is not None:
            rate = self.points / max(self.clock() - self.started, 1e-9)
            self.overall.set_postfix_str(f"{rate:.1f} points/s simulated", refresh=False)

    def update(self, run) -> None:
        """A run was told its scores: its own bar follows."""
        bar = self.bars.get(run.spec.run_id)
        if bar is not None:
            bar.update(run.search.calls - bar.n)
            bar.set_postfix_str(f"best {run.search.best_f:.5g}", refresh=False)

    def count(self, calls: int) -> None:
        """calls more calls are done."""
        self.done += calls
        if self.overall is not None:
            self.overall.update(calls)
        elif self.enabled and self._line_due():
            self._line()

    def _line_due(self) -> bool:
        if self.done >= self.total:
            return False              # the study's own finish line says it
        every = max(1, round(LINE_EVERY_SHARE * self.total))
        return (self.done - self.last_line_calls >= every
                or self.clock() - self.last_line_time >= LINE_EVERY_SECONDS)

    def _line(self) -> None:
        now = self.clock()
        elapsed = now - self.started
        made = self.done - self.done_at_start
        left = elapsed / made * (self.total - self.done) if made else float("nan")
        left_text = duration_text(left) if made else "unknown"
        print(f"progress: {self.done}/{self.total} calls ({100 * self.done / self.total:.0f} %), "
              f"{self.points} points simulated, {duration_text(elapsed)} elapsed, about {left_text} left",
              file=self.stream, flush=True)
        self.last_line_time, self.last_line_calls = now, self.done

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        if self.overall is not None:
            self.overall.close()
