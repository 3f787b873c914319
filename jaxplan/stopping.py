"""Stopping rules (a campaign's ``stop:``) and the plan of chunks they drive.

A grid point runs its scenarios in blocks of ``stop.block`` rows, in order.
The rule is checked only when a block is complete, on every row of the
blocks so far, so the decision, and hence every row of the file, does not
depend on ``--chunk``, on the executor or on an interruption and resume. A
grid point stops when:

- the rule is met (``met``):
  - ``ci_half_width: H``: the half-width of the success rate's 95% Wilson
    interval is at most H;
  - ``demonstrate: {failure_rate: P, confidence: C}``: the one-sided
    Clopper-Pearson upper bound on the serious-failure rate is at most P;
- the rule is shown unreachable (``unreachable``, ``demonstrate`` only): the
  lower bound at the same confidence is above P (the rate is shown to be
  higher), or even with no serious failure in all the rows left up to
  ``max_scenarios`` the upper bound would stay above P;
- ``max_scenarios`` rows are done (``max_scenarios``).

A campaign without a rule is one block of ``scenarios`` rows, which ends in
``max_scenarios`` ("all done"). ``Plan`` hands out the chunks a driver may
run now and takes back the finished ones; ``state`` recomputes the stop of
each grid point from the rows alone, for the summary.
"""

from __future__ import annotations

import numpy as np

from . import planner
from .campaign import Campaign
from .stats import lower_bound, serious_upper_bound, wilson

__all__ = ["REASONS", "decide", "state", "Plan"]

REASONS = {0: "running", 1: "met", 2: "unreachable", 3: "max_scenarios"}


def _block(camp: Campaign) -> int:
    return camp.stop["block"] if camp.stop else camp.scenarios


def decide(stop: dict | None, n: int, k_success: int, k_serious: int, S: int) -> int:
    """The reason (``REASONS``) to stop after n done rows, or 0 to go on."""
    if stop:
        if "ci_half_width" in stop:
            lo, hi = wilson(k_success, n)
            if (float(hi) - float(lo)) / 2 <= stop["ci_half_width"]:
                return 1
        else:
            p, c = stop["demonstrate"]["failure_rate"], stop["demonstrate"]["confidence"]
            if serious_upper_bound(k_serious, n, c) <= p:
                return 1
            if lower_bound(k_serious, n, c) > p or serious_upper_bound(k_serious, S, c) > p:
                return 2
    return 3 if n >= S else 0


def _walk(camp: Campaign, done, success, serious, g: int) -> tuple[int, int]:
    """(reason, first row not decided) of grid point g: the blocks walked in
    order while they are complete."""
    S, B = camp.scenarios, _block(camp)
    r = slice(g * S, (g + 1) * S)
    d, ok, bad = done[r], success[r] & done[r], serious[r] & done[r]
    end = 0
    while end < S:
        nxt = min(end + B, S)
        if not d[end:nxt].all():
            return 0, end
        end = nxt
        why = decide(camp.stop, end, int(ok[:end].sum()), int(bad[:end].sum()), S)
        if why:
            return why, end
    return 3, S


def _serious(failures) -> np.ndarray:
    return (np.asarray(failures) & planner.SERIOUS) != 0


def state(camp: Campaign, done, success, failures) -> tuple[np.ndarray, np.ndarray]:
    """Per grid point: the stop reason and the rows it stopped at (the rows
    decided so far while running)."""
    done, success, serious = np.asarray(done, bool), np.asarray(success, bool), _serious(failures)
    out = [_walk(camp, done, success, serious, g) for g in range(len(camp.grid()))]
    return np.array([o[0] for o in out], np.int8), np.array([o[1] for o in out], np.int64)


class Plan:
    """The chunks of a run: ``take()`` the ones that may run now, ``mark()``
    each finished one; a completed block opens the next, unless the grid
    point stops."""

    def __init__(self, camp: Campaign, done, success, failures, chunk: int):
        self.camp, self.chunk = camp, chunk
        self.done = np.array(done, bool)
        self.success = np.array(success, bool)
        self.serious = _serious(failures)
        self.reason = np.zeros(len(camp.grid()), np.int8)
        self.pending: list = []
        self.queued: set = set()  # (g, first id) of every chunk handed out, so none twice
        self.open = 0  # chunks queued and not yet marked done
        for g in range(len(camp.grid())):
            self._advance(g)

    def _advance(self, g: int) -> None:
        why, start = _walk(self.camp, self.done, self.success, self.serious, g)
        self.reason[g] = why
        if why:
            return
        S = self.camp.scenarios
        end = min(start + _block(self.camp), S)
        # chunk boundaries on the --chunk grid (as without a rule), cut at the block's end
        s0 = (start // self.chunk) * self.chunk
        while s0 < end:
            ids = np.arange(max(s0, start), min(s0 + self.chunk, end))
            if not self.done[g * S + ids].all() and (g, int(ids[0])) not in self.queued:
                self.pending.append((g, ids))
                self.queued.add((g, int(ids[0])))
                self.open += 1
            s0 += self.chunk

    def take(self) -> list:
        out, self.pending = self.pending, []
        return out

    def mark(self, g: int, ids, success, failures) -> None:
        rows = g * self.camp.scenarios + np.asarray(ids)
        self.done[rows] = True
        self.success[rows] = np.asarray(success, bool)
        self.serious[rows] = _serious(failures)
        self.open -= 1
        self._advance(g)

    def describe(self, g: int) -> str:
        """The rule's current figure for grid point g, for the progress line."""
        st = self.camp.stop
        if not st:
            return ""
        S = self.camp.scenarios
        r = slice(g * S, (g + 1) * S)
        d = self.done[r]
        n = int(d.sum())
        if "ci_half_width" in st:
            lo, hi = wilson(int((self.success[r] & d).sum()), n)
            return f"n={n}, CI half-width {(float(hi) - float(lo)) / 2:.3f}"
        c = st["demonstrate"]["confidence"]
        return f"n={n}, P(serious) <= {serious_upper_bound(int((self.serious[r] & d).sum()), n, c):.4f}"
