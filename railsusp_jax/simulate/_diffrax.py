"""The adaptive diffrax engine (Tsit5 on the piecewise-linear track input), kept in its own
module so that importing the simulate layer does not import diffrax."""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax.numpy as jnp

from ._engines import Simulation


class DiffraxSimulator(eqx.Module):
    """Adaptive diffrax integration; steps land on every input sample."""

    rtol: float = 1e-10
    atol: float = 1e-12
    solver: diffrax.AbstractSolver = diffrax.Tsit5()
    max_steps: int = 2_000_000
    #: fixed steps on the sample grid (StepTo) instead of adaptive: the discrete solution is then a
    #: smooth function of the parameters (used for finite-difference gradient checks)
    fixed: bool = eqx.field(static=True, default=False)

    def __call__(self, system, w: jnp.ndarray, dt, x0=None) -> Simulation:
        """``system`` is an LTISystem or any module with ``vector_field(t, x, w)``,
        ``output(X, W)``, ``n_states`` and ``outputs`` (e.g. saturated actuators)."""
        n = w.shape[0]
        ts = dt * jnp.arange(n)
        w_of_t = diffrax.LinearInterpolation(ts=ts, ys=w)

        def f(t, x, args):
            return system.vector_field(t, x, w_of_t.evaluate(t))

        x0 = jnp.zeros(system.n_states) if x0 is None else x0
        if self.fixed:
            ctrl, dt0 = diffrax.StepTo(ts=ts), None
        else:
            ctrl = diffrax.ClipStepSizeController(diffrax.PIDController(rtol=self.rtol, atol=self.atol), step_ts=ts)
            dt0 = dt
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(f), self.solver, t0=ts[0], t1=ts[-1], dt0=dt0, y0=x0,
            saveat=diffrax.SaveAt(ts=ts), stepsize_controller=ctrl, max_steps=self.max_steps,
            adjoint=diffrax.RecursiveCheckpointAdjoint(),
        )
        X = sol.ys
        Y = system.output(X, w)
        return Simulation(y=Y, x_final=X[-1], dt=jnp.asarray(dt), outputs=system.outputs)
