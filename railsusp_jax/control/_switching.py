"""Energy-threshold gain switching, eq (18), with an energy-storage state (Section V-B, VI).

State: the plant states X (34 vehicle states, or 46 with the electromechanical
actuators), then
- W: storage level in J in Table III's convention, the running sum of consumed
  energy from W(0) = E_ini (negative = energy in store; W rising = store draining),
  dW/dt = P with P the actuators' power, regeneration scaled by (1 - mu) (with ``E_full``, a full store
  sheds: the harvest P < 0 is blended out by a logistic, 1/2 two ``relay_width_J`` before E_full and
  1 - 1e-7 at it):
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

Guarded law (``guarded=True``, scenario A'): switching between two LQR gains cannot bound
the energy drawn (the frugal gain still draws at the force peaks), so as the store drains
towards a ceiling E_th + ``guard_margin_J`` the actuator is steered onto the set of operating
points that draw no net electrical energy. The level of the guard is a logistic of the
storage level, 1/2 at E_th + margin - width / 2 and ~0.98 at E_th + margin, so ride and
storage stay differentiable in the margin, E_th and the gains.

- Ideal actuator (eq 14): the set is f zdot <= 0; the demanded force is blended towards its
  smooth projection onto [min(0, -c zdot), max(0, -c zdot)] with c = 1e9 N s/m (the
  unbounded side of the half-line).
- Electromechanical actuator: what drains the store is the converter's power v_a i_a, so the
  set is taken where it is exact, at the converter: v_a is blended towards its projection onto
  [min(0, -r_arm i_a), max(0, -r_arm i_a)], between the short circuit (damping c_eq) and a load
  of r_arm (damping c_eq / 2), where v_a i_a <= 0; the PI integrators hold while the guard acts
  (conditional integration). Projecting the *force demand* onto the interval between 0 and
  -c_eq zdot instead (the set that f zdot + f^2 / c_eq <= 0 gives with k_e = k_t) makes the
  demand a velocity feedback of gain c_eq through the high-gain PI force loop and the screw
  spring: measured, the loop goes unstable (the store drains by 1e4-1e10 J).

The projections are smooth clamps (softplus widths ``guard_smooth_N``, ``guard_smooth_V``);
the residual above the margin (smoothing, the blend's finite slope) is measured in the tests
and the report.

Integration: diffrax Tsit5 with a PID controller whose steps are clipped to the
(sub)sample grid of the track input (``ClipStepSizeController(step_ts=...)``).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..model import NX, VEHICLE_OUTPUTS, ActuatorParams, VehicleParams, active_plant
from ..model._params import check_fields, guard_fields
from ..model._power import electrical_power_parts, eq14_power_parts, loss_coefficient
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
    guard_margin_J: float = 2.0  #: guarded law: full projection at W = E_th + margin
    guard_width_J: float = 1.0  #: the projection is blended in over about this band below it
    guard_smooth_N: float = 1.0  #: softplus width of the smooth force clamp (ideal actuator, N)
    guard_smooth_V: float = 0.05  #: softplus width of the smooth voltage clamp (electromechanical, V)
    #: storage level of a full store (J, Table III's convention: -E_max); at it the harvest is shed (a logistic,
    #: 1/2 two ``relay_width_J`` before it); None: the store has no top
    E_full: float | None = None

    def __post_init__(self):
        """Concrete values out of range are refused (ValueError naming the field), traced ones become NaN
        (as for VehicleParams); eta and mu are loss coefficients in [0, 1]."""
        guard_fields(self, SETTINGS_INFO)
        for name in ("eta", "mu"):
            object.__setattr__(self, name, loss_coefficient(name, getattr(self, name)))
        check_fields(self, SETTINGS_INFO, "SwitchingSettings")
        if self.E_full is not None:
            check_fields(self, {"E_full": ("E_full", "J", "any")}, "SwitchingSettings")


#: range rules of the SwitchingSettings fields besides eta and mu: name -> (symbol, unit, kind); the time
#: constants and widths divide
SETTINGS_INFO = {"E_ini": ("E_ini", "J", "any"), "E_th": ("E_th", "J", "any"), "hysteresis_J": ("band", "J", "nonneg"),
                 "ramp_time_s": ("ramp", "s", "positive"), "relay_time_s": ("tau_h", "s", "positive"),
                 "relay_width_J": ("w", "J", "positive"), "power_smooth_W": ("smooth", "W", "positive"),
                 "guard_margin_J": ("margin", "J", "nonneg"), "guard_width_J": ("width", "J", "positive"),
                 "guard_smooth_N": ("smooth", "N", "positive"), "guard_smooth_V": ("smooth", "V", "positive")}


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
    #: guarded law, ideal actuator: f in [min(0, -c zdot), max(0, -c zdot)] (1e9 N s/m: the half-line f zdot <= 0);
    #: electromechanical: v_a in [min(0, -c i_a), max(0, -c i_a)] with c = r_arm: between the short
    #: circuit (damping c_eq) and a load of r_arm (damping c_eq / 2), so v_a i_a <= 0
    c_guard: jnp.ndarray | float = 1e9
    inductance: jnp.ndarray | float = 1.0  #: l_arm (the voltage correction enters di_a/dt / l_arm)
    current_rows: tuple = eqx.field(static=True, default=())
    integrator_rows: tuple = eqx.field(static=True, default=())
    guarded: bool = eqx.field(static=True, default=False)

    @property
    def outputs(self):
        return self.base_outputs + ("storage_J", "lambda_s", "mode_flag") + (("guard_level",) if self.guarded else ())

    @property
    def n_plant(self):
        return self.A.shape[0]

    @property
    def n_states(self):
        return self.n_plant + 3

    def initial_state(self):
        return jnp.zeros(self.n_states).at[self.n_plant].set(self.settings.E_ini)

    def guard_level(self, W):
        """0 (off) .. 1 (full projection): 1/2 at E_th + margin - width / 2, ~0.98 at E_th + margin."""
        s = self.settings
        return jax.nn.sigmoid((W - (s.E_th + s.guard_margin_J - 0.5 * s.guard_width_J)) / (s.guard_width_J / 8.0))

    def _clamp(self, x, c, q, eps):
        """Smooth projection of x onto [min(0, -c q), max(0, -c q)] (softplus width eps)."""

        def sp(a):
            return eps * jax.nn.softplus(a / eps)

        lo, hi = -sp(c * q), sp(-c * q)
        return x - sp(x - hi) + sp(lo - x)

    def demand(self, X, lam, W=None, y0=None):
        """Eq (18) force demand; ideal actuator with the guard: blended towards f zdot <= 0
        (``y0`` = C X + D w, the outputs without the demand, gives zdot)."""
        K = (1.0 - lam) * self.K_o + lam * self.K_frugal
        u = -K @ X[:NX]
        if not self.guarded or self.electrical:
            return u
        o = self.base_outputs
        zd = jnp.stack([y0[o.index("zdot1")], y0[o.index("zdot2")]])
        return u + self.guard_level(W) * (self._clamp(u, self.c_guard, zd, self.settings.guard_smooth_N) - u)

    def _loop(self, X, W, lam, w):
        """(demand u, outputs y, converter-voltage correction dv, guard level g) at one instant. With the
        electromechanical guard the converter's voltage v_a is blended towards the set v_a i_a <= 0 (no
        electrical energy drawn from the store); y carries the corrected voltage."""
        y0 = self.C @ X + self.D @ w
        u = self.demand(X, lam, W, y0)
        y = y0 + self.Du @ u
        if not (self.guarded and self.electrical):
            return u, y, None, None
        o = self.base_outputs
        iv = jnp.asarray([o.index("v_a1"), o.index("v_a2")])
        v, i = y[iv], y[jnp.asarray([o.index("i_a1"), o.index("i_a2")])]
        g = self.guard_level(W)
        dv = g * (self._clamp(v, self.c_guard, i, self.settings.guard_smooth_V) - v)
        return u, y.at[iv].add(dv), dv, g

    def power(self, y):
        """Power drawn from the store (W) from the outputs ``y`` of :meth:`_loop`."""
        s = self.settings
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
        u, y, dv, g = self._loop(X, W, lam, w)
        dX = self.A @ X + self.Bu @ u + self.E @ w
        if dv is not None:
            # the corrected voltage drives the winding; the PI integrators hold while the guard acts
            dX = dX.at[jnp.asarray(self.current_rows)].add(dv / self.inductance)
            dX = dX.at[jnp.asarray(self.integrator_rows)].multiply(1.0 - g)
        dW = self.power(y)
        if s.E_full is not None:  # a full store sheds what is harvested
            wd = s.relay_width_J / 8.0
            shed = jax.nn.sigmoid((s.E_full + 16.0 * wd - W) / wd)  # 1/2 two relay widths before E_full, 1 - 1e-7 at it
            dW = dW + shed * s.power_smooth_W * jax.nn.softplus(-dW / s.power_smooth_W)
        on = jax.nn.sigmoid((W - s.E_th) / s.relay_width_J)
        off = jax.nn.sigmoid((s.E_th - s.hysteresis_J - W) / s.relay_width_J)
        dh = (on * (1 - h) - off * h) / s.relay_time_s
        dlam = jnp.tanh((h - lam) / 0.05) / s.ramp_time_s
        return jnp.concatenate([dX, jnp.stack([dW, dh, dlam])])

    def output(self, Zs, Ws):
        n = self.n_plant

        def one(Z, w):
            _, y, _, _ = self._loop(Z[:n], Z[n], Z[n + 2], w)
            extra = [self.guard_level(Z[n])[None]] if self.guarded else []
            return jnp.concatenate([y, Z[n:n + 3]] + extra)

        return jax.vmap(one)(Zs, Ws)


def switching_system(p: VehicleParams, weights_o=None, weights_frugal=None,
                     settings: SwitchingSettings | None = None, actuator: ActuatorParams | None = None,
                     electromechanical: bool | None = None, guarded: bool = False) -> SwitchingSystem:
    """Plant built once, K_o and the frugal gain designed on it, eq (18) closed around them.

    ``actuator``: None for the ideal actuator, ActuatorParams for the electromechanical one
    (``electromechanical=True`` with no actuator uses Table VI). ``guarded``: add the
    energy guard (scenario A', see the module docstring)."""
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
                               base_outputs=lin.outputs, electrical=True, c_guard=act.winding_resistance, guarded=guarded,
                               inductance=act.winding_inductance, current_rows=(NX, NX + NA),
                               integrator_rows=(NX + 5, NX + NA + 5))
    A, B, F, Cx, Du_, Dw = plant
    nx = A.shape[0]
    C = jnp.concatenate([Cx, jnp.zeros((2, nx))])  # U1, U2 rows come from the demand
    Du = jnp.concatenate([Du_, jnp.eye(2)])
    D = jnp.concatenate([Dw, jnp.zeros((2, 4))])
    return SwitchingSystem(A=A, Bu=B, E=F, C=C, Du=Du, D=D, K_o=K_o, K_frugal=K_f, settings=settings,
                           speed=plant.speed, offsets=plant.offsets, base_outputs=VEHICLE_OUTPUTS, electrical=False,
                           guarded=guarded)
