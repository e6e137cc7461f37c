"""Checks of an ensemble design's chance constraint on fresh realisations (issue #26).

- the delivered share with its one-sided 99 % Clopper-Pearson lower bound, and whether the count of
  self-powered fresh realisations reaches the 1 % quantile of Bin(n, Q) (Q not rejected at 1 %);
- the member of K_o's family (K_o's weights, rho4 alone varied) with the same share on the same fresh
  realisations, tuned on them (1-D root search on ln rho4 of the c-th smallest W): the ride a design
  of the paper's family would need to deliver that share, an in-sample reference;
- per-realisation W (J) and ride y_ca (mm/s^2) of every design on the training and fresh sets.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize
import scipy.stats

from ..design._chance import binomial_quantile, clopper_pearson_lower, min_realisations, normal_tail_check
from ..design._problem import parse_energy_constraint

#: confidence of the one-sided Clopper-Pearson bound and of the share check on fresh realisations
CHECK_CONFIDENCE = 0.99


def share_check(self_powered: int, n: int, q: float | None) -> dict:
    """The share's one-sided 99 % Clopper-Pearson lower bound and, for a target share q, the least count
    that does not reject q at 1 % (the 1 % quantile of Bin(n, q)) and whether the count reaches it."""
    out = {"clopper_pearson_lower_99": clopper_pearson_lower(self_powered, n, CHECK_CONFIDENCE)}
    if q is not None:
        need = binomial_quantile(1.0 - CHECK_CONFIDENCE, n, q)
        out.update({"target_share": q, "count_needed_at_1pct": need, "meets_target": bool(self_powered >= need)})
    return out


def _kth_smallest_W(problem, x, k: int, tol_J: float) -> tuple:
    """(k-th smallest W - tol_J, mean y_ca in mm/s^2, sorted W, the constraints c) of design x: one evaluation."""
    m, (_, c) = problem.compiled_evaluation(x)
    W = np.sort(np.asarray(m["W"]))
    return float(W[k - 1] - tol_J), float(np.mean(np.asarray(m["yca"])) * 1e3), W, np.asarray(c)


def spending_bracket(f, d0: float, lo_b: float, hi_b: float) -> tuple | None:
    """(lo, hi) in ln rho4 with f(lo) > 0 >= f(hi) (f: a count-th smallest W; a larger rho4 spends less), grown
    from d0 +- 0.5 by steps of 1 within the bounds [lo_b, hi_b]; None where the bounds do not bracket a root."""
    lo, hi = max(lo_b, d0 - 0.5), min(hi_b, d0 + 0.5)
    while f(lo) <= 0 and lo > lo_b:
        lo = max(lo_b, lo - 1.0)
    while f(hi) > 0 and hi < hi_b:
        hi = min(hi_b, hi + 1.0)
    return None if f(lo) <= 0 or f(hi) > 0 else (lo, hi)


def family_member_at_count(problem, count: int, tol_J: float) -> dict | None:
    """K_o's family member (rho4 alone varied from K_o) self-powered on exactly ``count`` of the
    problem's tracks at the least rho4 that reaches it: the root in ln rho4 of the count-th smallest
    W - tol_J (brentq over the rho4 bounds). None without rho4 in the space or with count 0. The member is
    tuned to the energy count only: ``meets_other_constraints`` says whether it also meets the problem's other
    constraints (strokes, curving, stability) on those tracks, ``other_constraints_max_violation`` by how much
    it misses them (normalised, 0 when met)."""
    space = problem.space
    if "rho4" not in space.names or count < 1:
        return None
    i = space.names.index("rho4")
    x0 = np.asarray(space.x0(), dtype=float)
    lo_b, hi_b = (float(b[i]) for b in space.log_bounds())

    def at(d):
        x = x0.copy()
        x[i] = d
        return x

    seen = {}

    def f(d):
        if d not in seen:
            seen[d] = _kth_smallest_W(problem, at(d), count, tol_J)[0]
        return seen[d]

    bracket = spending_bracket(f, x0[i], lo_b, hi_b)
    if bracket is None:
        return None
    d = scipy.optimize.brentq(f, *bracket, xtol=1e-10, rtol=1e-12)
    _, ride, W, c = _kth_smallest_W(problem, at(d), count, tol_J)
    for _ in range(20):  # brentq's end may sit a hair on the spending side
        if int(np.sum(W <= tol_J)) >= count:
            break
        d += 1e-9
        _, ride, W, c = _kth_smallest_W(problem, at(d), count, tol_J)
    others = [float(v) for n, v in zip(problem.constraint_names(), c) if not n.startswith("W[")]
    worst = max(others) if others else 0.0
    return {"rho4": float(np.exp(d)), "self_powered": int(np.sum(W <= tol_J)), "realisations": int(W.size),
            "mean_yca_mm_s2": ride, "meets_other_constraints": bool(worst <= 1e-6),
            "other_constraints_max_violation": max(worst, 0.0)}


def per_realisation(m: dict, seeds) -> dict:
    """Seeds (None: the measured file of the class), W (J, smoothed as in the constraint), exact W (J), y_ca (mm/s^2) and W / (E+ + |E-|) on every
    track, from a batched problem's measures ``m``."""
    return {"seed": [None if s is None else int(s) for s in seeds], "W_J": np.asarray(m["W"]).tolist(),
            "W_exact_J": np.asarray(m["W_exact"]).tolist(), "yca_mm_s2": (np.asarray(m["yca"]) * 1e3).tolist(),
            "W_ratio": np.asarray(m["W_norm"]).tolist()}


def chance_block(problem, w, w_paper) -> dict:
    """The chance constraint's method, Q, beta, realisations, actual training violations and, per method,
    the normal tolerance factor with its assumption's checks (Shapiro-Wilk p, the violations' binomial p)
    or the allowed violations; and the Spearman rank correlation of the training realisations' w = W /
    (E+ + |E-|) between K_o (``w_paper``) and the design (``w``) (near 1: the draws keep their order)."""
    kind, q, beta = parse_energy_constraint(problem.energy_constraint)
    if kind == "all":
        return {"method": "scenario: W <= 0 on every training realisation", "realisations": len(problem.tracks)}
    k = problem.required_tracks  # the measured file, constrained on its own (W <= 0), outside the quantile
    w, w0 = np.asarray(w)[k:], np.asarray(w_paper)[k:]
    out = {"Q": q, "realisations": len(problem.tracks) - k, "training_violations": int(np.sum(w > 0)),
           "rank_correlation_with_K_o": float(scipy.stats.spearmanr(w, w0).statistic)}
    if kind == "gaussian":
        return {"method": "gaussian: mean + z_Q sd of W/(E+ + |E-|) <= 0 (no guarantee)", **out}
    if kind == "normal":
        tail = normal_tail_check(w, q, beta)
        return {"method": "normal tolerance bound: mean + k sd of W/(E+ + |E-|) <= 0 over the training "
                          "realisations, k the one-sided normal tolerance factor for (N, Q, 1 - beta)",
                "beta": beta, "confidence": 1.0 - beta, "tolerance_factor": problem.tolerance_factor,
                "shapiro_wilk_p": tail["shapiro_wilk_p"], "violations_binomial_p": tail["violations_p"],
                "assumption_holds": bool(tail["violations_p"] >= beta), **out}
    return {"method": "order statistic: W/(E+ + |E-|) <= 0 on all but r training realisations, "
                      "r the largest with P(Bin(N, 1 - Q) <= r) <= beta (sampling-and-discarding bound, "
                      "support rank 1)",
            "beta": beta, "confidence": 1.0 - beta, "allowed_violations": problem.allowed_violations,
            "min_realisations": min_realisations(q, beta), **out}


def per_realisation_rows(res: dict) -> list:
    """CSV rows (set, design, seed, W_J, W_exact_J, yca_mm_s2) of the per-realisation block."""
    rows = []
    for which, designs in res["per_realisation"].items():
        for design, d in designs.items():
            rows += [[which, design, "file" if s is None else s, W, We, y] for s, W, We, y in
                     zip(d["seed"], d["W_J"], d["W_exact_J"], d["yca_mm_s2"])]
    return rows
