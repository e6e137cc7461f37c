"""Electromechanical actuator: DC motor + ball screw, eq (15), with a PI force loop.

Per actuator the states are a = [i_a, theta_m, thetadot_m, x_m, xdot_m, s] with
s = integral of the force error. With x_act = z_i (relative lateral displacement
across actuator i, body minus bogie, the same coordinate the ideal force U_i acts
along; see :mod:`railsusp_jax.model`):

    di_a/dt      = (-r_arm i_a - k_e thetadot_m + v_a) / l_arm
    J_m thetaddot_m = k_t i_a - c_m thetadot_m - k_m n^2 theta_m + k_m n x_m
    m_sc xddot_m = k_m n theta_m - (k_m + k_sc) x_m - c_sc xdot_m + k_sc x_act + c_sc xdot_act
    f_act        = k_sc x_m + c_sc xdot_m - k_sc x_act - c_sc xdot_act      (force on the vehicle, along z_i)

PI force control: e = f_demand - f_act with f_demand = -K x (vehicle states),
v_a = K_P e + K_I s, ds/dt = e. The paper gives K_P = 6.0, K_I = 0.5 without units;
they are read as V/N and V/(N s).

Electrical power per actuator: P_a = v_a i_a (W), regenerated parts scaled by
(1 - mu). Eq (17) approximation: P ~ f^2 / c_eq + xdot f with
c_eq = (k_t / n)^2 / r_arm (Table VI gives 7.73e4 N s/m).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..model import NQ, NX, VEHICLE_OUTPUTS, ActivePlant, ActuatorParams, LTISystem

NA = 6  # states per actuator
NX_EM = NX + 2 * NA  # 46
EM_OUTPUTS = VEHICLE_OUTPUTS + (
    "f_demand1", "f_demand2", "v_a1", "v_a2", "i_a1", "i_a2", "motor_speed1", "motor_speed2",
)


def electromechanical_system(plant: ActivePlant, act: ActuatorParams, K: jnp.ndarray) -> LTISystem:
    """Vehicle (34) + two actuators (2 x 6) = 46 states, driven by the track (use :func:`close_loop`).

    Outputs: the vehicle outputs (U_i = f_act,i), then f_demand, v_a, i_a and the
    motor speed thetadot_m per actuator.
    """
    A, B, F, Cx, Du, Dw = plant
    G = plant.G_secondary  # z = G q
    n_tot = NX_EM
    Z = jnp.zeros((2, NQ))
    Cz = jnp.concatenate([G, Z], axis=1)  # z_i from x
    Czd = jnp.concatenate([Z, G], axis=1)  # zdot_i from x

    r, l, ke, kt = act.winding_resistance, act.winding_inductance, act.back_emf_constant, act.torque_constant
    J, cm, km, nn = act.motor_inertia, act.motor_damping, act.motor_series_stiffness, act.screw_pitch
    msc, ksc, csc = act.screw_mass, act.screw_stiffness, act.screw_damping
    Kp, Ki = act.pi_proportional_gain, act.pi_integral_gain

    def sel(i, k):  # column index of actuator i (0, 1), local state k
        return NX + NA * i + k

    # f_act rows (2 x 46)
    Cf = jnp.zeros((2, n_tot))
    Cfd = jnp.zeros((2, n_tot))  # f_demand rows
    for i in range(2):
        row = jnp.zeros(n_tot)
        row = row.at[:NX].set(-ksc * Cz[i] - csc * Czd[i])
        row = row.at[sel(i, 3)].add(ksc).at[sel(i, 4)].add(csc)
        Cf = Cf.at[i].set(row)
        Cfd = Cfd.at[i, :NX].set(-K[i])
    Ce = Cfd - Cf  # force error rows
    Cv = Kp * Ce  # v_a rows (plus Ki s)
    for i in range(2):
        Cv = Cv.at[i, sel(i, 5)].add(Ki)

    Abig = jnp.zeros((n_tot, n_tot))
    Abig = Abig.at[:NX, :NX].set(A)
    Abig = Abig.at[:NX].add(B @ Cf)  # vehicle driven by f_act
    for i in range(2):
        ia, th, thd, xm, xmd, s = (sel(i, k) for k in range(6))
        # di/dt
        Abig = Abig.at[ia].add(Cv[i] / l)
        Abig = Abig.at[ia, ia].add(-r / l).at[ia, thd].add(-ke / l)
        # theta
        Abig = Abig.at[th, thd].add(1.0)
        Abig = Abig.at[thd, ia].add(kt / J).at[thd, thd].add(-cm / J).at[thd, th].add(-km * nn**2 / J)
        Abig = Abig.at[thd, xm].add(km * nn / J)
        # x_m
        Abig = Abig.at[xm, xmd].add(1.0)
        Abig = Abig.at[xmd, th].add(km * nn / msc).at[xmd, xm].add(-(km + ksc) / msc).at[xmd, xmd].add(-csc / msc)
        Abig = Abig.at[xmd, :NX].add((ksc * Cz[i] + csc * Czd[i]) / msc)
        # integral of the force error
        Abig = Abig.at[s].add(Ce[i])
    Ebig = jnp.zeros((n_tot, 4)).at[:NX].set(F)

    pad = lambda M: jnp.concatenate([M, jnp.zeros((M.shape[0], n_tot - M.shape[1]))], axis=1)  # noqa: E731
    Cveh = pad(Cx) + Du @ Cf
    Ia = jnp.zeros((2, n_tot)).at[0, sel(0, 0)].set(1.0).at[1, sel(1, 0)].set(1.0)
    Wm = jnp.zeros((2, n_tot)).at[0, sel(0, 2)].set(1.0).at[1, sel(1, 2)].set(1.0)
    C = jnp.concatenate([Cveh, Cf, Cfd, Cv, Ia, Wm])
    D = jnp.concatenate([Dw, jnp.zeros((C.shape[0] - Dw.shape[0], 4))])
    return LTISystem(A=Abig, E=Ebig, C=C, D=D, speed=plant.speed, offsets=plant.offsets, outputs=EM_OUTPUTS)


class SaturatedEMSystem(eqx.Module):
    """The 46-state loop with voltage and current limits: a nonlinear system (diffrax engine).

    v_cmd = K_p e + K_i s is limited in two stages:
    current limit - where |i_a| exceeds ``current_limit`` the drive cannot push the current
    further: v <= r_arm I_max + k_e thetadot_m for i_a > I_max (and symmetrically), which
    makes di_a/dt <= 0 there; voltage limit - v_a = clip(v, -V_max, V_max).
    The PI integrator is not clamped (no anti-windup), as in the paper's plain PI.
    With both limits infinite it equals the linear system exactly.
    """

    lin: LTISystem
    v_rows: jnp.ndarray  # (2, 46): v_cmd = v_rows @ x
    l_arm: jnp.ndarray
    r_arm: jnp.ndarray
    k_e: jnp.ndarray
    voltage_limit: jnp.ndarray
    current_limit: jnp.ndarray
    ia_idx: tuple = eqx.field(static=True, default=(NX, NX + NA))
    thd_idx: tuple = eqx.field(static=True, default=(NX + 2, NX + NA + 2))

    @property
    def outputs(self):
        return self.lin.outputs

    @property
    def speed(self):
        return self.lin.speed

    @property
    def offsets(self):
        return self.lin.offsets

    def initial_state(self):
        return self.lin.initial_state()

    @property
    def n_states(self):
        return self.lin.n_states

    def applied_voltage(self, x):
        v = self.v_rows @ x
        i = x[jnp.array(self.ia_idx)]
        thd = x[jnp.array(self.thd_idx)]
        hi = self.r_arm * self.current_limit + self.k_e * thd
        lo = -self.r_arm * self.current_limit + self.k_e * thd
        v = jnp.where(i > self.current_limit, jnp.minimum(v, hi), v)
        v = jnp.where(i < -self.current_limit, jnp.maximum(v, lo), v)
        return jnp.clip(v, -self.voltage_limit, self.voltage_limit)

    def vector_field(self, t, x, w):
        dx = self.lin.A @ x + self.lin.E @ w
        dv = self.applied_voltage(x) - self.v_rows @ x
        return dx.at[jnp.array(self.ia_idx)].add(dv / self.l_arm)

    def output(self, X, W):
        Y = self.lin.output(X, W)
        V = jax.vmap(self.applied_voltage)(X)
        cols = jnp.array([self.lin.outputs.index("v_a1"), self.lin.outputs.index("v_a2")])
        return Y.at[:, cols].set(V)


def saturated_system(plant: ActivePlant, act: ActuatorParams, K, voltage_limit=jnp.inf,
                     current_limit=jnp.inf) -> SaturatedEMSystem:
    """The 46-state loop with voltage/current limits (use :func:`close_loop` with limits)."""
    lin = electromechanical_system(plant, act, K)
    k = lin.outputs.index("v_a1")
    return SaturatedEMSystem(lin=lin, v_rows=lin.C[k:k + 2], l_arm=jnp.asarray(act.winding_inductance),
                             r_arm=jnp.asarray(act.winding_resistance), k_e=jnp.asarray(act.back_emf_constant),
                             voltage_limit=jnp.asarray(voltage_limit, dtype=jnp.float64),
                             current_limit=jnp.asarray(current_limit, dtype=jnp.float64))
