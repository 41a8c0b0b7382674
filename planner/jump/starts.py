"""The multi-start solve of the jump NLP: the order of the starts and one start's solve.

:class:`MultiStart` is the part of :class:`~planner.jump.JumpPlanner` that runs the
starts of one solve: the warm-start table's projection, the last solution, the
caller's guess and :data:`COLD_GUESSES`, then the IPOPT fallback; each start's
elastic SQP, with a polishing SQP of the plain NLP when it stops just short of
feasible. It reads the planner's built NLP (``nlp``, ``params``, ``_g``, ``_lbg``,
``_ubg``, ``_n``, ``_elastic_rows``, ``_bounds``), its solvers (``_solver``,
``_robust``, ``_table_solver``), ``warm_table``, ``_reference`` and ``_last``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from planner.jump.costs import objective_for
from planner.model import BodyState, Obstacle

# A failed solve's best point is polished on the plain NLP when its largest violation is at
# most this (a start stopped just short of feasible; farther ones diverge when polished).
POLISH_VIOLATION = 1e-3


# Cold-start guesses (scaled α's, T_air2). The first three are the original generic guesses
# (a symmetric strong push with no horizontal force; brake the hind leg and push forward with
# the front for a near obstacle; the paper's Fig. 7 profile): when feasible they give short,
# low jumps that executed best in MuJoCo. The others are solutions found by continuation over
# v0 ∈ {2.4, 2.8} m/s × d ∈ [0.65, 1.2] m × h ∈ [0.25, 0.43] m with the knee-aware swing
# curves, each feasible for several cells of that grid (a near-maximal push of both legs).
COLD_GUESSES: tuple[tuple[float, ...], ...] = (
    (0.0, 0.0, 0.95, 0.95, 0.30),
    (0.2, -0.5, 0.95, 0.8, 0.20),
    (-0.18, -0.178, 0.756, 1.0, 0.30),
    (0.1318, -0.1812, 0.9992, 0.9969, 0.3074),
    (0.0605, -0.0396, 0.9989, 0.9976, 0.3241),
    (0.1029, -0.0464, 0.9988, 0.9984, 0.3516),
    (0.0941, -0.0115, 0.9989, 0.9988, 0.3636),
)


@dataclass
class _Tally:
    """What the starts of one solve have done so far: counts, the best point, the status."""

    iterations: int = 0
    starts: int = 0
    best: tuple[float, np.ndarray, str] | None = None  # (violation, point, status)
    status: str = "not_solved"


@dataclass(frozen=True)
class _Start:
    """One start of a solve: its solver, its guess, its known violation (or None), p."""

    solver: Any
    guess: dict[str, np.ndarray]
    violation: float | None
    p: np.ndarray


class MultiStart:
    """The starts of a jump solve, mixed into :class:`~planner.jump.JumpPlanner`."""

    COLD_GUESSES: tuple[tuple[float, ...], ...] = COLD_GUESSES

    def _violation(self, w: np.ndarray, p: np.ndarray) -> float:
        """Largest violation of the plain (non-elastic) constraints and bounds."""
        w = w[: self._n]
        g = np.asarray(self._g(w, p)).ravel()
        viol = np.maximum(self._lbg - g, 0.0) + np.maximum(g - self._ubg, 0.0)
        viol = np.concatenate(
            [viol, np.maximum(self.nlp.lbx - w, 0.0), np.maximum(w - self.nlp.ubx, 0.0)]
        )
        return float(np.max(viol)) if np.all(np.isfinite(g)) else math.inf

    def _violation_of_result(self, res: dict[str, Any]) -> float:
        """:meth:`_violation` of a solver result's point, from the g the solver returned.

        The elastic rows are g + σ (rows with a lower bound) and g − σ (upper bound), so
        the plain g is recovered from them without evaluating it again (0.9 ms a start).
        """
        x = np.asarray(res["x"]).ravel()
        g = np.asarray(res["g"]).ravel()
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(g))):
            return math.inf
        w, sigma = x[: self._n], x[self._n]
        lo, hi = self._elastic_rows
        viol = np.concatenate(
            [
                np.maximum(self._lbg[lo] - (g[: lo.size] - sigma), 0.0),
                np.maximum((g[lo.size :] + sigma) - self._ubg[hi], 0.0),
                np.maximum(self.nlp.lbx - w, 0.0),
                np.maximum(w - self.nlp.ubx, 0.0),
            ]
        )
        return float(np.max(viol))

    def _starts(
        self, warm: bool, first: np.ndarray | None
    ) -> list[tuple[Any, dict[str, np.ndarray]]]:
        """(solver, initial guess) pairs in the order they are tried."""
        variable = objective_for(self.params).variable
        extra = [] if variable is None else [variable.cold_start]
        guesses = ([tuple(first)] if first is not None else []) + list(self.COLD_GUESSES)
        cold = [{"x0": np.array([*g, *extra])} for g in guesses]
        starts = [(self._solver, self._last)] if warm and self._last is not None else []
        starts += [(self._solver, g) for g in cold]
        if self._robust is not None:
            starts += [(self._robust, g) for g in cold[:1]]
        return starts

    def _clear_solver_state(self, solver: Any) -> None:
        """Re-solve the reference problem from its solution so a failed start leaves no trace."""
        if self.params.qp_solver != "qpoases" or solver is not self._solver:
            return  # DAQP keeps no state between calls; only the SQP's qpOASES does
        if self._reference is None or not self._reference[1].size:
            return
        p, w = self._reference
        try:
            solver(p=p, x0=w, lbx=self.nlp.lbx, ubx=self.nlp.ubx, lbg=self._lbg, ubg=self._ubg)
        except RuntimeError:
            pass

    def _start_order(
        self,
        state: BodyState,
        obstacle: Obstacle,
        p: np.ndarray,
        given: list[tuple[Any, dict[str, np.ndarray]]] | None,
        warm_start: bool,
        first: np.ndarray | None,
        warm_if_closer: bool,
    ) -> tuple[list[tuple[Any, dict[str, np.ndarray]]], dict[int, float]]:
        """The (solver, guess) starts in the order tried, and the violations already known.

        ``given`` is :meth:`refine`'s list (None: :meth:`_starts`); the warm-start table's
        start goes first. Returns the starts and {start index: violation of its point at p}.
        """
        starts = list(given or self._starts(warm_start, first))
        if given is None and self.warm_table is not None:
            guess = self.warm_table.guess(state.vx_mps, obstacle.distance_m, obstacle.height_m)
            if guess is not None:  # the table's start first (capped; the rest as before)
                starts.insert(0, (self._table_solver, {"x0": guess, "ref": guess}))
        known: dict[int, float] = {}
        if warm_if_closer and len(starts) > 1:
            # Single capped starts from goal-box plans (bench/bench_jump.py's cases): the
            # warm start is the better first start after a small move (2 cm, 0.02 rad:
            # 24 of 24 feasible, the first cold guess 15; 4 cm, 0.05 rad: 20 vs 17 of 23)
            # and the worse one after a landing (9 cm, 0.1 rad, 0.1 m/s: 18 vs 38 of 40;
            # the two-box course's seeds 2 and 5: the warm start fails, the guess
            # succeeds). Their violations at the new parameters tell the cases apart:
            # warm/guess ~0.09 and 0.25-0.49 after the small moves, 0.7-1.6 after the
            # landings. The warm start goes first only when it is under half the guess's.
            known = {i: self._violation(starts[i][1]["x0"], p) for i in (0, 1)}
            if not known[0] < 0.5 * known[1]:
                starts[:2] = starts[1::-1]
                known = {0: known[1], 1: known[0]}
        if given is not None and self.warm_table is not None and starts:
            # refine(): the table's guess goes first when it violates the constraints at
            # the new start less than the first two starts do.
            guess = self.warm_table.guess(state.vx_mps, obstacle.distance_m, obstacle.height_m)
            if guess is not None:  # its projection first (as in solve())
                starts.insert(0, (self._table_solver, {"x0": guess, "ref": guess}))
                known = {i + 1: v for i, v in known.items()}
        return starts, known

    def _run_start(
        self, start: _Start, polish: Any, watch: Any, budget: float, tally: _Tally
    ) -> bool:
        """Solve from one start into ``tally``; whether its point is feasible (stop)."""
        solver, guess, p = start.solver, start.guess, start.p
        tally.starts += 1
        watch.charge("jump_start")
        lbx, ubx, lbg, ubg = self._bounds
        p_start = p
        if "ref" in guess:  # the table's projection: w_ref after the parameters
            p_start = np.r_[p, guess["ref"]]
            guess = {"x0": guess["x0"]}
        if guess["x0"].size == self._n:  # a cold guess: start σ at its violation
            viol0 = start.violation
            if viol0 is None:
                viol0 = self._violation(guess["x0"], p)
            sigma0 = min(viol0, 9.0) + 1e-3
            guess = {"x0": np.r_[guess["x0"], sigma0]}
        try:
            res = solver(p=p_start, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **guess)
        except RuntimeError as err:  # a backend failure on one start is not fatal
            tally.status = f"solver_error: {err}"
            return False
        try:
            stats = solver.stats()
        except RuntimeError as err:  # CasADi cannot report stats after a NaN failure
            tally.status = f"solver_error: {err}"
            return False
        n_iter = int(stats.get("iter_count", 0))
        tally.iterations += n_iter
        kind = "ipopt_iteration" if solver is self._robust else "jump_iteration"
        watch.charge(kind, n_iter)
        tally.status = str(stats.get("return_status", "unknown"))
        w = np.asarray(res["x"]).ravel()
        viol = self._violation_of_result(res)
        last = {
            "x0": w,
            "lam_x0": np.asarray(res["lam_x"]).ravel(),
            "lam_g0": np.asarray(res["lam_g"]).ravel(),
        }
        tol = 10.0 * self.params.tolerance
        if polish is not None and tol < viol <= POLISH_VIOLATION and watch.elapsed_s <= budget:
            viol_p, polished = self._polish_point(polish, p, w, watch, tally)
            if viol_p < viol:
                tally.status = str(polish.stats().get("return_status", "unknown"))
                viol, w = viol_p, polished
                last = {"x0": np.r_[polished, 0.0]}  # for the elastic SQP: σ = 0
        if tally.best is None or viol < tally.best[0]:
            tally.best = (viol, w, tally.status)
        if viol > tol:
            self._clear_solver_state(solver)
            return False
        self._last = last
        return True

    def _polish_point(
        self, polish: Any, p: np.ndarray, w: np.ndarray, watch: Any, tally: _Tally
    ) -> tuple[float, np.ndarray]:
        """The plain NLP's SQP from a point the elastic SQP left just short of feasible.

        The elastic SQP can stop there, where the slack's weight no longer pays for the
        objective (measured 1.8e-5 and 5.3e-5 on two past-box cases of 105); the plain
        NLP's SQP from there reaches feasibility (5 and 21 iterations). Charged as one
        more start, and like one begun only within the budget.

        Returns:
            (violation, point) of the polished point (∞ when the polish failed).
        """
        watch.charge("jump_start")
        w0 = np.clip(w[: self._n], self.nlp.lbx, self.nlp.ubx)
        try:
            res = polish(
                p=p, x0=w0, lbx=self.nlp.lbx, ubx=self.nlp.ubx, lbg=self._lbg, ubg=self._ubg
            )
            n_iter = int(polish.stats().get("iter_count", 0))
        except RuntimeError:  # as for a start: a backend failure is not fatal
            res, n_iter = {"x": np.full(self._n, np.nan)}, 0
        tally.iterations += n_iter
        watch.charge("jump_iteration", n_iter)
        polished = np.asarray(res["x"]).ravel()
        viol_p = self._violation(polished, p) if np.all(np.isfinite(polished)) else math.inf
        return viol_p, polished
