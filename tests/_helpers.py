"""Helpers shared by the tests (import as ``from tests._helpers import ...``)."""

import jax.numpy as jnp
import numpy as np


def central_difference(f, x, k, rel_step=1e-4):
    """d f / d x_k by a central difference with a relative step (f: array -> scalar)."""
    x = np.asarray(x, dtype=float)
    h = rel_step * abs(x[k])
    xp, xm = x.copy(), x.copy()
    xp[k] += h
    xm[k] -= h
    return float((f(jnp.asarray(xp)) - f(jnp.asarray(xm))) / (2 * h))


#: relative steps of the FD step studies used where the function has sample kinks
KINK_STEPS = (1e-3, 1e-4, 1e-5, 1e-6)


def fd_step_study(g, x0, steps=KINK_STEPS, scalar=True):
    """Central differences of the scalar function g at x0 for each relative step: [(h_rel, fd)]
    (``scalar=False``: g returns an array, fd is the array of its central differences).

    The energies integrate max(p, 0) of sampled powers, so they are smooth only between the
    parameter values at which a sample of p crosses zero. A central difference whose interval
    straddles such a kink is off by a step-independent amount (its error stays flat as h
    shrinks), one inside a smooth piece converges like h^2 until round-off; the exact gradient
    is that of the smooth piece at x0, so one step of the study must agree with it.
    """
    out = []
    for hr in steps:
        h = hr * abs(x0)
        fd = (g(x0 + h) - g(x0 - h)) / (2 * h)
        out.append((hr, float(fd) if scalar else np.asarray(fd)))
    return out


def best_fd_error(an, study, floor=0.0):
    """Smallest relative error of the study against the exact gradient ``an`` (with an absolute floor)."""
    return min(abs(an - fd) / (abs(fd) + floor) for _, fd in study)


def problem_step_study(prob, x0, steps, entries=None) -> np.ndarray:
    """Central differences of every row of ``prob.vector`` at ``x0`` along each design entry, for each step
    (added to the entry: in the log design entries a relative change of the raw value): an array
    (steps, entries, rows). Each point is one call of the problem's own compiled program
    (``compiled_vector``, what the solvers call), all rows from that one call.

    (A values-only program of ``prob.vector`` per point, or over all points in one ``lax.map`` or ``vmap``,
    deadlocked XLA's CPU runtime on the robust journey problem - all threads idle in the executable, in an xdist
    worker and in a plain process - so the study stays on the production programs.)"""
    x0 = np.asarray(x0, dtype=float)
    entries = list(range(x0.size)) if entries is None else list(entries)
    points = []
    for h in steps:
        for k in entries:
            for sign in (1.0, -1.0):
                x = x0.copy()
                x[k] += sign * h
                points.append(x)
    V = np.stack([np.asarray(prob.compiled_vector(x)) for x in points])
    V = V.reshape(len(steps), len(entries), 2, -1)
    return (V[:, :, 0] - V[:, :, 1]) / (2.0 * np.asarray(steps, dtype=float)[:, None, None])


def assert_rows_match_steps(J, fds, names, rows=(0, 1), rel=1e-6):
    """Each entry k of each row's Jacobian ``J[row, k]`` is finite and its best central difference of ``fds``
    (:func:`problem_step_study`) agrees to ``rel`` relative or to ``rel`` of the row's largest derivative."""
    J = np.asarray(J)
    for row in rows:
        scale = np.max(np.abs(J[row]))
        for k, name in enumerate(names):
            err = np.min(np.abs(J[row, k] - fds[:, k, row]))
            assert err <= rel * max(abs(J[row, k]), scale) and np.isfinite(J[row, k]), (row, name, J[row, k],
                                                                                          fds[:, k, row])


def cli_run(capsys, *args):
    """(exit status, stdout, stderr) of ``railsusp ARGS`` run in this process."""
    from railsusp_jax.cli import main

    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def cli_json(capsys, *args) -> dict:
    """The JSON of ``railsusp ARGS --json`` (asserting exit status 0)."""
    import json

    rc, out, err = cli_run(capsys, *args, "--json")
    assert rc == 0, err
    return json.loads(out)


def write_track200(folder):
    """section1's first 200 m as a CSV in ``folder`` (the track of tests/cli/test_bad_inputs.py: the same
    compiled programs)."""
    import railsusp_jax as rs
    from railsusp_jax.track import write_track

    f = folder / "s200.csv"
    write_track(f, rs.bundled_track("section1").crop(0.0, 200.0))
    return f
