"""Energy flows of a run: eq (14) (ideal actuator), eq (17) and the electrical energy v_a i_a.

Eq (14) per actuator, with p_i = U_i zdot_i the mechanical power delivered to the
vehicle: P_i = (1 + eta) p_i^+ - (1 - mu)(1 - eta) p_i^-. With the mechanical works
A+ = int sum_i p_i^+ dt and A- = int sum_i p_i^- dt (J, >= 0),

    E+ = (1 + eta) A+,  E- = -(1 - mu)(1 - eta) A-,  W = E+ + E-      (:func:`eq14_from_works`)

so the (eta, mu) plane needs no new simulation. The electrical energy of the
electromechanical loop follows from the electrical works P+-, the integrals of the
positive and negative parts of v_a i_a: E+ = P+, E- = -(1 - mu) P-
(:func:`electrical_from_works`). Those two functions are the only places either
energy is formed; everything else computes works.

The loss coefficients must lie in [0, 1]: a concrete eta or mu outside is a ``ValueError`` naming it,
a traced one gives NaN energies (:func:`railsusp_jax.model._power.loss_coefficient`).

Time integrals use the trapezoidal rule on the simulation samples. Derivatives:
max(p, 0) is differentiated exactly except at p_k = 0 exactly (a measure-zero set of
designs); ``smooth_width`` (W) replaces it by a softplus whose bias per sample is at
most w ln 2 in power. On section1 with K_o the bias of W is 0.0004 J at w = 1e-3 W,
0.008 J at 1e-2 W (recommended), 0.32 J at 0.1 W and 14 J at 1 W (tests).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..model import electrical_power_parts, eq14_power_parts, soft_pos
from ..model._power import loss_coefficient
from ..model._params import value_repr
from ..simulate import Simulation


class EnergyFlows(eqx.Module):
    """E_plus (J, drawn from the store), E_minus (J, <= 0, returned to it), W = E_plus + E_minus."""

    E_plus: jnp.ndarray
    E_minus: jnp.ndarray
    W: jnp.ndarray

    def to_dict(self) -> dict[str, float]:
        return {"E_plus": float(self.E_plus), "E_minus": float(self.E_minus), "W": float(self.W)}

    def __repr__(self):
        return value_repr(self)


class Works(eqx.Module):
    """Integrals of the positive and negative parts of a power, summed over actuators (J, >= 0)."""

    plus: jnp.ndarray
    minus: jnp.ndarray

    def __repr__(self):
        return value_repr(self)


def trapezoid(y, dt, mask=None):
    """Trapezoidal integral of samples along axis 0 (over the valid samples of ``mask``)."""
    if mask is None:
        return dt * (jnp.sum(y, axis=0) - 0.5 * (y[0] + y[-1]))
    k = jnp.arange(y.shape[0])
    last = jnp.sum(mask) - 1
    w = mask.astype(y.dtype) - 0.5 * (k == 0) - 0.5 * (k == last)
    return dt * jnp.tensordot(w, y, axes=(0, 0))


def cumulative_trapezoid(y, dt):
    """Running trapezoidal integral of samples y (N+1,), starting at 0."""
    return jnp.concatenate([jnp.zeros(1), jnp.cumsum(0.5 * dt * (y[1:] + y[:-1]))])


def works_of_power(P, dt, smooth_width=None, mask=None) -> Works:
    """(int P^+, int P^-) of a sampled power P (N+1, n_actuators), summed over actuators."""
    return Works(plus=jnp.sum(trapezoid(soft_pos(P, smooth_width), dt, mask)),
                 minus=jnp.sum(trapezoid(soft_pos(-P, smooth_width), dt, mask)))


def eq14_from_works(A_plus, A_minus, eta, mu) -> EnergyFlows:
    """Eq (14) from the mechanical works (broadcasts over arrays of eta, mu, each in [0, 1])."""
    eta, mu = loss_coefficient("eta", eta), loss_coefficient("mu", mu)
    Ep = (1 + eta) * A_plus
    Em = -(1 - mu) * (1 - eta) * A_minus
    return EnergyFlows(E_plus=Ep, E_minus=Em, W=Ep + Em)


def electrical_from_works(P_plus, P_minus, mu) -> EnergyFlows:
    """Electrical energy from the electrical works: regeneration scaled by (1 - mu), mu in [0, 1]."""
    mu = loss_coefficient("mu", mu)
    Ep, Em = P_plus, -(1 - mu) * P_minus
    return EnergyFlows(E_plus=Ep, E_minus=Em, W=Ep + Em)


def actuator_signals(sim: Simulation):
    """(U, zdot), shape (N+1, 2): actuator forces on the vehicle and stroke velocities."""
    U = jnp.stack([sim["U1"], sim["U2"]], axis=1)
    zd = jnp.stack([sim["zdot1"], sim["zdot2"]], axis=1)
    return U, zd


def electrical_signals(sim: Simulation):
    """(v_a, i_a), shape (N+1, 2), of an electromechanical run."""
    return (jnp.stack([sim["v_a1"], sim["v_a2"]], axis=1), jnp.stack([sim["i_a1"], sim["i_a2"]], axis=1))


def mechanical_works(sim: Simulation, smooth_width=None) -> Works:
    """A+, A-: works of the mechanical power U_i zdot_i (J, >= 0)."""
    U, zd = actuator_signals(sim)
    return works_of_power(U * zd, sim.dt, smooth_width, sim.mask)


def electrical_works(sim: Simulation, smooth_width=None) -> Works:
    """P+, P-: works of the electrical power v_a i_a (J, >= 0)."""
    v, i = electrical_signals(sim)
    return works_of_power(v * i, sim.dt, smooth_width, sim.mask)


def energy(sim: Simulation, eta, mu, smooth_width=None) -> EnergyFlows:
    """Eq (14) energy of a run with actuator loss ``eta`` and storage loss ``mu``."""
    w = mechanical_works(sim, smooth_width)
    return eq14_from_works(w.plus, w.minus, eta, mu)


def electrical_energy(sim: Simulation, mu, smooth_width=None) -> EnergyFlows:
    """Electrical energy int v_a i_a dt of an electromechanical run, regeneration scaled by (1 - mu)."""
    w = electrical_works(sim, smooth_width)
    return electrical_from_works(w.plus, w.minus, mu)


def eq17_energy(sim: Simulation, c_eq, mu=0.0, smooth_width=None) -> EnergyFlows:
    """Eq (17): P ~ f^2 / c_eq + zdot f per actuator, regeneration scaled by (1 - mu)."""
    U, zd = actuator_signals(sim)
    w = works_of_power(U**2 / c_eq + zd * U, sim.dt, smooth_width, sim.mask)
    return electrical_from_works(w.plus, w.minus, mu)


def energy_history(sim: Simulation, eta, mu) -> jnp.ndarray:
    """Running eq (14) W(t) (J), shape (N+1,), trapezoidal, per-actuator parts (on a padded track
    the samples past its end are not part of the run: ``sim.valid(...)`` keeps the real ones)."""
    U, zd = actuator_signals(sim)
    pos, neg = eq14_power_parts(U * zd, loss_coefficient("eta", eta), loss_coefficient("mu", mu))
    return cumulative_trapezoid((pos + neg).sum(axis=1), sim.dt)


def electrical_energy_history(sim: Simulation, mu) -> jnp.ndarray:
    """Running electrical W_elec(t) (J), regeneration scaled by (1 - mu) (``sim.valid(...)`` as above)."""
    v, i = electrical_signals(sim)
    pos, neg = electrical_power_parts(v * i, loss_coefficient("mu", mu))
    return cumulative_trapezoid((pos + neg).sum(axis=1), sim.dt)


def energy_grid(works: Works, etas, mus) -> jnp.ndarray:
    """W on the eta x mu grid, shape (len(etas), len(mus)), from one run's works."""
    return eq14_from_works(works.plus, works.minus, jnp.asarray(etas)[:, None], jnp.asarray(mus)[None, :]).W


def eta_at_zero_W(A_plus, A_minus, mu):
    """eta with W = 0 in eq (14): (1 + eta) A+ = (1 - mu)(1 - eta) A-."""
    return ((1 - mu) * A_minus - A_plus) / (A_plus + (1 - mu) * A_minus)


def equivalent_eta(W_elec, A_plus, A_minus, mu=0.0):
    """eta that makes eq (14) equal W_elec: (1 + eta) A+ - (1 - mu)(1 - eta) A- = W_elec."""
    return (W_elec - A_plus + (1 - mu) * A_minus) / (A_plus + (1 - mu) * A_minus)


@jax.jit
def _eq17_value_and_grad(lc, sim, mu, smooth_width):
    return jax.value_and_grad(lambda l: eq17_energy(sim, jnp.exp(l), mu, smooth_width).W)(lc)
