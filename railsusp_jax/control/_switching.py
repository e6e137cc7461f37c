"""Energy-threshold gain switching, eq (18), with an energy-storage state (Section V-B, VI).

State: the plant states X (34 vehicle states, or 46 with the electromechanical
actuators), then
- W: storage level in J in Table III's convention, the running sum of consumed
  energy from W(0) = E_ini (negative = energy in store; W rising = store draining),
  dW/dt = P with P the actuators' power, regeneration scaled by (1 - mu):
  ideal actuator: eq (14), P_i = (1 + eta) p_i^+ - (1 - mu)(1 - eta) p_i^-, p_i = U_i zdot_i;
  electromechanical: P_i = (v_a i_a)^+ - (1 - mu)(v_a i_a)^-;
- h: the mode flag (0: K_o, 1: K_f), a smooth relay with hysteresis: it is set when
  the store drains past the threshold (W > E_th) and reset only once the store has
  recovered by the hysteresis band (W < E_th - band):
  dh/dt = [s((W - E_th)/w)(1 - h) - s((E_th - band - W)/w) h] / tau_h  (s: logistic);
- lambda_s: the blend of eq (18), u = -[(1 - lambda_s) K_o + lambda_s K_f] x (K_f: the frugal
  gain, the paper's "K_p"), which
  follows h at a bounded rate, a smoothed ramp taking ``ramp_time_s`` from 0 to 1 (or 1 to 0):
  dlambda/dt = tanh((h - lambda) / 0.05) / ramp_time.

Why a smooth blend and not diffrax events: eq (18) needs the ride and the final
storage to be differentiable for the optimiser. Events would make them piecewise
constant in E_th (the gradient would ignore the switch instants); the smooth relay
and ramp keep every output a smooth function of E_th, the ramp time, the gains and
the plant. The hysteresis band is what prevents chattering: between two switches
the storage must travel at least ``band`` J, so the switch rate is bounded by
max|P| / band (reported as switches per minute and bounded in the tests). The
positive parts p^+ use a softplus of width ``power_smooth_W`` (0.01 W: ~0.01 J bias
over section1, see :mod:`railsusp_jax.energy`).

Integration: diffrax Tsit5 with a PID controller whose steps are clipped to the
(sub)sample grid of the track input (``ClipStepSizeController(step_ts=...)``).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..model import NX, VEHICLE_OUTPUTS, ActuatorParams, VehicleParams, active_plant
from ..model._power import electrical_power_parts, eq14_power_parts
from ._electromechanical import NA, electromechanical_system
from ._lqr import K_FRUGAL_RHO, K_O_RHO, OutputWeights, lqr_design


class SwitchingSettings(eqx.Module):
    """Eq (18) settings (paper: E_ini = E_th = -50 J, mu = 15 %)."""

    E_ini: float = -50.0  #: initial storage level (J)
    E_th: float = -50.0  #: threshold (J)
    hysteresis_J: float = 1.0  #: band: back to K_o once W < E_th - band
    ramp_time_s: float = 0.5  #: lambda_s 0 -> 1 (or back) takes this long
    relay_time_s: float = 0.01  #: time constant of the mode flag
    relay_width_J: float = 0.05  #: width of the logistic threshold
    power_smooth_W: float = 0.01  #: softplus width of p^+ in the storage equation
    eta: float = 0.35  #: actuator loss (ideal actuator, eq 14)
    mu: float = 0.15  #: storage loss


class SwitchingSystem(eqx.Module):
    """Plant + eq (18) controller + storage: a nonlinear system for the diffrax engine."""

    A: jnp.ndarray  # plant with zero feedback
    Bu: jnp.ndarray  # plant input: force demand (ideal: the force itself)
    E: jnp.ndarray
    C: jnp.ndarray  # outputs with zero demand
    Du: jnp.ndarray  # output dependence on the demand
    D: jnp.ndarray
    K_o: jnp.ndarray
    K_frugal: jnp.ndarray  #: the paper's K_p of eq (18)
    settings: SwitchingSettings
    speed: jnp.ndarray
    offsets: jnp.ndarray
    base_outputs: tuple = eqx.field(static=True)
    electrical: bool = eqx.field(static=True, default=False)

    @property
    def outputs(self):
        return self.base_outputs + ("storage_J", "lambda_s", "mode_flag")

    @property
    def n_plant(self):
        return self.A.shape[0]

    @property
    def n_states(self):
        return self.n_plant + 3

    def initial_state(self):
        return jnp.zeros(self.n_states).at[self.n_plant].set(self.settings.E_ini)

    def demand(self, X, lam):
        K = (1.0 - lam) * self.K_o + lam * self.K_frugal
        return -K @ X[:NX]

    def power(self, X, u, w):
        s = self.settings
        y = self.C @ X + self.Du @ u + self.D @ w
        o = self.base_outputs
        if self.electrical:
            v = jnp.stack([y[o.index("v_a1")], y[o.index("v_a2")]])
            i = jnp.stack([y[o.index("i_a1")], y[o.index("i_a2")]])
            pos, neg = electrical_power_parts(v * i, s.mu, s.power_smooth_W)
            return jnp.sum(pos + neg)
        U = jnp.stack([y[o.index("U1")], y[o.index("U2")]])
        zd = jnp.stack([y[o.index("zdot1")], y[o.index("zdot2")]])
        pos, neg = eq14_power_parts(U * zd, s.eta, s.mu, s.power_smooth_W)
        return jnp.sum(pos + neg)

    def vector_field(self, t, Z, w):
        s = self.settings
        n = self.n_plant
        X, W, h, lam = Z[:n], Z[n], Z[n + 1], Z[n + 2]
        u = self.demand(X, lam)
        dX = self.A @ X + self.Bu @ u + self.E @ w
        dW = self.power(X, u, w)
        on = jax.nn.sigmoid((W - s.E_th) / s.relay_width_J)
        off = jax.nn.sigmoid((s.E_th - s.hysteresis_J - W) / s.relay_width_J)
        dh = (on * (1 - h) - off * h) / s.relay_time_s
        dlam = jnp.tanh((h - lam) / 0.05) / s.ramp_time_s
        return jnp.concatenate([dX, jnp.stack([dW, dh, dlam])])

    def output(self, Zs, Ws):
        n = self.n_plant

        def one(Z, w):
            X, lam = Z[:n], Z[n + 2]
            u = self.demand(X, lam)
            return jnp.concatenate([self.C @ X + self.Du @ u + self.D @ w, Z[n:n + 3]])

        return jax.vmap(one)(Zs, Ws)


def switching_system(p: VehicleParams, weights_o=None, weights_frugal=None,
                     settings: SwitchingSettings | None = None, actuator: ActuatorParams | None = None,
                     electromechanical: bool | None = None) -> SwitchingSystem:
    """Plant built once, K_o and the frugal gain designed on it, eq (18) closed around them.

    ``actuator``: None for the ideal actuator, ActuatorParams for the electromechanical one
    (``electromechanical=True`` with no actuator uses Table VI)."""
    settings = SwitchingSettings() if settings is None else settings
    if electromechanical and actuator is None:
        actuator = ActuatorParams()
    if electromechanical is False:
        actuator = None
    plant = active_plant(p)
    K_o = lqr_design(plant, OutputWeights.of(K_O_RHO if weights_o is None else weights_o)).K
    K_f = lqr_design(plant, OutputWeights.of(K_FRUGAL_RHO if weights_frugal is None else weights_frugal)).K
    if actuator is not None:
        act = actuator
        lin = electromechanical_system(plant, act, jnp.zeros((2, NX)))
        n = lin.A.shape[0]
        Bu = jnp.zeros((n, 2))
        Du = jnp.zeros((lin.C.shape[0], 2))
        o = lin.outputs
        for i in range(2):
            ia, s_idx = NX + NA * i, NX + NA * i + 5
            Bu = Bu.at[ia, i].set(act.pi_proportional_gain / act.winding_inductance).at[s_idx, i].set(1.0)
            Du = Du.at[o.index(f"f_demand{i + 1}"), i].set(1.0).at[o.index(f"v_a{i + 1}"), i].set(
                act.pi_proportional_gain)
        return SwitchingSystem(A=lin.A, Bu=Bu, E=lin.E, C=lin.C, Du=Du, D=lin.D, K_o=K_o, K_frugal=K_f,
                               settings=settings, speed=plant.speed, offsets=plant.offsets,
                               base_outputs=lin.outputs, electrical=True)
    A, B, F, Cx, Du_, Dw = plant
    nx = A.shape[0]
    C = jnp.concatenate([Cx, jnp.zeros((2, nx))])  # U1, U2 rows come from the demand
    Du = jnp.concatenate([Du_, jnp.eye(2)])
    D = jnp.concatenate([Dw, jnp.zeros((2, 4))])
    return SwitchingSystem(A=A, Bu=B, E=F, C=C, Du=Du, D=D, K_o=K_o, K_frugal=K_f, settings=settings,
                           speed=plant.speed, offsets=plant.offsets, base_outputs=VEHICLE_OUTPUTS, electrical=False)
