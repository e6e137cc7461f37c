"""Time-domain simulation of track-driven vehicle systems: one interface, two engines.

Track input (conventions: docs/conventions.md): wheelset i sees y_r(s_lead - d_i) with
d = [0, 2a, 2l, 2l + 2a] (wheelset 1 leads), zero before the track's first sample.
The run goes from t = 0 until the leading wheelset reaches the track's end. The
simulation grid is the track's distance grid, s_k = s_0 + k ds, so t_k = k ds / V
and the number of steps does not depend on V (static shapes; V differentiable).

Engines
- :class:`FOHSimulator` (default for linear systems): exact discretisation with a
  first-order hold, x_{k+1} = Phi x_k + Gamma_0 w_k + Gamma_1 (w_{k+1} - w_k),
  computed by one matrix exponential of a block matrix. Exact for inputs that are
  linear between grid points, i.e. a linearly interpolated track whose delays
  d_i are multiples of ds (true for the bundled tracks; otherwise the sampled
  delayed inputs are interpolated linearly in time, an O(ds^2) approximation).
- :class:`DiffraxSimulator` (module ``_diffrax``, loaded on first use): adaptive Runge-Kutta (diffrax Tsit5) on the same
  piecewise-linear input (diffrax ``LinearInterpolation``), steps clipped to the
  input's breakpoints. The engine for nonlinear loops and the cross-check.

What a run refuses (``check=True``, the default; :func:`check_run`): a track no longer than the
vehicle's wheelset span max(d) = 2l + 2a (20.5 m for Table V: on a shorter track the last
wheelset never runs and the ride means nothing) - a ``ValueError`` naming the length and the
minimum -, and an unstable linear system (max Re lambda(A) >= 0; a saturated loop's linear
part) - an :class:`~railsusp_jax.UnstableSystemError` naming the speed and the largest real
part: the run would grow without bound (the passive vehicle's critical speed is
:func:`railsusp_jax.metrics.critical_speed`). Eager calls check on the host before running.
Traced calls (inside ``jit``/``grad``/``vmap``) cannot raise without a host callback, which
would keep the package's compiled programs from being exported: there the run's outputs and
final state are NaN where a check fails (the returned status; ``jnp.where``, so derivatives of
a valid run are unchanged). Callers that check the system themselves (the case programs, the
co-design problems' stability constraint) pass ``check=False``.
"""

from __future__ import annotations

import importlib

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._errors import UnstableSystemError
from ..model import LTISystem, VehicleParams
from ..model._params import is_traced
from ..track import Track


def wheelset_inputs(track: Track, system, substeps: int = 1):
    """Track input samples w (N+1, 4) in m on the simulation grid, and dt (s).

    ``system`` supplies the speed and the wheelset offsets (any system, or the
    VehicleParams it was built from). ``substeps`` refines the grid (ds / substeps); the
    track is linear between its samples, so the refined input is still exact for the
    FOH engine.
    """
    s = jnp.asarray(track.distance)
    y = jnp.asarray(track.lateral)
    ds = track.spacing / substeps
    n = (len(track.distance) - 1) * substeps
    s_lead = s[0] + ds * jnp.arange(n + 1)
    d = system.wheelset_offsets if isinstance(system, VehicleParams) else system.offsets
    w = jax.vmap(lambda di: _uniform_interp(s_lead - di, s[0], track.spacing, y), out_axes=1)(d)
    dt = ds / system.speed
    return w, dt


def _uniform_interp(q, s0, h, y):
    """``jnp.interp(q, s, y, left=0, right=y[-1])`` on the uniform grid s_k = s0 + k h, by index arithmetic
    (no search: ~10x cheaper than ``jnp.interp`` on a 10001-sample track)."""
    n = y.shape[0]
    u = (q - s0) / h
    i = jnp.clip(jnp.floor(u), 0, n - 2).astype(jnp.int32)
    f = u - i
    v = y[i] + f * (y[i + 1] - y[i])
    return jnp.where(u < 0, 0.0, jnp.where(u >= n - 1, y[-1], v))


def balance_scaling(A: jnp.ndarray, iters: int = 20) -> jnp.ndarray:
    """Diagonal d (powers of 2) such that diag(d)^-1 A diag(d) has balanced row/column norms.

    Osborne-type iteration, vectorised; the result carries no gradient (any
    similarity gives the same exact discretisation, so none is needed). The
    electromechanical loop has ||A dt||_1 ~ 1e7 unbalanced and ~6 balanced, which is
    what keeps the scaling-and-squaring matrix exponential accurate."""
    A = jax.lax.stop_gradient(jnp.abs(A - jnp.diag(jnp.diag(A))))

    def body(_, d):
        S = A * d[None, :] / d[:, None]
        c = jnp.sum(S, axis=0)
        r = jnp.sum(S, axis=1)
        ok = (c > 0) & (r > 0)
        f = jnp.where(ok, jnp.sqrt(jnp.where(ok, r, 1.0) / jnp.where(ok, c, 1.0)), 1.0)
        f = jnp.exp2(jnp.round(jnp.log2(f)))
        return d * f

    return jax.lax.fori_loop(0, iters, body, jnp.ones(A.shape[0]))


def foh_discretize(A: jnp.ndarray, E: jnp.ndarray, dt):
    """(Phi, Gamma_0, Gamma_1) of the exact first-order-hold discretisation.

    One matrix exponential of [[A dt, E dt, 0], [0, 0, I], [0, 0, 0]] after a
    diagonal balancing of A (see :func:`balance_scaling`)."""
    n, m = A.shape[0], E.shape[1]
    d = balance_scaling(A)
    Ab = A * d[None, :] / d[:, None]
    Eb = E / d[:, None]
    blk = jnp.zeros((n + 2 * m, n + 2 * m))
    blk = blk.at[:n, :n].set(Ab * dt).at[:n, n:n + m].set(Eb * dt).at[n:n + m, n + m:].set(jnp.eye(m))
    ex = jax.scipy.linalg.expm(blk, max_squarings=64)
    Phi = ex[:n, :n] * d[:, None] / d[None, :]
    return Phi, ex[:n, n:n + m] * d[:, None], ex[:n, n + m:] * d[:, None]


class Simulation(eqx.Module):
    """A run: sampled outputs ``y`` (N+1, n_out), final state, time step (s), speed (m/s).

    ``sim["yc_dd"]`` is one output column (``outputs`` names them, SI units); ``mask``
    marks the valid samples of a run over a zero-padded track (None: all count)."""

    y: jnp.ndarray
    x_final: jnp.ndarray
    dt: jnp.ndarray
    outputs: tuple[str, ...] = eqx.field(static=True)
    #: valid samples of a padded run (bool array) or None: every sample counts
    mask: jnp.ndarray | None = None
    speed: jnp.ndarray | None = None

    def __getitem__(self, name: str) -> jnp.ndarray:
        return self.y[:, self.outputs.index(name)]

    @property
    def t(self) -> jnp.ndarray:
        return self.dt * jnp.arange(self.y.shape[0])

    @property
    def n_valid(self) -> int:
        """Number of valid samples (host side)."""
        return int(self.y.shape[0]) if self.mask is None else int(jnp.sum(self.mask))

    def valid(self, x):
        """The valid samples of an array sampled like this run (host side)."""
        return x if self.mask is None else x[: self.n_valid]


#: steps per block of the blocked FOH recurrence (see :func:`foh_outputs`)
FOH_BLOCK = 16


def _powers(Phi, m):
    """[Phi^0, ..., Phi^m] (m + 1, n, n)."""
    def step(P, _):
        return Phi @ P, P
    last, ps = jax.lax.scan(step, jnp.eye(Phi.shape[0], dtype=Phi.dtype), None, length=m)
    return jnp.concatenate([ps, last[None]])


def _block_maps(P, Gd, G1, C, D, m):
    """Output map of one block of m steps: y_{jm+i} = O_i x_{jm} + sum_q T_{iq} w_{jm+q} (i, q < m).

    With H_r = C Phi^r: T_iq = [q <= i-1] H_{i-1-q} Gd + [1 <= q <= i] H_{i-q} G1 + [q = i] D."""
    H = jnp.einsum("pn,rnk->rpk", C, P[:m])  # (m, p, n)
    HGd, HG1 = H @ Gd, H @ G1  # (m, p, k)
    i, q = jnp.meshgrid(jnp.arange(m), jnp.arange(m), indexing="ij")
    td = jnp.where(((q <= i - 1))[..., None, None], HGd[jnp.clip(i - 1 - q, 0, m - 1)], 0.0)
    t1 = jnp.where(((q >= 1) & (q <= i))[..., None, None], HG1[jnp.clip(i - q, 0, m - 1)], 0.0)
    T = td + t1 + jnp.where((q == i)[..., None, None], D, 0.0)  # (m, m, p, k)
    p, k = C.shape[0], D.shape[1]
    return H.reshape(m * p, -1), T.transpose(0, 2, 1, 3).reshape(m * p, m * k)


def foh_outputs(Phi, G0, G1, C, D, w, x0, block: int = FOH_BLOCK):
    """Outputs Y (N+1, p) = C x_k + D w_k of x_{k+1} = Phi x_k + Gamma_0 w_k + Gamma_1 (w_{k+1} - w_k),
    and the final state x_N.

    Blocked ("lifted") recurrence: a scan over N/m block starts, x_{(j+1)m} = Phi^m x_{jm} +
    sum_q M_q w_{jm+q}, and every output of a block from its start state and its m inputs in one
    matrix product (the block's Markov parameters C Phi^r Gamma). Mathematically the same
    recurrence; the work is matrix-matrix products over all blocks at once and only N/m
    sequential steps (the step-by-step scan costs ~1 us of loop overhead per sample)."""
    N1, k = w.shape
    n, m = Phi.shape[0], block
    nb = -(-N1 // m)
    wp = jnp.concatenate([w, jnp.zeros((nb * m + 1 - N1, k), w.dtype)])  # pad: one sample past the last block
    Gd = G0 - G1
    P = _powers(Phi, m)
    # block start recurrence: coefficient of w_{jm+q}, q = 0..m (the next block's first sample too)
    qs = jnp.arange(m + 1)
    Md = jnp.where((qs <= m - 1)[:, None, None], P[jnp.clip(m - 1 - qs, 0, m)] @ Gd, 0.0)
    M1 = jnp.where((qs >= 1)[:, None, None], P[jnp.clip(m - qs, 0, m)] @ G1, 0.0)
    M = (Md + M1).transpose(1, 0, 2).reshape(n, (m + 1) * k)
    Wb = wp[: nb * m].reshape(nb, m * k)
    Wext = jnp.concatenate([Wb, wp[m::m][:nb]], axis=1)  # (nb, (m+1) k)
    drive = Wext @ M.T  # (nb, n)

    def step(x, g):
        xn = P[m] @ x + g
        return xn, x

    _, starts = jax.lax.scan(step, x0, drive)  # starts[j] = x_{jm}
    O, T = _block_maps(P, Gd, G1, C, D, m)
    Y = (starts @ O.T + Wb @ T.T).reshape(nb * m, -1)[:N1]
    # the final state x_N from its block start (state map: C = I, D = 0)
    jN, iN = (N1 - 1) // m, (N1 - 1) % m
    Ox, Tx = _block_maps(P, Gd, G1, jnp.eye(n, dtype=Phi.dtype), jnp.zeros((n, k), Phi.dtype), m)
    x_final = (Ox @ starts[jN] + Tx @ Wb[jN]).reshape(m, n)[iN]
    return Y, x_final


class FOHSimulator(eqx.Module):
    """Exact FOH discretisation, run as a blocked recurrence (:func:`foh_outputs`; linear
    time-invariant systems)."""

    block: int = eqx.field(static=True, default=FOH_BLOCK)

    def __call__(self, system: LTISystem, w: jnp.ndarray, dt, x0=None) -> Simulation:
        Phi, G0, G1 = foh_discretize(system.A, system.E, dt)
        x0 = jnp.zeros(system.A.shape[0]) if x0 is None else x0
        Y, xf = foh_outputs(Phi, G0, G1, system.C, system.D, w, x0, self.block)
        return Simulation(y=Y, x_final=xf, dt=jnp.asarray(dt), outputs=system.outputs)


def diffrax_simulator(**options):
    """A :class:`DiffraxSimulator` (``rtol``, ``atol``, ``fixed``, ...); diffrax is imported on first use,
    so commands that only run linear systems (FOH) do not load it."""
    return importlib.import_module("._diffrax", __package__).DiffraxSimulator(**options)


ENGINES = {"foh": FOHSimulator, "diffrax": diffrax_simulator}


def get_simulator(engine: str = "auto", nonlinear: bool = False):
    """'auto' picks FOH for linear closed loops and diffrax for nonlinear ones."""
    if engine == "auto":
        engine = "diffrax" if nonlinear else "foh"
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r}; expected one of {sorted(ENGINES)} or 'auto'")
    return ENGINES[engine]()


def valid_mask(track: Track, n: int, substeps: int = 1):
    """Mask of the samples that belong to the real track of a padded track (None if unpadded)."""
    if track.n_valid is None:
        return None
    return jnp.arange(n) < (track.n_valid - 1) * substeps + 1


def simulate(system, track: Track, *, engine: str = "auto", substeps: int = 1, simulator=None,
             x0=None, check: bool = True) -> Simulation:
    """Run ``system`` over ``track`` at the speed it was built for.

    ``engine``: "foh" (exact for linear systems), "diffrax" (adaptive Runge-Kutta; the
    only one for nonlinear loops) or "auto" (FOH for linear systems). The run starts from
    ``system.initial_state()`` unless ``x0`` is given. Compiled once per system type, track
    length and options (also when called outside jit; inside jit/grad/vmap it is inlined).
    ``check``: refuse a track no longer than the vehicle and an unstable system (module docstring:
    eager calls raise, traced calls return NaN outputs)."""
    if simulator is None:
        simulator = get_simulator(engine, nonlinear=not isinstance(system, LTISystem))
    elif engine != "auto":
        raise ValueError("give an engine name or a simulator, not both")
    if isinstance(simulator, FOHSimulator) and not isinstance(system, LTISystem):
        raise ValueError(f"the FOH engine needs a linear system; {type(system).__name__} is nonlinear (use diffrax)")
    if not isinstance(substeps, (int, np.integer)) or isinstance(substeps, bool) or substeps < 1:
        raise ValueError(f"substeps: an integer >= 1, got {substeps!r}")
    traced = check and not check_run(system, track)
    res = _run(system, track, simulator, x0, substeps)
    if not traced:
        return res
    ok = _traced_ok(system, track)
    return eqx.tree_at(lambda r: (r.y, r.x_final), res, (jnp.where(ok, res.y, jnp.nan),
                                                         jnp.where(ok, res.x_final, jnp.nan)))


def _linear_part(system):
    """The A matrix whose eigenvalues decide stability: a linear system's, a saturated loop's linear part's
    (None for other nonlinear systems: their runs are checked for finiteness by the caller)."""
    lin = system if isinstance(system, LTISystem) else getattr(system, "lin", None)
    return lin.A if isinstance(lin, LTISystem) else None


def _span(system):
    return jnp.max(jnp.asarray(system.offsets))


def track_length(track: Track):
    """Length of the real part of a (possibly padded) track, m (traced for a traced ``n_valid``)."""
    if track.n_valid is None:
        return (track.distance.shape[-1] - 1) * track.spacing
    return (track.n_valid - 1) * track.spacing


def check_run(system, track: Track) -> bool:
    """Refuse, on the host, a track no longer than the vehicle's wheelset span (ValueError) and an
    unstable linear system (UnstableSystemError); False where a value is traced (checked by
    :func:`simulate` as a returned status instead), True where every check passed."""
    offsets, A, n_valid = system.offsets, _linear_part(system), track.n_valid
    if is_traced(offsets) or is_traced(n_valid) or is_traced(A) or is_traced(track.distance):
        return False
    require_covers_vehicle(track, float(np.max(np.asarray(offsets))))
    if A is not None:
        re = float(np.max(np.linalg.eigvals(np.asarray(A)).real))
        if not re < 0:
            speed = float(np.ravel(np.asarray(system.speed))[0])
            raise UnstableSystemError(f"system: unstable at V = {speed:g} m/s (max Re lambda = {re:.4g} 1/s >= 0): "
                                      "its run grows without bound and its ride means nothing (lower the speed: the "
                                      "passive vehicle's critical speed is railsusp_jax.metrics.critical_speed)")
    return True


def require_covers_vehicle(track: Track, span: float) -> None:
    """Refuse a track no longer than the wheelset span ``span`` (m): the last wheelset would never run on it."""
    length = float(np.asarray(track_length(track)))
    if not length > span:
        raise ValueError(f"track: {track.name!r} is {length:.2f} m long, shorter than the vehicle: the minimum is its "
                         f"wheelset span {span:.2f} m (wheelset 4 runs {span:.2f} m behind wheelset 1: on a shorter "
                         "track it never runs and the ride means nothing); give a longer track")


@jax.custom_batching.sequential_vmap
def _abscissa(A):
    """max Re lambda(A) (no derivative: a status), looped under vmap (as in metrics._stability)."""
    return jnp.max(jnp.linalg.eigvals(jax.lax.stop_gradient(A)).real)


def _traced_ok(system, track: Track):
    """Whether a traced run passes the checks of :func:`check_run` (a traced boolean)."""
    ok = jax.lax.stop_gradient(track_length(track) > _span(system))
    A = _linear_part(system)
    return ok if A is None else ok & (_abscissa(jax.lax.stop_gradient(A)) < 0)


@eqx.filter_jit
def _run(system, track, simulator, x0, substeps):
    w, dt = wheelset_inputs(track, system, substeps)
    res = simulator(system, w, dt, x0=system.initial_state() if x0 is None else x0)
    res = eqx.tree_at(lambda r: r.speed, res, jnp.asarray(system.speed), is_leaf=lambda x: x is None)
    mask = valid_mask(track, w.shape[0], substeps)
    return res if mask is None else eqx.tree_at(lambda r: r.mask, res, mask, is_leaf=lambda x: x is None)
