"""The one host evaluator every solver uses: compiled values and Jacobians with a memo per point,
the iteration record (history, checkpoint after every iteration, callbacks).

scipy asks for f, c and their gradients separately: while the solver asks for the Jacobian
at most points it evaluates (SLSQP), a new point gets value and Jacobian in one call; when
it evaluates trial points without gradients (line searches), new points get a value-only pass.
A trial point where the loop is unstable or a value is not finite gets a huge objective and
violation so the line search backs off (``Point.rejected``); it is never returned as an optimum.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from .._fileio import save_json


@dataclasses.dataclass
class Point:
    """A memo entry: [objective, c] (penalised where ``rejected``), its Jacobian (None until asked)."""

    value: np.ndarray
    jacobian: np.ndarray | None
    rejected: bool
    jacobian_asked: bool


class Evaluator:
    """Values and Jacobians of ``problem`` at host points, memoised (at most ``memo_size`` points)."""

    def __init__(self, problem, memo_size: int = 64):
        self.problem, self.memo_size = problem, memo_size
        self._memo: dict[bytes, Point] = {}
        self._order: list[bytes] = []
        self.evaluations = self.jacobians = self.rejected = 0
        names = problem.constraint_names()
        # c of the stability constraint at which the loop is unstable (max Re >= 0): its run is meaningless
        self._i_stab = 1 + names.index("stability") if "stability" in names else None
        self._c_unstable = 10.0 * problem.limits.stability_margin if self._i_stab is not None else np.inf

    def _bad(self, v, J=None) -> bool:
        finite = np.all(np.isfinite(v)) and (J is None or np.all(np.isfinite(J)))
        return bool(not finite or (self._i_stab is not None and v[self._i_stab] >= self._c_unstable))

    def _penalised(self, v):
        self.rejected += 1
        return np.concatenate([[1e6 * max(abs(v[0]), 1.0) if np.isfinite(v[0]) else 1e12], np.full(v.size - 1, 1e3)])

    def _jacobian_rate(self) -> float:
        recent = [self._memo[k].jacobian_asked for k in self._order[-8:] if k in self._memo]
        return 1.0 if not recent else sum(recent) / len(recent)

    def point(self, x, jacobian: bool = False) -> Point:
        """The memo entry at x, computing the value (and the Jacobian where asked or likely to be)."""
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        e = self._memo.get(key)
        if e is None:
            if len(self._memo) > self.memo_size:
                self._memo.clear()
            if jacobian or self._jacobian_rate() > 0.5 or self.problem.values_from_jacobian:
                v, J = (np.array(a) for a in self.problem.compiled_jacobian(x))
                self.jacobians += 1
            else:
                v, J = np.array(self.problem.compiled_vector(x)), None
            self.evaluations += 1
            self._order.append(key)
            bad = self._bad(v, J)
            e = self._memo[key] = Point(self._penalised(v) if bad else v,
                                        None if J is None else (np.zeros_like(J) if bad else J), bad, jacobian)
        elif jacobian and e.jacobian is None:
            if e.rejected:
                e.jacobian = np.zeros((e.value.size, x.size))
            else:
                e.jacobian = np.array(self.problem.compiled_jacobian(x)[1])
                self.jacobians += 1
        e.jacobian_asked = e.jacobian_asked or jacobian
        return e

    def value(self, x):
        return self.point(x).value

    def value_and_jacobian(self, x):
        e = self.point(x, True)
        return e.value, e.jacobian

    def checked(self, x):
        """(value, Jacobian) at x, refusing a rejected point (FloatingPointError naming the design)."""
        e = self.point(x, True)
        if e.rejected:
            raise FloatingPointError(f"unstable closed loop or non-finite objective/constraint at design "
                                     f"{self.problem.describe(x)}")
        return e.value, e.jacobian

    def counts(self, iterations: int, seconds: float) -> tuple:
        return iterations, self.evaluations, self.jacobians, seconds, self.rejected


def load_checkpoint(path, signature: dict) -> dict:
    """A checkpoint of this problem and solver (a ValueError naming the file otherwise)."""
    path = Path(path)
    try:
        ck = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise ValueError(f"{path}: cannot read checkpoint ({type(e).__name__}: {str(e)[:120]})") from None
    if not isinstance(ck, dict) or "history" not in ck or "x" not in ck:
        raise ValueError(f"{path}: not a railsusp checkpoint (missing 'x'/'history'); write to a fresh folder or "
                         "start over")
    theirs = ck.get("signature") if isinstance(ck.get("signature"), dict) else {}
    if theirs != signature:
        diff = sorted(k for k in signature if theirs.get(k) != signature[k])
        raise ValueError(f"{path}: checkpoint is of a different problem (differs in {diff}); write to a fresh "
                         "folder or do not resume")
    return ck


def _numbers(path, what: str, v, size=None) -> np.ndarray:
    """``v`` as finite floats (a list of ``size`` of them when ``size`` is given), or a ValueError naming it."""
    if size is None:
        items = [v]
    else:
        items = v if isinstance(v, list) and len(v) == size else None
    if items is None or not all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in items):
        want = "a number" if size is None else f"a list of {size} numbers"
        raise ValueError(f"{path}: checkpoint {what} must be {want}, got {json.dumps(v)[:80]}")
    a = np.asarray(items, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{path}: checkpoint {what} must be finite, got {json.dumps(v)[:80]}")
    return a


def check_checkpoint(path, ck: dict, problem, bound_slack: float = 1e-9) -> dict:
    """``ck`` if its x and history fit ``problem`` (right length, finite numbers, x inside the bounds widened
    by ``bound_slack`` times their width, history entries 0, 1, ... ending at x); a ValueError naming the file."""
    space = problem.space
    lo, hi = space.log_bounds()
    x = _numbers(path, "x", ck["x"], space.size)
    slack = bound_slack * (hi - lo) + 1e-9 * (1 + np.abs(lo) + np.abs(hi))
    out = (x < lo - slack) | (x > hi + slack)
    if np.any(out):
        i = int(np.flatnonzero(out)[0])
        raise ValueError(f"{path}: checkpoint x of {space.names[i]} is {np.exp(x[i]):.6g}, outside its bounds "
                         f"[{np.exp(lo[i]):.6g}, {np.exp(hi[i]):.6g}]")
    history = ck["history"]
    if not isinstance(history, list) or not history:
        raise ValueError(f"{path}: checkpoint history must be a non-empty list of iterations")
    keys = set(space.describe(x))
    for k, h in enumerate(history):
        where = f"history[{k}]"
        missing = sorted({"iteration", "objective", "max_violation", "x", "design"} - set(h)) if isinstance(h, dict) \
            else ["all"]
        if missing:
            raise ValueError(f"{path}: checkpoint {where} lacks {missing}")
        if h["iteration"] != k or isinstance(h["iteration"], bool):
            raise ValueError(f"{path}: checkpoint {where} is iteration {json.dumps(h['iteration'])[:20]}, expected {k}")
        _numbers(path, f"{where}.objective", h["objective"])
        if _numbers(path, f"{where}.max_violation", h["max_violation"])[0] < 0:
            raise ValueError(f"{path}: checkpoint {where}.max_violation must be >= 0")
        _numbers(path, f"{where}.x", h["x"], space.size)
        d = h["design"]
        if not isinstance(d, dict) or set(d) != keys:
            raise ValueError(f"{path}: checkpoint {where}.design must hold {sorted(keys)}")
        for name, value in d.items():
            _numbers(path, f"{where}.design.{name}", value)
    if history[-1]["x"] != ck["x"]:
        raise ValueError(f"{path}: checkpoint x is not the last history entry's x")
    return ck


def check_state(path, state, reference) -> tuple:
    """A solver state read from a checkpoint, as arrays shaped like ``reference`` (finite; a ValueError
    naming the file otherwise)."""
    if not isinstance(state, list) or len(state) != len(reference):
        raise ValueError(f"{path}: checkpoint state must be a list of {len(reference)} arrays (this solver's state), "
                         f"got {json.dumps(state)[:80]}")

    def numeric(v) -> bool:  # numbers or nested lists of them (numpy would also take "1.5" or True)
        return all(map(numeric, v)) if isinstance(v, list) else isinstance(v, (int, float)) and not isinstance(v, bool)

    out = []
    for k, (s, r) in enumerate(zip(state, reference)):
        try:
            a = np.asarray(s, dtype=float) if numeric(s) else None
        except ValueError:  # ragged
            a = None
        if a is None or a.shape != np.shape(r) or not np.all(np.isfinite(a)):
            raise ValueError(f"{path}: checkpoint state[{k}] must be finite numbers of shape {np.shape(r)}, "
                             f"got {json.dumps(s)[:80]}")
        out.append(a)
    return tuple(out)


class Recorder:
    """History of iterates, a checkpoint after every iteration, the callbacks: one per solve.

    The checkpoint says ``"finished": true`` only after :meth:`finish` (the solver's end was accepted)."""

    def __init__(self, problem, solver_name: str, callbacks=(), checkpoint=None, resume: bool = False,
                 bound_slack: float = 1e-9):
        self.problem, self.callbacks, self.checkpoint = problem, tuple(callbacks), checkpoint
        self.signature = {**problem.signature(), "method": solver_name}
        self.history: list[dict] = []
        self.resumed: dict | None = None
        self.state = None
        if resume:
            if checkpoint is None or not Path(checkpoint).exists():
                raise ValueError(f"resume: no checkpoint at {checkpoint}")
            self.resumed = check_checkpoint(checkpoint, load_checkpoint(checkpoint, self.signature), problem,
                                            bound_slack)
            self.history = list(self.resumed["history"])
            self.state = self.resumed.get("state")
        self.t0 = time.time()

    @property
    def seconds(self) -> float:
        return time.time() - self.t0

    def resumed_state(self, reference) -> tuple:
        """The solver state of the resumed checkpoint, checked against ``reference`` (a fresh state)."""
        return check_state(self.checkpoint, self.resumed.get("state"), reference)

    def record(self, x, objective, max_violation, state=None, **extra) -> dict:
        """Append an iterate (``extra``: solver facts), write the checkpoint (with the solver's ``state``
        where it can resume from one: kept for the later iterates), call the callbacks."""
        x = np.asarray(x, dtype=float)
        entry = {"iteration": len(self.history), "objective": float(objective),
                 "max_violation": float(max(0.0, max_violation)), "x": [float(t) for t in x],
                 "design": self.problem.describe(x), "seconds": self.seconds, **extra}
        self.history.append(entry)
        if state is not None:
            self.state = state
        self.save(False)
        for cb in self.callbacks:
            cb(entry)
        return entry

    def finish(self) -> None:
        """Mark the checkpoint finished (the solver's end was accepted)."""
        self.save(True)

    def save(self, final: bool) -> None:
        if self.checkpoint is not None and self.history:
            save_json(self.checkpoint, {"signature": self.signature, "x": list(self.history[-1]["x"]),
                                        "history": self.history, "finished": final,
                                        **({} if self.state is None else {"state": self.state})})
