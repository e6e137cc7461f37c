"""17-DOF lateral vehicle model, eqs (1)-(9), assembled from suspension elements.

Rather than transcribing eqs (1)-(8) (their printed stiffness brackets carry h_tp
thetadot where h_tp theta is meant; docs/conventions.md), M, C, K are assembled from
elements. Each suspension element has a deflection ``delta = g . q`` that is linear
in the generalised coordinates, and contributes ``k g g^T`` to K and ``c g g^T``
to C (potential energy k delta^2 / 2). The linear Kalker creep forces add the
non-symmetric terms of eqs (1)-(2); the track enters through the rolling-radius
difference term ``2 f11 lambda b / r0 (y_w - y_r)`` of eq (2).

Generalised coordinates (eq 9)::

    q = [y_c, psi_c, theta_c, y_t1, psi_t1, theta_t1, y_t2, psi_t2, theta_t2,
         y_w1, psi_w1, y_w2, psi_w2, y_w3, psi_w3, y_w4, psi_w4]

and x = [q, qdot]. Bogie 1 is the front bogie (at +l), wheelsets 1, 2 belong to
bogie 1 (wheelset 1 leading, at +a), wheelsets 3, 4 to bogie 2.

Equations of motion: M qddot + C qdot + K q = S_u u + S_w w, with u = [U_1, U_2]
(actuator forces) and w = [y_r1..y_r4] (track lateral irregularity under each
wheelset). The actuator force U_i acts along the secondary lateral deflection
z_i = g_sy,i . q (body point minus bogie point at the secondary lateral height),
so the power the actuator delivers to the vehicle is U_i zdot_i (eq 14). The
passive vehicle has U_i = -C_sy zdot_i (see docs/conventions.md).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ._params import VehicleParams

DOF_NAMES = (
    "y_c", "psi_c", "theta_c",
    "y_t1", "psi_t1", "theta_t1",
    "y_t2", "psi_t2", "theta_t2",
    "y_w1", "psi_w1", "y_w2", "psi_w2", "y_w3", "psi_w3", "y_w4", "psi_w4",
)
NQ = 17
NX = 34
IDX = {name: i for i, name in enumerate(DOF_NAMES)}
#: body each DOF belongs to (for modal "dominant body")
DOF_BODY = ("car body",) * 3 + ("bogie 1",) * 3 + ("bogie 2",) * 3 + (
    "wheelset 1", "wheelset 1", "wheelset 2", "wheelset 2",
    "wheelset 3", "wheelset 3", "wheelset 4", "wheelset 4")


def _vec(entries: dict[str, object]) -> jnp.ndarray:
    """Dense g vector from {dof name: coefficient} (one stack, no scatters: small HLO)."""
    zero = jnp.zeros((), dtype=jnp.float64)
    return jnp.stack([jnp.asarray(entries.get(name, zero), dtype=jnp.float64) for name in DOF_NAMES])


def _bogie(j: int) -> tuple[str, str, str]:
    return f"y_t{j}", f"psi_t{j}", f"theta_t{j}"


class VehicleModel(eqx.Module):
    """Assembled second-order model; all arrays differentiable in the parameters.

    Attributes: ``M`` mass matrix (S_2), ``K`` stiffness incl. creep stiffness
    (-S_0), ``C_active`` damping without C_sy incl. creep damping (-S_1),
    ``C_passive`` = C_active + C_sy sum_i g_i g_i^T, ``S_u`` (17x2), ``S_w`` (17x4),
    ``G_secondary`` (2x17): z_i = G_secondary q, ``G_primary`` (4x17): primary
    lateral deflections, ``l`` half bogie spacing (for y_c1,2), ``S_load`` (17,): the generalised
    force of a steady lateral acceleration per m/s^2 (kg; :func:`lateral_load`).
    """

    M: jnp.ndarray
    K: jnp.ndarray
    C_active: jnp.ndarray
    C_passive: jnp.ndarray
    S_u: jnp.ndarray
    S_w: jnp.ndarray
    G_secondary: jnp.ndarray
    G_primary: jnp.ndarray
    K_suspension: jnp.ndarray
    C_suspension_active: jnp.ndarray
    l: jnp.ndarray
    S_load: jnp.ndarray

    def state_space(self, active: bool) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
        """(A, B, F) of eq (9): xdot = A x + B u + F w."""
        C = self.C_active if active else self.C_passive
        Minv = jnp.linalg.inv(self.M)
        A = jnp.block([[jnp.zeros((NQ, NQ)), jnp.eye(NQ)], [-Minv @ self.K, -Minv @ C]])
        B = jnp.concatenate([jnp.zeros((NQ, 2)), Minv @ self.S_u])
        F = jnp.concatenate([jnp.zeros((NQ, 4)), Minv @ self.S_w])
        return A, B, F


def lateral_load(p: VehicleParams) -> jnp.ndarray:
    """Generalised force (17,) of a steady lateral acceleration of 1 m/s^2 (kg, i.e. N per m/s^2).

    The quasi-static curving load (docs/conventions.md): the uncompensated centrifugal force
    m a_lat at the centre of gravity of the car body and of each bogie frame, along y (the roll
    and yaw coordinates are taken about the centres of gravity, so the force has no moment there).
    The wheelsets' own share is carried by the rails (flange and gravitational stiffness, not in
    the linear model) and is left out."""
    return _vec({"y_c": p.car_body_mass, "y_t1": p.bogie_mass, "y_t2": p.bogie_mass})


def build_model(p: VehicleParams) -> VehicleModel:
    """Assemble M, C, K, S_u, S_w from Table V parameters (pure, differentiable)."""
    Mw, Mt, Mc = p.wheelset_mass, p.bogie_mass, p.car_body_mass
    M = jnp.diag(jnp.array([
        Mc, p.car_body_yaw_inertia, p.car_body_roll_inertia,
        Mt, p.bogie_yaw_inertia, p.bogie_roll_inertia,
        Mt, p.bogie_yaw_inertia, p.bogie_roll_inertia,
        Mw, p.wheelset_yaw_inertia, Mw, p.wheelset_yaw_inertia,
        Mw, p.wheelset_yaw_inertia, Mw, p.wheelset_yaw_inertia,
    ], dtype=jnp.float64))
    a, l, htp, hts, hcs = (p.half_wheelbase, p.bogie_pivot_half_spacing, p.bogie_cg_to_primary_lateral,
                           p.bogie_cg_to_secondary_lateral, p.body_cg_to_secondary_lateral)

    # every element: (stiffness k, damping c, g); K = G' diag(k) G, C = G' diag(c) G
    elements: list[tuple[object, object, jnp.ndarray]] = []

    def element(K, C, k, c, g):
        elements.append((k, c, g))
        return K, C

    K = C = None

    g_prim = []
    for i in range(1, 5):
        j = 1 if i <= 2 else 2
        yt, pt, tt = _bogie(j)
        sign = -((-1) ** i)  # +a for the leading wheelset of each bogie
        # primary lateral (eq 1): y_t -(-1)^i a psi_t - h_tp theta_t - y_w
        g = _vec({yt: 1.0, pt: sign * a, tt: -htp, f"y_w{i}": -1.0})
        g_prim.append(g)
        K, C = element(K, C, p.primary_lateral_stiffness, p.primary_lateral_damping, g)
        # primary longitudinal -> yaw (eq 2): b1^2 (psi_t - psi_w)
        g = _vec({pt: p.primary_longitudinal_half_spacing, f"psi_w{i}": -p.primary_longitudinal_half_spacing})
        K, C = element(K, C, p.primary_longitudinal_stiffness, p.primary_longitudinal_damping, g)
        # primary vertical -> bogie roll (eq 5): b3 theta_t, one pair per wheelset
        g = _vec({tt: p.primary_vertical_half_spacing})
        K, C = element(K, C, p.primary_vertical_stiffness, p.primary_vertical_damping, g)

    g_sec = []
    for i in (1, 2):
        yt, pt, tt = _bogie(i)
        sign = -((-1) ** i)  # +l for the front bogie
        # secondary lateral (eqs 3, 6): y_c -(-1)^i l psi_c - h_cs theta_c - h_ts theta_t - y_t
        g = _vec({"y_c": 1.0, "psi_c": sign * l, "theta_c": -hcs, tt: -hts, yt: -1.0})
        g_sec.append(g)
        K, C = element(K, C, p.secondary_lateral_stiffness, 0.0, g)
        # secondary longitudinal -> yaw (eqs 4, 7): b2 (psi_c - psi_t)
        b2 = p.secondary_longitudinal_half_spacing
        g = _vec({"psi_c": b2, pt: -b2})
        K, C = element(K, C, p.secondary_longitudinal_stiffness, p.secondary_longitudinal_damping, g)
        # secondary vertical -> roll (eqs 5, 8): b4 (theta_c - theta_t)
        b4 = p.secondary_vertical_half_spacing
        g = _vec({"theta_c": b4, tt: -b4})
        K, C = element(K, C, p.secondary_vertical_stiffness, p.secondary_vertical_damping, g)

    G_sec = jnp.stack(g_sec)
    G_prim = jnp.stack(g_prim)
    G_all = jnp.stack([g for _, _, g in elements])
    k_all = jnp.stack([jnp.asarray(k, dtype=jnp.float64) for k, _, _ in elements])
    c_all = jnp.stack([jnp.asarray(c, dtype=jnp.float64) for _, c, _ in elements])
    K = G_all.T @ (k_all[:, None] * G_all)
    C = G_all.T @ (c_all[:, None] * G_all)
    K, C = 0.5 * (K + K.T), 0.5 * (C + C.T)  # exactly symmetric (matmul rounding is not)
    K_susp, C_susp = K, C

    # Linear Kalker creep forces, eqs (1)-(2)
    V, f11, f22 = p.speed, p.longitudinal_creep_coefficient, p.lateral_creep_coefficient
    b, lam, r0 = p.half_contact_distance, p.conicity, p.wheel_radius
    ys = jnp.array([IDX[f"y_w{i}"] for i in range(1, 5)])
    ps = jnp.array([IDX[f"psi_w{i}"] for i in range(1, 5)])
    kg = 2.0 * f11 * lam * b / r0  # rolling-radius (gravitational-free) creep stiffness of eq (2)
    C = C.at[ys, ys].add(2.0 * f22 / V).at[ps, ps].add(2.0 * f11 * b**2 / V)
    K = K.at[ys, ps].add(-2.0 * f22).at[ps, ys].add(kg)
    S_w = jnp.zeros((NQ, 4)).at[ps, jnp.arange(4)].set(kg)

    S_u = G_sec.T  # generalised force of U_i along z_i
    C_passive = C + p.secondary_lateral_damping * (G_sec.T @ G_sec)
    return VehicleModel(M=M, K=K, C_active=C, C_passive=C_passive, S_u=S_u, S_w=S_w,
                        G_secondary=G_sec, G_primary=G_prim, K_suspension=K_susp,
                        C_suspension_active=C_susp, l=jnp.asarray(l, dtype=jnp.float64), S_load=lateral_load(p))


def state_space(p: VehicleParams, active: bool = False):
    """(A, B, F) of eq (9) for the passive (C_sy in place) or the active vehicle."""
    return build_model(p).state_space(active)
