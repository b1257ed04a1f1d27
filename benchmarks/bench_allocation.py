"""Brake allocation: closed-form OCB (``solve_ocb``) against ``scipy.optimize.linprog`` (HiGHS).

Both solve the same random instances: wheel speeds, and a requested torque difference that lies
outside the feasible set N for about a third of them (best effort). The LP is the textbook
epigraph form of eq. 10, given the request clamped to N (the best-effort reading documented in
``controllers.brakes``, ``feasible_range``):

    min a_l + a_r  s.t.  -a <= tau <= a,  tau_r - tau_l = clamp(diff, N),  tau in the boxes (eq. 11)

Timing: ``solve_ocb`` is timed over the whole instance list per repeat (Python loop included,
~0.03 us per iteration) and the median over repeats is taken; ``linprog`` is timed per call (only
the call: its constant matrices are built once) and the median over instances is taken. The LP
instances are run in chunks with a closed-form repeat between chunks, so both see the same noise.
Judged: closed form >= 500x faster than linprog, <= 3 us per call, largest cost difference
<= 1e-12 N m, and the closed form inside its boxes on the clamped line to 1e-12 N m.
"""

from __future__ import annotations

import math
import time

import numpy as np

from friwalk_mj.benchmarks import Result, bench_main, gc_paused, judged, median, report

N_INSTANCES = 10_000
N_QUICK = 1_000
B_MAX = 0.1  # [N m s/rad], models/friwalk.xml
COST_TOLERANCE = 1e-12  # [N m]: the target's "~1e-12" (10,000 fixed-seed instances give ~1e-16)


def instances(n: int, seed: int = 5) -> list[tuple[float, float, float]]:
    """(w_l, w_r, diff) triples: speeds in [-4, 8] rad/s (mixed signs ~1/3 of them), diff over
    N widened by a quarter of its span on each side (infeasible ~1/3)."""
    from friwalk_mj.controllers.allocation import feasible_range

    rng = np.random.default_rng(seed)
    w = rng.uniform(-4.0, 8.0, size=(n, 2))
    w[rng.random(n) < 0.02, 0] = 0.0  # a wheel at rest now and then (box {0})
    u = rng.uniform(-0.25, 1.25, size=n)
    out = []
    for (w_l, w_r), frac in zip(w.tolist(), u.tolist(), strict=True):
        lo, hi = feasible_range(w_l, w_r, B_MAX)
        out.append((w_l, w_r, lo + frac * (hi - lo)))
    return out


def _box(w: float) -> tuple[float, float]:
    t = -B_MAX * w
    return (min(0.0, t), max(0.0, t))


def run(quick: bool = False) -> list[Result]:
    from scipy.optimize import linprog

    from friwalk_mj.controllers.allocation import feasible_range, solve_ocb

    n = N_QUICK if quick else N_INSTANCES
    chunks = 10
    data = instances(n)
    print(f"[allocation] {n} random instances, b_max = {B_MAX}, gamma = 1")

    c = np.array([0.0, 0.0, 1.0, 1.0])
    a_ub = np.array(
        [
            [1.0, 0.0, -1.0, 0.0],
            [-1.0, 0.0, -1.0, 0.0],
            [0.0, 1.0, 0.0, -1.0],
            [0.0, -1.0, 0.0, -1.0],
        ]
    )
    b_ub = np.zeros(4)
    a_eq = np.array([[-1.0, 1.0, 0.0, 0.0]])

    def ocb_pass() -> float:
        solve = solve_ocb
        b = B_MAX
        start = time.perf_counter()
        for w_l, w_r, d in data:
            solve(w_l, w_r, d, b, 1.0)
        return (time.perf_counter() - start) / n

    def empty_pass() -> float:
        start = time.perf_counter()
        for _w_l, _w_r, _d in data:
            pass
        return (time.perf_counter() - start) / n

    # Correctness on every instance, and warm-up of both.
    solutions = [solve_ocb(w_l, w_r, d, B_MAX, 1.0) for w_l, w_r, d in data]
    for _ in range(3):
        ocb_pass()
    lp_times: list[float] = []
    ocb_times: list[float] = []
    empty_times: list[float] = []
    max_cost_diff = 0.0
    max_residual = 0.0
    infeasible = 0
    per_chunk = math.ceil(n / chunks)
    with gc_paused():
        for start in range(0, n, per_chunk):
            ocb_times.append(ocb_pass())
            empty_times.append(empty_pass())
            for (w_l, w_r, d), sol in zip(
                data[start : start + per_chunk], solutions[start : start + per_chunk], strict=True
            ):
                lo, hi = feasible_range(w_l, w_r, B_MAX)
                target = min(max(d, lo), hi)
                infeasible += not sol.feasible
                bounds = [_box(w_l), _box(w_r), (0.0, None), (0.0, None)]
                t0 = time.perf_counter()
                res = linprog(
                    c, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=[target], bounds=bounds, method="highs"
                )
                lp_times.append(time.perf_counter() - t0)
                if res.status != 0:
                    raise RuntimeError(f"linprog failed on {(w_l, w_r, d)}: {res.message}")
                cost = abs(sol.tau_left) + abs(sol.tau_right)
                max_cost_diff = max(max_cost_diff, abs(cost - res.fun))
                (l_lo, l_hi), (r_lo, r_hi) = _box(w_l), _box(w_r)
                residual = max(
                    abs(sol.tau_right - sol.tau_left - target),
                    l_lo - sol.tau_left,
                    sol.tau_left - l_hi,
                    r_lo - sol.tau_right,
                    sol.tau_right - r_hi,
                )
                max_residual = max(max_residual, residual)
        ocb_times.append(ocb_pass())
        empty_times.append(empty_pass())

    ocb_us = median(ocb_times) * 1e6
    loop_us = median(empty_times) * 1e6
    lp_us = median(lp_times) * 1e6
    ratio = lp_us / ocb_us
    print(
        f"[allocation] solve_ocb {ocb_us:.3f} us/call (median of {len(ocb_times)} passes over all "
        f"instances; empty loop {loop_us:.3f} us), linprog {lp_us:.0f} us/call (median of {n}, "
        f"p90 {np.percentile(lp_times, 90) * 1e6:.0f} us)"
    )
    print(
        f"[allocation] ratio {ratio:.0f}x; largest cost difference {max_cost_diff:.2e} N m; "
        f"largest constraint residual of the closed form {max_residual:.2e} N m; "
        f"{infeasible} of {n} best effort"
    )
    return [
        judged("allocation.ocb_time", ocb_us, "us", "<=", 3.0, "solve_ocb, per call"),
        report("allocation.linprog_time", lp_us, "us", "linprog HiGHS, per call"),
        judged("allocation.speedup", ratio, "x", ">=", 500.0, "linprog / solve_ocb"),
        judged(
            "allocation.max_cost_diff",
            max_cost_diff,
            "N m",
            "<=",
            COST_TOLERANCE,
            f"|cost_ocb - cost_lp| over {n}",
        ),
        judged(
            "allocation.max_residual",
            max_residual,
            "N m",
            "<=",
            1e-12,
            "closed form: box and tau_r - tau_l = clamp(diff, N)",
        ),
    ]


if __name__ == "__main__":
    raise SystemExit(bench_main(run))
