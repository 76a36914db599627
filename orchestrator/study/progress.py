"""Progress of a long command, on a terminal and off it: the study counts its calls,
compare and simulate the rides they score.

On a terminal: one bar (units done, their rate, time left) and, for a study on request,
one bar per run; they are cleared at the end, leaving nothing behind. Off a terminal (a
log file, CI): a plain line at most every 10 % of the units or every 30 s, whichever comes
first, with the units done of the total, the points simulated (where they are counted),
the time elapsed and the time left, and a last line at 100 %. A study's end (traces,
holdout, sensitivity sweeps) is a phase of its own, `finishing`, counted in points.
`enabled=False` (--no-progress) silences both.

The counts may come from another thread (a pool's dispatcher reporting rides): a lock
keeps the lines whole.
"""
from __future__ import annotations

import sys
import threading
import time

from tqdm import tqdm

LINE_EVERY_SHARE = 0.10      # of the units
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


class Progress:
    """total units (unit: 'call', 'ride'), done_at_start of them already done (a resumed study).
    counts_points: the line says how many points were simulated (simulated() counts them).
    phase: one step of a longer command, whose lines begin with its name ('finishing: ...')."""

    def __init__(self, total: int, unit: str, name: str, done_at_start: int = 0, enabled: bool | None = None,
                 counts_points: bool = False, stream=None, clock=time.monotonic, phase: bool = False):
        self.stream = stream or sys.stderr
        self.enabled = enabled is not False
        self.on_terminal = self.enabled and self.stream.isatty()
        self.clock = clock
        self.unit = unit
        self.total = total
        self.done_at_start = self.done = done_at_start
        self.counts_points = counts_points
        self.name_text = f"{name}: " if phase else ""    # a phase names itself in its lines
        self.points = 0
        self.started = self.last_line_time = clock()
        self.last_line_done = self.done
        self._lock = threading.Lock()
        self.overall = None
        if self.on_terminal:
            self.overall = self.bar(total, done_at_start, name)

    def bar(self, total: int, initial: int, name: str, position: int = 0) -> tqdm:
        """A bar of these units that is cleared when closed."""
        return tqdm(total=total, initial=initial, desc=name, unit=self.unit, position=position, leave=False,
                    dynamic_ncols=True, file=self.stream)

    def simulated(self, wall_time: float = 0.0) -> None:
        """A point came back from a worker."""
        with self._lock:
            self.points += 1
            if self.overall is not None and self.counts_points:
                rate = self.points / max(self.clock() - self.started, 1e-9)
                self.overall.set_postfix_str(f"{rate:.1f} points/s simulated", refresh=False)

    def count(self, units: int) -> None:
        """units more units are done."""
        with self._lock:
            self.done += units
            if not self.enabled:
                return
            if self.overall is not None:
                self.overall.update(units)
            elif self._line_due():
                self._line()

    def expect(self, units: int) -> None:
        """units more are about to be done, after the ones done: the total grows if they go
        beyond it (work that shows itself as it goes, e.g. the bisection rounds of a sweep)."""
        with self._lock:
            self._grow(max(0, self.done + units - self.total))

    def grow(self, units: int) -> None:
        """units more to do, whatever is under way (work submitted as it is found, e.g. figures)."""
        with self._lock:
            self._grow(units)

    def _grow(self, units: int) -> None:
        if units > 0:
            self.total += units
            if self.overall is not None:
                self.overall.total = self.total
                self.overall.refresh()

    def complete(self) -> None:
        """The work is done (an estimate of its total may have been high): count it to the end."""
        left = self.total - self.done
        if left > 0:
            self.count(left)

    def _line_due(self) -> bool:
        if self.done >= self.total:
            return False              # close() says 100 %: the total may still grow (expect)
        every = max(1, round(LINE_EVERY_SHARE * self.total))
        return (self.done - self.last_line_done >= every
                or self.clock() - self.last_line_time >= LINE_EVERY_SECONDS)

    def _line(self) -> None:
        now = self.clock()
        elapsed = now - self.started
        made = self.done - self.done_at_start
        if self.done >= self.total:
            left_text = "done"
        else:
            left_text = f"about {duration_text(elapsed / made * (self.total - self.done))} left" if made \
                else "time left unknown"
        points = f"{self.points} points simulated, " if self.counts_points else ""
        try:
            print(f"progress: {self.name_text}{self.done}/{self.total} {self.unit}s "
                  f"({100 * self.done / max(self.total, 1):.0f} %), {points}{duration_text(elapsed)} elapsed, "
                  f"{left_text}", file=self.stream, flush=True)
        except OSError:               # stderr is gone (a closed pipe): the work goes on without it
            self.enabled = False
        self.last_line_time, self.last_line_done = now, self.done

    def close(self) -> None:
        """The 100 % line off a terminal when all is done, or clear the bar; a count that comes
        later (a worker stopped on Ctrl-C) shows nothing."""
        with self._lock:
            if self.enabled and self.overall is None and self.done >= self.total > self.last_line_done:
                self._line()
            self.enabled = False
            if self.overall is not None:
                self.overall.close()

    def __enter__(self):
        return self

    def __exit__(self, kind, error, traceback):
        if kind is not None:          # the work failed: no 100 % line
            self.enabled = False
        self.close()


class StudyProgress(Progress):
    """The study's calls, the points its workers simulated, and on request a bar per run."""

    def __init__(self, runs: dict, budget: int, enabled: bool | None = None, run_bars: bool = False,
                 stream=None, clock=time.monotonic):
        super().__init__(budget * len(runs), "call", "study", sum(r.search.calls for r in runs.values()),
                         enabled, counts_points=True, stream=stream, clock=clock)
        self.bars = {}
        if self.on_terminal and run_bars:
            for position, (run_id, run) in enumerate(runs.items(), 1):
                self.bars[run_id] = self.bar(budget, run.search.calls, f"{run_id:<22}", position)

    def update(self, run) -> None:
        """A run was told its scores: its own bar follows."""
        bar = self.bars.get(run.spec.run_id)
        if bar is not None:
            bar.update(run.search.calls - bar.n)
            bar.set_postfix_str(f"best {run.search.best_f:.5g}", refresh=False)

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        super().close()
