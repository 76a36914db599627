"""A ride that stopped before its end, as its figures and printed summaries name it.

A failed ride's trace is real up to the time it reached, but every statistic of it (damper-zone
shares, peak acceleration, spectrum, airtimes) would describe a ride that did not happen. The
figures and summaries therefore say FAILED, with the time and the reason, and show this note
where those statistics would be.

- :class:`RideFailure`  the time reached and the reason, in a title's and a note's words
- :func:`of_trace`      the failure a trace shows by ending before its ride's end
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import pandas as pd

TITLE_REASON_LENGTH = 48      # characters of the reason a figure's title keeps
UNRECORDED = "its trace ends early (no reason recorded)"

# The FMU's discard message repeats the time (given apart) and ends with step counts: neither
# helps a reader of a title or a note.
_FMU_PREFIX = re.compile(r"^integration stopped at t = \S+ s of \S+ s: ")
_STEP_COUNTS = re.compile(r"\s*\(\d+ steps accepted, \d+ rejected\)$")


@dataclass(frozen=True)
class RideFailure:
    """Where a ride stopped (time, s) and why (the FMU's reason); seed names the ride when
    several were traced."""
    time: float
    reason: str
    seed: int | None = None

    @property
    def short_reason(self) -> str:
        """The reason without the FMU's repeated time and step counts."""
        return _STEP_COUNTS.sub("", _FMU_PREFIX.sub("", self.reason.strip())) or UNRECORDED

    def title(self) -> str:
        """'FAILED at t = 0.00102 s: max_steps integrator steps taken before the...'."""
        return f"FAILED at t = {self.time:.3g} s{self._on_seed()}: {_shortened(self.short_reason)}"

    def note(self) -> str:
        """What a panel shows instead of the statistics of the ride that did not happen."""
        return f"the ride{self._on_seed()} failed at t = {self.time:.3g} s:\n{self.short_reason}"

    def titled(self, title: str) -> str:
        """A figure's title with the failure in front of it."""
        return f"{self.title()}\n{title}"

    def _on_seed(self) -> str:
        return "" if self.seed is None else f" on seed {self.seed}"


def _shortened(text: str) -> str:
    if len(text) <= TITLE_REASON_LENGTH:
        return text
    return text[:TITLE_REASON_LENGTH].rsplit(" ", 1)[0] + "..."


def of_trace(trace: pd.DataFrame, duration: float, reason: str = "", seed: int | None = None
             ) -> RideFailure | None:
    """The failure of a ride of `duration` s whose trace ends before it (a complete ride's
    trace ends at the duration exactly: its last sample is taken there); None if complete.
    Without a reason the note says it was not recorded."""
    ends = float(trace["time"].iloc[-1]) if len(trace) else 0.0
    if ends >= duration:
        return None
    return RideFailure(ends, reason or UNRECORDED, seed)


def of_outcome(outcome, seed: int | None = None) -> RideFailure | None:
    """The failure of a ride outcome (sim/outcomes.RideOutcome), at the time it reached; None
    if it completed."""
    return RideFailure(outcome.time_reached, outcome.reason, seed) if outcome.failed else None
