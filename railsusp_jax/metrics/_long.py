"""Metrics of long runs in bounded memory: the FOH recurrence in chunks, state carried across.

A run over a 1000 km track has 4e6 samples (1.6e7 with the electromechanical actuator's 4
substeps); its outputs alone would need gigabytes. :func:`long_run_summary` runs the same
exact FOH recurrence (:func:`railsusp_jax.simulate.foh_outputs`) chunk by chunk inside one
``lax.scan`` (the track inputs of a chunk are interpolated from the track when the chunk
runs) and keeps only running sums: sums of squares and maxima of every output, trapezoidal
works of the power products, and the works at every chunk end (a coarse storage history).
The results equal those of the unchunked run to rounding (tests/metrics/test_long.py).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..model import LTISystem
from ..simulate import FOH_BLOCK, foh_discretize, foh_outputs
from ..simulate._engines import check_run
from ._actuator import ActuatorDuty
from ._energy import Works
from ._ride import Deflections, RideIndices

#: samples per chunk
LONG_CHUNK = 32768
#: runs with more samples than this go through :func:`long_run_summary` in the CLI's cases
LONG_SAMPLES = 2**20
POWER_PAIRS = (("U1", "zdot1"), ("U2", "zdot2"))
ELECTRICAL_PAIRS = (("v_a1", "i_a1"), ("v_a2", "i_a2"))


class LongRunSummary(eqx.Module):
    """Ride, deflections and works (and, with the electromechanical actuator, electrical works and duty)
    of a run computed in chunks; ``t_chunks`` (s), ``works_chunks`` (J) the cumulative mechanical
    (columns 0, 1: +, -) and electrical (2, 3) works at every chunk end; ``samples`` the sample count."""

    ride: RideIndices
    deflections: Deflections
    works: Works
    electrical: Works | None
    duty: ActuatorDuty | None
    t_chunks: jnp.ndarray
    works_chunks: jnp.ndarray
    samples: int = eqx.field(static=True)


def _inputs(track, offsets, k0, L, ds, s0):
    """Wheelset inputs of samples k0 .. k0 + L (as :func:`railsusp_jax.simulate.wheelset_inputs`)."""
    s = jnp.asarray(track.distance)
    y = jnp.asarray(track.lateral)
    s_lead = s0 + ds * (k0 + jnp.arange(L + 1))
    return jax.vmap(lambda di: jnp.interp(s_lead - di, s, y, left=0.0, right=y[-1]), out_axes=1)(offsets)


@eqx.filter_jit
def _stream(system: LTISystem, track, substeps: int, chunk: int, em: bool):
    names = system.outputs
    C, D = system.C, system.D
    extra = []
    if em:  # U - f_demand (force tracking error) as two more linear outputs
        for i in (1, 2):
            extra.append((names.index(f"U{i}"), names.index(f"f_demand{i}")))
        C = jnp.concatenate([C] + [(C[a] - C[b])[None] for a, b in extra])
        D = jnp.concatenate([D] + [(D[a] - D[b])[None] for a, b in extra])
    ds = track.spacing / substeps
    N1 = (len(track.distance) - 1) * substeps + 1
    dt = ds / system.speed
    Phi, G0, G1 = foh_discretize(system.A, system.E, dt)
    n_chunks = -(-(N1 - 1) // chunk)
    pairs = [(names.index(a), names.index(b)) for a, b in POWER_PAIRS]
    epairs = [(names.index(a), names.index(b)) for a, b in ELECTRICAL_PAIRS] if em else []
    p = C.shape[0]
    s0 = jnp.asarray(track.distance)[0]

    def works(Y, ok_pair, idx):
        # trapezoid of the sampled P^+ and P^- over each pair of neighbouring samples (as metrics.trapezoid)
        P = jnp.stack([Y[:, a] * Y[:, b] for a, b in idx], 1)
        pos = 0.5 * (jnp.maximum(P[:-1], 0) + jnp.maximum(P[1:], 0))
        neg = 0.5 * (jnp.maximum(-P[:-1], 0) + jnp.maximum(-P[1:], 0))
        return jnp.sum(ok_pair[:, None] * pos) * dt, jnp.sum(ok_pair[:, None] * neg) * dt

    def step(carry, c):
        x, ss, mx, wk = carry
        k0 = c * chunk
        w = _inputs(track, system.offsets, k0, chunk, ds, s0)
        Y, xf = foh_outputs(Phi, G0, G1, C, D, w, x, FOH_BLOCK)
        k = k0 + jnp.arange(chunk + 1)
        count = (k <= N1 - 1) & ((k > k0) | (c == 0))  # row 0 belongs to the previous chunk
        ok_pair = (k[1:] <= N1 - 1).astype(Y.dtype)
        ss = ss + jnp.sum(count[:, None] * Y**2, axis=0)
        mx = jnp.maximum(mx, jnp.max(jnp.where(count[:, None], jnp.abs(Y), 0.0), axis=0))
        ap, am = works(Y, ok_pair, pairs)
        pp, pm = works(Y, ok_pair, epairs) if em else (0.0, 0.0)
        wk = wk + jnp.stack([ap, am, pp, pm])
        return (xf, ss, mx, wk), wk

    carry0 = (system.initial_state(), jnp.zeros(p), jnp.zeros(p), jnp.zeros(4))
    (_, ss, mx, wk), wk_chunks = jax.lax.scan(step, carry0, jnp.arange(n_chunks))
    t_chunks = dt * jnp.minimum((jnp.arange(n_chunks) + 1) * chunk, N1 - 1)
    return ss, mx, wk, wk_chunks, t_chunks, N1


def long_run_summary(system: LTISystem, track, *, substeps: int = 1, chunk: int = LONG_CHUNK,
                     actuator=None) -> LongRunSummary:
    """Summary of ``simulate(system, track, substeps=substeps)`` without storing the run (any length).

    ``actuator``: the :class:`ActuatorParams` of an electromechanical loop (for its duty); None for
    the passive vehicle or the ideal actuator."""
    if not isinstance(system, LTISystem):
        raise ValueError(f"long runs need a linear system (FOH); {type(system).__name__} is nonlinear")
    check_run(system, track)  # what simulate refuses: a track shorter than the vehicle, an unstable system
    em = actuator is not None
    ss, mx, wk, wk_chunks, t_chunks, N1 = _stream(system, track, substeps, chunk, em)
    names = system.outputs
    ss, mx = np.asarray(ss), np.asarray(mx)
    col = {n: i for i, n in enumerate(names)}
    rms1 = lambda n: float(np.sqrt(ss[col[n]] / N1))  # noqa: E731
    rms2 = lambda a, b: float(np.sqrt((ss[col[a]] + ss[col[b]]) / (2 * N1)))  # noqa: E731
    peak = lambda *ns: float(max(mx[col[n]] for n in ns))  # noqa: E731
    yc, yc1, yc2 = rms1("yc_dd"), rms1("yc1_dd"), rms1("yc2_dd")
    r = RideIndices(yc=jnp.asarray(yc), yc1=jnp.asarray(yc1), yc2=jnp.asarray(yc2),
                    yca=jnp.asarray((yc + yc1 + yc2) / 3.0), psic=jnp.asarray(rms1("psic_dd")),
                    thetac=jnp.asarray(rms1("thetac_dd")))
    d = Deflections(secondary_max=jnp.asarray(peak("z1", "z2")),
                    primary_max=jnp.asarray(peak("primary1", "primary2", "primary3", "primary4")))
    wk = np.asarray(wk)
    elec, duty = None, None
    if em:
        kt = float(actuator.torque_constant)
        n_out = len(names)
        track_err = float(np.sqrt((ss[n_out] + ss[n_out + 1]) / (2 * N1)))
        elec = Works(plus=jnp.asarray(wk[2]), minus=jnp.asarray(wk[3]))
        a = jnp.asarray
        duty = ActuatorDuty(
            peak_motor_speed=a(peak("motor_speed1", "motor_speed2")), rms_motor_speed=a(rms2("motor_speed1", "motor_speed2")),
            peak_torque=a(kt * peak("i_a1", "i_a2")), rms_torque=a(kt * rms2("i_a1", "i_a2")),
            peak_current=a(peak("i_a1", "i_a2")), rms_current=a(rms2("i_a1", "i_a2")),
            peak_voltage=a(peak("v_a1", "v_a2")), rms_voltage=a(rms2("v_a1", "v_a2")),
            peak_force=a(peak("U1", "U2")), rms_force=a(rms2("U1", "U2")),
            peak_force_demand=a(peak("f_demand1", "f_demand2")), stroke_max=a(peak("z1", "z2")),
            peak_zdot=a(peak("zdot1", "zdot2")), tracking_error=a(track_err / rms2("f_demand1", "f_demand2")))
    return LongRunSummary(ride=r, deflections=d, works=Works(plus=jnp.asarray(wk[0]), minus=jnp.asarray(wk[1])),
                          electrical=elec, duty=duty, t_chunks=t_chunks, works_chunks=wk_chunks, samples=int(N1))
