"""The loop's jump planner, old and new side by side: full solves and in-flight re-plans.

Times what the loop runs (``planner.pipeline.build_jump_planner``: ``ROBOT_JUMP``, the
nominal-landing objective, the solution's verification included) in one process, on the
same cases, with the thread's CPU time (other processes on the machine do not inflate
it), for two implementations:

- **old**: ``planner/{bezier,model,jump}.py`` as of a git revision (``--baseline``, by
  default the last commit before the vectorised verification), loaded from git into a
  temporary package ``baseline_planner``;
- **new**: the working tree's ``planner``.

Cases (seeded): goal-box starts (the bound's touchdown at 2.40-2.65 m/s with the loop's
touchdown bias, obstacles 0.76-0.86 m ahead, 27-40.5 cm), a full ``solve`` from a reset
planner; then, from each solved one, ``refine`` from an after-landing start (9 cm
farther, 0.1 rad nose-down, 0.1 m/s slower, the loop's 12-iteration cap, the bound's
landing target) warm-started from that solve. Each solution's clearance is re-verified
independently of both implementations' screening: the old ``clearance_at_times`` on a
dense 20 000-sample grid of the whole stride.

Columns: solved, median / p95 / max CPU ms per call, iterations (median, all starts),
starts (mean), the verification (``box_clearance`` on the solution, median ms: inside
the old call's time; the new planner runs it when the solution's clearance is first read,
which nothing in the loop does, so it is not in the new call's time), the smallest
re-verified clearance over the solved cases, the largest difference between the reported
and the re-verified clearance, and the p95 over the solved calls only (a failing call
searches until its budget).

Run: ``python bench/bench_jump.py [--n 40] [--seed 0] [--baseline REV]``;
``--solvers`` runs the older comparison of solver back-ends (SQP with DAQP or qpOASES,
IPOPT, RK4 dynamics) on the feasibility objective instead.
"""

from __future__ import annotations

import argparse
import importlib
import math
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
BASELINE_REV = "e5cd617"  # main before the vectorised verification (feet, Bernstein basis)
# The planner modules the jump is made of (an older revision has no kinematics: skipped).
MODULES = ("bezier", "kinematics", "model", "jump")


def load_baseline(rev: str = BASELINE_REV):
    """The ``planner.jump`` module as of git revision ``rev``, as ``baseline_planner.jump``.

    ``bezier``, ``kinematics``, ``model`` and ``jump`` (modules, or packages after a split)
    come from ``rev``, their imports of one another rewritten to the baseline package;
    ``params`` and ``clock`` are today's.
    """
    tmp = Path(tempfile.mkdtemp(prefix="baseline_planner_"))
    pkg = tmp / "baseline_planner"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")

    def show(path: str) -> str | None:
        out = subprocess.run(
            ["git", "show", f"{rev}:{path}"], cwd=ROOT, capture_output=True, text=True
        )
        return out.stdout if out.returncode == 0 else None

    def rewrite(src: str) -> str:
        for mod in MODULES:
            src = src.replace(f"from planner.{mod}", f"from baseline_planner.{mod}")
            src = src.replace(f"from planner import {mod}", f"from baseline_planner import {mod}")
        return src

    for name in MODULES:
        src = show(f"planner/{name}.py")
        if src is not None:
            (pkg / f"{name}.py").write_text(rewrite(src))
            continue
        # A revision after the split: planner/jump/ is a package (with its data).
        listing = subprocess.run(
            ["git", "ls-tree", "-r", "--name-only", rev, f"planner/{name}/"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()
        for path in listing:
            target = pkg / Path(path).relative_to("planner")
            target.parent.mkdir(parents=True, exist_ok=True)
            if path.endswith(".py"):
                target.write_text(rewrite(show(path) or ""))
            else:
                blob = subprocess.run(
                    ["git", "show", f"{rev}:{path}"], cwd=ROOT, capture_output=True, check=True
                ).stdout
                target.write_bytes(blob)
    sys.path.insert(0, str(tmp))
    return importlib.import_module("baseline_planner.jump")


def loop_planner(jump_module):
    """``build_jump_planner()`` with ``jump_module``'s ``JumpPlanner`` (built and warmed up)."""
    from planner.tuned import ROBOT_JUMP
    from sim.autonomy import AutonomyParams

    model = sys.modules[jump_module.__name__.rsplit(".", 1)[0] + ".model"]
    planner = jump_module.JumpPlanner(params=ROBOT_JUMP)
    if hasattr(planner, "use_warm_table"):  # as build_jump_planner does
        planner.use_warm_table(AutonomyParams().touchdown_bias)
    start = model.nominal_touchdown_state(2.4)
    planner.solve(start, model.Obstacle(0.8, 0.3))
    planner.refine(
        start, model.Obstacle(0.8, 0.3), max_iterations=AutonomyParams.refine_max_iterations
    )
    return planner, model


def goal_box_cases(n: int, seed: int) -> list[tuple[float, tuple[float, ...], float, float]]:
    """(speed, touchdown state as a 6-tuple, distance, height) of ``n`` goal-box starts."""
    from planner.model import nominal_touchdown_state
    from sim.autonomy import AutonomyParams

    rng = np.random.default_rng(seed)
    bias = AutonomyParams().touchdown_bias
    cases = []
    for _ in range(n):
        v = float(rng.uniform(2.40, 2.65))
        s = nominal_touchdown_state(v).as_array()
        s[[1, 2, 4, 5]] += bias
        cases.append((v, tuple(s), float(rng.uniform(0.76, 0.86)), float(rng.uniform(0.27, 0.405))))
    return cases


AFTER_LANDING = (0.09, -0.10, -0.10)  # (Δd m, Δθ rad, Δv m/s) of the refine starts


def run_cases(planner, model, cases, cap: int, verify):
    """Per case: (solve row, refine row or None); a row is a dict of the call's numbers."""
    rows = []
    for _, s, d, h in cases:
        state, obstacle = model.BodyState(*s), model.Obstacle(d, h)
        planner.reset()
        t0 = time.thread_time()
        sol = planner.solve(state, obstacle)
        solve_row = _row(sol, time.thread_time() - t0, state, obstacle, verify)
        ref_row = None
        if sol.success:
            dd, dth, dv = AFTER_LANDING
            moved = replace(state, pitch_rad=state.pitch_rad + dth, vx_mps=state.vx_mps + dv)
            far = replace(obstacle, distance_m=obstacle.distance_m + dd)
            t0 = time.thread_time()
            ref = planner.refine(
                moved,
                far,
                landing_target=(state.pitch_rad, state.pitch_rate_radps),
                max_iterations=cap,
                time_budget_s=0.2,
            )
            ref_row = _row(ref, time.thread_time() - t0, moved, far, verify)
        rows.append((solve_row, ref_row))
    return rows


def _row(sol, cpu_s, state, obstacle, verify) -> dict:
    row = {
        "ok": bool(sol.success),
        "cpu_ms": cpu_s * 1e3,
        "iterations": sol.iterations,
        "starts": sol.starts,
        "clearance": sol.clearance_m,
        "verified": math.nan,
        "verify_ms": math.nan,
    }
    if sol.success:
        row["verified"], row["verify_ms"] = verify(sol, state, obstacle)
    return row


def make_verifier(old_jump, jump_module):
    """Dense re-verification with the old code path, and the timing of the module's own."""

    def verify(sol, state, obstacle):
        traj = sol.trajectory
        near = state.x_m + obstacle.distance_m
        t = np.linspace(0.0, float(traj.duration_s), 20000)
        dense = old_jump.clearance_at_times(traj, t, near, obstacle)
        t0 = time.thread_time()
        jump_module.box_clearance(traj, near, obstacle)
        return float(min(dense.values())), (time.thread_time() - t0) * 1e3

    return verify


def table(title: str, by_impl: dict[str, list[dict | None]]) -> None:
    print(f"\n{title}")
    head = (
        f"{'impl':5s} {'solved':>7s} {'median':>7s} {'p95':>7s} {'max':>7s} {'iters':>6s} "
        f"{'starts':>6s} {'verify':>7s} {'min clr':>8s} {'|rep-ver|':>9s} {'p95 ok':>7s}"
    )
    print(
        head + "\n" + f"{'':5s} {'':>7s} {'ms':>7s} {'ms':>7s} {'ms':>7s} {'median':>6s} "
        f"{'mean':>6s} {'ms':>7s} {'cm':>8s} {'µm':>9s} {'ms':>7s}"
    )
    for impl, rows in by_impl.items():
        rows = [r for r in rows if r is not None]
        ok = [r for r in rows if r["ok"]]
        t = np.array([r["cpu_ms"] for r in rows])
        it = np.median([r["iterations"] for r in rows])
        st = np.mean([r["starts"] for r in rows])
        vm = np.median([r["verify_ms"] for r in ok]) if ok else math.nan
        clr = min((r["verified"] for r in ok), default=math.nan) * 100
        dev = max((abs(r["clearance"] - r["verified"]) for r in ok), default=math.nan) * 1e6
        p95_ok = np.percentile([r["cpu_ms"] for r in ok], 95) if ok else math.nan
        print(
            f"{impl:5s} {len(ok):3d}/{len(rows):<3d} {np.median(t):7.1f} "
            f"{np.percentile(t, 95):7.1f} {np.max(t):7.1f} {it:6.0f} {st:6.2f} {vm:7.2f} "
            f"{clr:8.2f} {dev:9.1f} {p95_ok:7.1f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--baseline", default=BASELINE_REV, help="git revision of 'old'")
    parser.add_argument("--solvers", action="store_true", help="the solver back-end comparison")
    parser.add_argument("--skip-rk4", action="store_true", help="with --solvers")
    args = parser.parse_args()
    if args.solvers:
        solver_comparison(args)
        return
    import planner.jump as new_jump
    from sim.autonomy import AutonomyParams

    old_jump = load_baseline(args.baseline)
    cap = AutonomyParams().refine_max_iterations
    impls = {}
    for name, module in (("old", old_jump), ("new", new_jump)):
        t0 = time.perf_counter()
        impls[name] = loop_planner(module)
        print(f"built and warmed up {name} in {time.perf_counter() - t0:.1f} s", flush=True)
    cases = goal_box_cases(args.n, args.seed)
    results: dict[str, list] = {name: [] for name in impls}
    modules = {"old": old_jump, "new": new_jump}
    for case in cases:  # interleaved, so that a busy moment of the machine hits both
        for name, (planner, model) in impls.items():
            verify = make_verifier(old_jump, modules[name])
            results[name] += run_cases(planner, model, [case], cap, verify)
    print(f"\n{len(cases)} goal-box cases (seed {args.seed}); old = planner at {args.baseline}")
    table("full solve (reset planner)", {k: [r[0] for r in v] for k, v in results.items()})
    table(
        "refine after a landing (9 cm farther, 0.1 rad nose-down, 0.1 m/s slower; 12-iteration "
        "starts)",
        {k: [r[1] for r in v] for k, v in results.items()},
    )
    same = sum(
        a[0]["ok"] == b[0]["ok"] and (a[1] or {}).get("ok") == (b[1] or {}).get("ok")
        for a, b in zip(results["old"], results["new"], strict=True)
    )
    print(f"\nsame outcomes (solve and refine) in {same} of {len(cases)} cases")


# --------------------------------------------------------------------------- solver back-ends


def solver_comparison(args) -> None:
    """SQP (DAQP, qpOASES) vs IPOPT, warm vs cold, closed form vs RK4, feasibility objective."""
    from planner.jump import JumpPlanner
    from planner.model import Obstacle, nominal_touchdown_state
    from planner.params import GaitParams, JumpParams, RobotParams

    rng = np.random.default_rng(args.seed)
    n = max(args.n, 1)
    cases = [
        (nominal_touchdown_state(round(float(v), 3)), Obstacle(float(d), float(h)))
        for v, h, d in zip(
            rng.uniform(1.8, 3.2, n),
            rng.uniform(0.25, 0.43, n),
            rng.uniform(0.5, 1.2, n),
            strict=True,
        )
    ]
    robot, gait = RobotParams(), GaitParams()
    configs = {
        "sqpmethod": JumpParams(solver="sqpmethod"),
        "sqp-qpoases": JumpParams(solver="sqpmethod", qp_solver="qpoases"),
        "ipopt": JumpParams(solver="ipopt"),
    }
    planners = {name: JumpPlanner(robot, gait, params) for name, params in configs.items()}
    if not args.skip_rk4:
        sys.path.insert(0, str(ROOT))
        from bench.rk4_jump import RK4JumpPlanner

        planners["rk4-sqpmethod"] = RK4JumpPlanner(robot, gait, JumpParams(solver="sqpmethod"))
    results = {}
    for name, planner in planners.items():
        for warm in (True, False):
            planner.reset()
            results[(name, warm)] = [
                (s.success, s.solve_time_s)
                for s in (planner.solve(st, ob, warm_start=warm) for st, ob in cases)
            ]
    closed = [v for k, v in results.items() if not k[0].startswith("rk4")]
    feasible = [any(r[i][0] for r in closed) for i in range(len(cases))]
    print(f"\n{len(cases)} random obstacles, {sum(feasible)} feasible\n")
    print(f"{'solver':16s} {'start':5s} {'solved':>8s} {'median ms':>10s} {'p95 ms':>8s}")
    for (name, warm), res in results.items():
        t = np.array([r[1] for r, f in zip(res, feasible, strict=True) if f]) * 1e3
        ok = sum(r[0] for r, f in zip(res, feasible, strict=True) if f)
        print(
            f"{name:16s} {'warm' if warm else 'cold':5s} {ok:4d}/{sum(feasible):<3d} "
            f"{np.median(t):10.2f} {np.percentile(t, 95):8.2f}"
        )


if __name__ == "__main__":
    main()
