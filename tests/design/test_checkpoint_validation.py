"""A checkpoint is validated on resume: x (length, type, finiteness, bounds), the history (types, finite
values, keys, iteration numbers, its last x) and the augmented Lagrangian's solver state; a bad one is a
ValueError naming checkpoint.json (its path) and what is wrong - never scipy's or numpy's message."""

import json
import math
import re

import pytest

import railsusp_jax as rs
from railsusp_jax.design import SLSQP, AugmentedLagrangian, CoDesignProblem, IdealActuator, OptimizationError, Store
from railsusp_jax.design import optimize


@pytest.fixture(scope="module")
def problem():
    """The problem of tests/cli/test_bad_inputs.py (its compiled programs are shared through the cache)."""
    t = rs.bundled_track("section1").crop(0.0, 200.0)
    return CoDesignProblem((t,), rs.VehicleParams(), "rho4", actuator=IdealActuator(eta=0.35), store=Store(mu=0.0))


@pytest.fixture(scope="module")
def slsqp_ck(problem, tmp_path_factory):
    path = tmp_path_factory.mktemp("slsqp") / "checkpoint.json"
    try:  # two iterations; an unconverged end may raise, the checkpoint is written either way
        optimize(problem, SLSQP(maxiter=2, strict=False), checkpoint=path)
    except OptimizationError:
        pass
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def auglag_ck(problem, slsqp_ck):
    """An augmented-Lagrangian checkpoint as the solver writes one (its four state arrays: iterate,
    multipliers of the constraints and the bounds, penalty, last violation), without compiling its step."""
    m = len(problem.constraint_names()) + 2 * problem.space.size
    sig = json.loads(json.dumps({**problem.signature(), "method": "auglag"}))
    return {**slsqp_ck, "signature": sig, "finished": False,
            "state": [list(slsqp_ck["x"]), [0.0] * m, 1000.0, 0.01]}


def _auglag(problem, ck):
    """The solver that resumes ``ck`` with no outer iteration left (straight to its end: nothing to compile)."""
    return AugmentedLagrangian(outer=len(ck["history"]), inner=3)


def _set(path):
    """ck -> ck with ``value`` at ``path`` (a tuple of keys/indices)."""
    def apply(ck, value):
        d = ck
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
        return ck
    return apply


def _drop(path):
    def apply(ck, _):
        d = ck
        for k in path[:-1]:
            d = d[k]
        del d[path[-1]]
        return ck
    return apply


# (name, change(ck, ck_copy_of_x), words the message must hold)
CORRUPTIONS = [
    ("x too short", lambda ck: _set(("x",))(ck, []), "x must be a list of 1 numbers"),
    ("x too long", lambda ck: _set(("x",))(ck, ck["x"] + [0.0]), "x must be a list of 1 numbers"),
    ("x NaN", lambda ck: _set(("x", 0))(ck, math.nan), "x must be finite"),
    ("x inf", lambda ck: _set(("x", 0))(ck, -math.inf), "x must be finite"),
    ("x a string", lambda ck: _set(("x",))(ck, "abc"), "x must be a list of 1 numbers"),
    ("x holds a string", lambda ck: _set(("x", 0))(ck, "-4.6"), "x must be a list of 1 numbers"),
    ("x holds a bool", lambda ck: _set(("x", 0))(ck, True), "x must be a list of 1 numbers"),
    ("x above its bounds", lambda ck: _set(("x", 0))(ck, ck["x"][0] + 30.0), "outside its bounds"),
    ("x below its bounds", lambda ck: _set(("x", 0))(ck, -200.0), "outside its bounds"),
    ("history not a list", lambda ck: _set(("history",))(ck, {"0": 1}), "history must be a non-empty list"),
    ("history empty", lambda ck: _set(("history",))(ck, []), "history must be a non-empty list"),
    ("history entry not a dict", lambda ck: _set(("history", 0))(ck, 3), "history[0] lacks"),
    ("history entry lacks objective", lambda ck: _drop(("history", 0, "objective"))(ck, None),
     "history[0] lacks ['objective']"),
    ("history objective a string", lambda ck: _set(("history", 0, "objective"))(ck, "28.4"),
     "history[0].objective must be a number"),
    ("history objective NaN", lambda ck: _set(("history", 0, "objective"))(ck, math.nan),
     "history[0].objective must be finite"),
    ("history violation negative", lambda ck: _set(("history", 0, "max_violation"))(ck, -1.0),
     "history[0].max_violation must be >= 0"),
    ("history iteration renumbered", lambda ck: _set(("history", 0, "iteration"))(ck, 5),
     "history[0] is iteration 5, expected 0"),
    ("history x wrong length", lambda ck: _set(("history", 0, "x"))(ck, [1.0, 2.0]),
     "history[0].x must be a list of 1 numbers"),
    ("history design wrong keys", lambda ck: _set(("history", 0, "design"))(ck, {"k_t": 1.0}),
     "history[0].design must hold"),
    ("history design a string", lambda ck: _set(("history", 0, "design", "rho4"))(ck, "4e-11"),
     "history[0].design.rho4 must be a number"),
    ("x is not the last iterate", lambda ck: _set(("x", 0))(ck, ck["x"][0] + 1e-3),
     "not the last history entry's x"),
    ("signature not a table", lambda ck: _set(("signature",))(ck, "SLSQP"), "different problem"),
]


def _write(tmp_path, ck):
    path = tmp_path / "checkpoint.json"
    path.write_text(json.dumps(ck))  # json writes NaN/Infinity tokens: a hostile file may hold them
    return path


@pytest.mark.parametrize("name,change,words", CORRUPTIONS, ids=[c[0] for c in CORRUPTIONS])
def test_a_corrupt_checkpoint_is_refused_naming_the_file(problem, slsqp_ck, tmp_path, name, change, words):
    path = _write(tmp_path, change(json.loads(json.dumps(slsqp_ck))))
    with pytest.raises(ValueError, match=re.escape(str(path)) + ".*" + re.escape(words)):
        optimize(problem, SLSQP(maxiter=2, strict=False), checkpoint=path, resume=True)


STATE_CORRUPTIONS = [
    ("no state", lambda ck: _drop(("state",))(ck, None)),
    ("state not a list", lambda ck: _set(("state",))(ck, "abc")),
    ("state too short", lambda ck: _set(("state",))(ck, ck["state"][:2])),
    ("multipliers NaN", lambda ck: _set(("state", 1, 0))(ck, math.nan)),
    ("penalty a string", lambda ck: _set(("state", 2))(ck, "1000")),
    ("x of the state ragged", lambda ck: _set(("state", 0))(ck, [[1.0], 2.0])),
    ("multipliers of another size", lambda ck: _set(("state", 1))(ck, ck["state"][1] + [0.0])),
]


@pytest.mark.parametrize("name,change", STATE_CORRUPTIONS, ids=[c[0] for c in STATE_CORRUPTIONS])
def test_a_corrupt_solver_state_is_refused_naming_the_file(problem, auglag_ck, tmp_path, name, change):
    path = _write(tmp_path, change(json.loads(json.dumps(auglag_ck))))
    with pytest.raises(ValueError, match=re.escape(str(path)) + ".*checkpoint state"):
        optimize(problem, _auglag(problem, auglag_ck), checkpoint=path, resume=True)


def test_valid_checkpoints_still_resume(problem, slsqp_ck, auglag_ck, tmp_path):
    """The checks accept what the solvers write: an SLSQP checkpoint resumes (its history kept), and so does
    an augmented-Lagrangian one, also with an iterate a little outside the bounds (its outer iterates meet
    them only approximately)."""
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    r = optimize(problem, SLSQP(strict=False), checkpoint=_write(a, slsqp_ck), resume=True)
    assert list(r.history[:len(slsqp_ck["history"])]) == slsqp_ck["history"]
    lo, hi = problem.space.log_bounds()
    ck = json.loads(json.dumps(auglag_ck))
    ck["x"][0] = ck["history"][-1]["x"][0] = float(hi[0] + 0.01 * (hi[0] - lo[0]))
    try:
        optimize(problem, _auglag(problem, ck), checkpoint=_write(b, ck), resume=True)
    except OptimizationError:
        pass  # its end may be infeasible: the resume itself was accepted
    assert len(json.loads((b / "checkpoint.json").read_text())["history"]) >= len(ck["history"])


def test_a_checkpoint_of_another_solver_is_refused(problem, slsqp_ck, tmp_path):
    path = _write(tmp_path, slsqp_ck)
    with pytest.raises(ValueError, match=re.escape(str(path)) + r".*different problem.*method"):
        optimize(problem, AugmentedLagrangian(outer=1, inner=3), checkpoint=path, resume=True)


@pytest.mark.parametrize("text", ["[" * 100_000, b"\xb6\x00binary", "", "null", "[1, 2]"],
                         ids=["deeply nested", "binary", "empty", "null", "a list"])
def test_an_unreadable_checkpoint_is_refused_naming_the_file(problem, tmp_path, text):
    path = tmp_path / "checkpoint.json"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(ValueError, match=re.escape(str(path))):
        optimize(problem, SLSQP(maxiter=2), checkpoint=path, resume=True)
