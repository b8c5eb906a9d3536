"""The progress line of a run: cells done, steps per second, time left, drawn by tqdm.

The bar counts each cell's expected cost (:func:`bench.estimate.job_cost`, the
committed runs' wall time per step of its solver), not its steps alone: a step of
``exact`` costs about 5 us and one of ``qpsolvers:osqp`` about 500 us, so tqdm's time
left (its unsmoothed rate: expected cost done per second of the whole run) is weighted
by what is still to run. On a terminal it is tqdm's live bar; in a log (no terminal),
the same line formatted by tqdm, one line every few seconds and one at the end.
"""

from __future__ import annotations

import shutil
import time
from typing import TextIO

from tqdm import tqdm

#: The line: bar, cells and step rate (the postfix), time left by the expected cost.
_FORMAT = "[{bar:24}]{postfix}, {remaining} left"
_LOG_EVERY_S = 5.0


class Progress:
    """One status line: cells done, steps per second, time left.

    Parameters
    ----------
    total_cells, total_steps
        What the run has to do.
    stream
        Where the line goes; None for no line.
    total_cost
        The run's expected cost [s of work]; default: the steps (every step equal).
    """

    def __init__(
        self,
        total_cells: int,
        total_steps: int,
        stream: TextIO | None,
        total_cost: float | None = None,
    ) -> None:
        self.total_cells, self.total_steps = total_cells, total_steps
        self.total_cost = float(total_steps) if total_cost is None else float(total_cost)
        self.cells = self.steps = 0
        self.cost = 0.0
        self.stream = stream
        self.start = time.perf_counter()
        self.tty = bool(stream and stream.isatty())
        self._last_line = 0.0
        self._bar = None
        if self.tty:
            # smoothing 0: the rate averaged over the whole run, as the cost weights mean
            # a terminal that reports no width (a pty under `script`) would get no line
            size = shutil.get_terminal_size((0, 0))
            self._bar = tqdm(total=self.total_cost, file=stream, bar_format=_FORMAT,
                             ascii=" #", smoothing=0, mininterval=0.2, leave=True,
                             ncols=size.columns or 100, nrows=size.lines or 24,
                             postfix=self._postfix(0.0))  # fmt: skip

    def _postfix(self, elapsed: float) -> str:
        rate = self.steps / max(elapsed, 1e-9)
        return f"{self.cells}/{self.total_cells} cells, {rate:,.0f} steps/s"

    def update(self, cells: int, steps: int, cost: float | None = None) -> None:
        """``cells`` and ``steps`` more done, at an expected ``cost`` (default: the steps)."""
        self.cells += cells
        self.steps += steps
        added = float(steps) if cost is None else float(cost)
        self.cost += added
        if self.stream is None:
            return
        now = time.perf_counter()
        finished = self.cells == self.total_cells
        if self._bar is not None:
            self._bar.set_postfix_str(self._postfix(now - self.start), refresh=False)
            self._bar.update(added)
            if finished:
                self._bar.close()
            return
        if not finished and now - self._last_line < _LOG_EVERY_S:
            return  # in a log, one line every few seconds is enough
        self._last_line = now
        elapsed = max(now - self.start, 1e-9)
        line = tqdm.format_meter(
            n=min(self.cost, self.total_cost),
            total=self.total_cost,
            elapsed=elapsed,
            ncols=None,
            bar_format=_FORMAT,
            ascii=" #",
            postfix=self._postfix(elapsed),
        )
        self.stream.write(line + "\n")
        self.stream.flush()
