"""The buffers a scheme poses a step in: their layout's one definition.

A scheme fills ``rows`` = [p; dp; J; dJ], ``rhs`` = [b; db] and, when it poses Q at each
step, ``square`` = [Q; dQ; scratch] in compiled code, through :func:`views` and
:func:`square_views` (nothing else slices them); :meth:`StepLayout.step` freezes them and
only then takes the step's views, and makes the step with :meth:`QPStep.trusted`.
"""

from __future__ import annotations

from operator import itemgetter

import numba
import numpy as np

from problems.kkt import RANK_TOLERANCE, rank_checked_solve, solve_or_raise, split_solution
from problems.step import QPStep

_jit = numba.njit(cache=True, nogil=True)


@_jit
def views(rows, rhs):
    """(p, dp, J, dJ, b, db) as views of a step's buffers rows = [p; dp; J; dJ]
    (2 + 2m, n) and rhs = [b; db] (2, m): the layout's one definition, for compiled
    kernels (``views.py_func`` is the same in Python)."""
    m = rhs.shape[1]
    return rows[0], rows[1], rows[2 : 2 + m], rows[2 + m : 2 + 2 * m], rhs[0], rhs[1]


@_jit
def square_views(square):
    """(Q, dQ, scratch) as views of square = [Q; dQ; scratch] (2 + k, n, n): the scratch
    block holds the k matrices a scheme keeps beside Q and dQ (Hybrid Torque: M)."""
    return square[0], square[1], square[2:]


_views, _square_views = views.py_func, square_views.py_func


class StepLayout:
    """The buffers a scheme poses a step of n variables and m constraints in.

    * ``rows`` (2 + 2m, n) = [p; dp; J; dJ] and ``rhs`` (2, m) = [b; db], always;
    * ``square`` (squares, n, n) = [Q; dQ; scratch] when the scheme poses Q and dQ at
      each step (``squares`` >= 2), else None: fixed, frozen Q and dQ are passed to
      :meth:`step` (Repetitive Motion's I and 0).

    A scheme fills the buffers in compiled code, through :func:`views` and
    :func:`square_views` (nothing outside this module slices them), then :meth:`step`
    freezes them and only then takes the step's views: no writable view of a step's
    data is made in Python.

    Parameters
    ----------
    n, m
        Number of variables and of equality constraints.
    squares
        Number of (n, n) matrices in ``square``: 0 (none), or 2 plus the scratch ones.
    """

    __slots__ = ("_shapes", "m", "n", "squares")

    def __init__(self, n: int, m: int, squares: int = 0) -> None:
        if squares == 1 or squares < 0:
            raise ValueError(f"StepLayout: squares must be 0 or >= 2 ([Q; dQ; ...]), got {squares}")
        self.n, self.m, self.squares = n, m, squares
        self._shapes = ((squares, n, n) if squares else None, (2 + 2 * m, n), (2, m))

    def buffers(self) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """New, writable (square, rows, rhs) for one step (square None without squares)."""
        square, rows, rhs = self._shapes
        return None if square is None else np.empty(square), np.empty(rows), np.empty(rhs)

    def step(
        self,
        t: float,
        buffers: tuple[np.ndarray | None, np.ndarray, np.ndarray],
        Q: np.ndarray | None = None,
        dQ: np.ndarray | None = None,
        finite_difference: tuple[str, ...] = (),
        exact: tuple[np.ndarray, np.ndarray] | None = None,
        bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> QPStep:
        """The step at time t [s] whose arrays are views of the filled ``buffers``, made
        by :meth:`QPStep.trusted`. The buffers are frozen first (which freezes every
        view taken after, much cheaper than freezing six arrays); ``Q`` and ``dQ``
        (frozen) are for layouts without squares. ``exact``, ``bounds``: as for
        ``trusted`` (the bounds frozen already)."""
        square, rows, rhs = buffers
        rows.setflags(write=False)
        rhs.setflags(write=False)
        if square is not None:
            square.setflags(write=False)
            Q, dQ = square[0], square[1]  # square_views(square)[:2]
        m = self.m  # the views of views(rows, rhs), taken here: one call less a step
        p, dp, J, dJ, b, db = rows[0], rows[1], rows[2 : 2 + m], rows[2 + m :], rhs[0], rhs[1]
        mark = (self, square, rows, rhs, Q, bounds)  # for stacked_parts: what they view
        return QPStep.trusted(
            t, Q, p, J, b, dQ, dp, dJ, db, finite_difference, "", exact, bounds, mark
        )

    def solve(
        self, t: float, buffers: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(x, lam) of the Q, p, J, b filled in ``buffers`` so far (a layout with
        squares), as :func:`exact_solution` gives them; the buffers stay writable."""
        square, rows, rhs = buffers
        y = solve_or_raise(t, _solve_buffers, square, rows, rhs, RANK_TOLERANCE)
        return split_solution(t, y, self.n, lambda: _views(rows, rhs)[2])


@_jit
def _solve_buffers(square, rows, rhs, tolerance):
    """rank_checked_solve of the Q, p, J, b in a layout's buffers."""
    q_mat = square_views(square)[0]
    p, _, j_mat, _, b, _ = views(rows, rhs)
    return rank_checked_solve(q_mat, p, j_mat, b, tolerance)


def stacked_parts(steps: list[QPStep]) -> tuple[np.ndarray, ...] | None:
    """Q (K, n, n), p (K, n), J (K, m, n), b (K, m) of K steps that :meth:`StepLayout.step`
    made with layouts of one shape, C-contiguous, and whether each is bounded (K,):
    gathered from the steps' buffers (two arrays a step, three with squares, instead of
    four fields); None when some step was made otherwise (a relaxed or noisy step, a
    step made by hand)."""
    marks = [step._cache.get("layout") for step in steps]
    if None in marks:
        return None
    layouts = list(map(_LAYOUT, marks))
    first = layouts[0]
    shape = (first.n, first.m, first.squares)
    if layouts.count(first) != len(layouts) and any(
        (layout.n, layout.m, layout.squares) != shape for layout in layouts
    ):
        return None
    m = first.m
    rows, rhs = np.array(list(map(_ROWS, marks))), np.array(list(map(_RHS, marks)))
    # the slices of views() and square_views(), along the stacked axis 0
    p, J, b = rows[:, 0].copy(), np.ascontiguousarray(rows[:, 2 : 2 + m]), rhs[:, 0].copy()
    if first.squares:
        Q = np.array(list(map(_SQUARE, marks)))[:, 0].copy()
    else:
        fixed = list(map(_FIXED, marks))  # a fixed Q: the same frozen array at every step
        ids = list(map(id, fixed))
        if ids.count(ids[0]) == len(ids):
            Q = np.broadcast_to(fixed[0], (len(steps), *fixed[0].shape)).copy()
        else:
            Q = np.array(fixed)
    bounds = list(map(_BOUNDS, marks))
    if bounds.count(None) == len(bounds):  # no step posed bounds
        bounded = np.zeros(len(steps), dtype=bool)
    else:
        bounded = np.array([step.bounded for step in steps], dtype=bool)
    return Q, p, J, b, bounded


_LAYOUT, _SQUARE, _ROWS, _RHS, _FIXED, _BOUNDS = (itemgetter(i) for i in range(6))
