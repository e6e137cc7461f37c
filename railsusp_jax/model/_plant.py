"""Track-driven linear systems of the vehicle: xdot = A x + E w, y = C x + D w (eq 9).

A system carries the speed it was built for and the wheelset offsets, so a
simulation cannot run it at another speed. The outputs (ride accelerations,
suspension deflections, actuator relative displacement/velocity z_i, zdot_i and
forces U_i) are rows of C, D built from the model of eq (9).

- :func:`passive`: U_i = -C_sy zdot_i (the passive dampers in place);
- :func:`active_plant`: the open-loop active vehicle with U as the input, the plant
  the LQR design of eqs (10)-(13) and every closed loop start from.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ._params import VehicleParams, wheelset_offsets
from ._vehicle import NQ, VehicleModel, build_model

#: outputs of every vehicle system, SI units (m/s^2, rad/s^2, m, m/s, N)
VEHICLE_OUTPUTS = (
    "yc_dd", "psic_dd", "thetac_dd", "yc1_dd", "yc2_dd",
    "z1", "z2", "zdot1", "zdot2",
    "primary1", "primary2", "primary3", "primary4",
    "U1", "U2",
)


class LTISystem(eqx.Module):
    """xdot = A x + E w, y = C x + D w at ``speed`` (m/s); ``outputs`` names the rows of y.

    ``offsets`` (m) are the distances of the wheelsets behind the leading one: wheelset
    i sees the track at s - offsets[i]."""

    A: jnp.ndarray
    E: jnp.ndarray
    C: jnp.ndarray
    D: jnp.ndarray
    speed: jnp.ndarray
    offsets: jnp.ndarray
    outputs: tuple[str, ...] = eqx.field(static=True, default=VEHICLE_OUTPUTS)

    def index(self, name: str) -> int:
        return self.outputs.index(name)

    def vector_field(self, t, x, w):
        """dx/dt (the interface the diffrax engine integrates; nonlinear systems override it)."""
        return self.A @ x + self.E @ w

    def output(self, X, W):
        """Outputs for sampled states X (N, n) and inputs W (N, m)."""
        return X @ self.C.T + W @ self.D.T

    def initial_state(self):
        return jnp.zeros(self.A.shape[0])

    @property
    def n_states(self) -> int:
        return self.A.shape[0]


class ActivePlant(eqx.Module):
    """Open-loop active vehicle: xdot = A x + B u + F w, y = Cx x + Du u + Dw w (first 13 outputs).

    ``G_secondary`` (2 x 17) maps q to the actuator strokes z_i; ``F_load`` (34,) is the state
    derivative of a steady lateral acceleration of 1 m/s^2 on car body and bogies ([0; M^-1 S_load],
    1/s^2 per m/s^2 in the velocity rows: xdot = A x + B u + F w + F_load a_lat)."""

    A: jnp.ndarray
    B: jnp.ndarray
    F: jnp.ndarray
    Cx: jnp.ndarray
    Du: jnp.ndarray
    Dw: jnp.ndarray
    G_secondary: jnp.ndarray
    speed: jnp.ndarray
    offsets: jnp.ndarray
    F_load: jnp.ndarray

    def __iter__(self):  # (A, B, F, Cx, Du, Dw) unpacking
        return iter((self.A, self.B, self.F, self.Cx, self.Du, self.Dw))

    @property
    def ride_rows(self):
        """(C, D) of y = [yc_dd, psic_dd, thetac_dd] = C x + D u (eq 11)."""
        return self.Cx[:3], self.Du[:3]


def _output_maps(model: VehicleModel, A, B, F):
    """(Cx, Du, Dw) for the first 13 outputs: y = Cx x + Du u + Dw w."""
    acc_x, acc_u, acc_w = A[NQ:], B[NQ:], F[NQ:]
    l = model.l
    sel = lambda M: jnp.stack([M[0], M[1], M[2], M[0] + l * M[1], M[0] - l * M[1]])  # noqa: E731
    z = jnp.zeros((2, NQ))
    G2, G4 = model.G_secondary, model.G_primary
    Cx = jnp.concatenate([
        sel(acc_x),
        jnp.concatenate([G2, z], axis=1),
        jnp.concatenate([z, G2], axis=1),
        jnp.concatenate([G4, jnp.zeros((4, NQ))], axis=1),
    ])
    Du = jnp.concatenate([sel(acc_u), jnp.zeros((8, 2))])
    Dw = jnp.concatenate([sel(acc_w), jnp.zeros((8, 4))])
    return Cx, Du, Dw


def _speed(p: VehicleParams):
    return jnp.asarray(p.speed, dtype=jnp.float64)


def passive(p: VehicleParams, model: VehicleModel | None = None) -> LTISystem:
    """The passive vehicle (secondary lateral dampers C_sy in place): U_i = -C_sy zdot_i."""
    model = build_model(p) if model is None else model
    A, B, F = model.state_space(active=False)
    Cx, Du, Dw = _output_maps(model, A, B, F)
    zdot = jnp.concatenate([jnp.zeros((2, NQ)), model.G_secondary], axis=1)
    U = -p.secondary_lateral_damping * zdot
    return LTISystem(A=A, E=F, C=jnp.concatenate([Cx, U]), D=jnp.concatenate([Dw, jnp.zeros((2, 4))]),
                     speed=_speed(p), offsets=wheelset_offsets(p))


def active_plant(p: VehicleParams, model: VehicleModel | None = None) -> ActivePlant:
    """Open-loop active vehicle (C_sy removed, U_i the input), eqs (3), (6)-(9)."""
    model = build_model(p) if model is None else model
    A, B, F = model.state_space(active=True)
    Cx, Du, Dw = _output_maps(model, A, B, F)
    F_load = jnp.concatenate([jnp.zeros(NQ), model.S_load / jnp.diag(model.M)])  # M is diagonal
    return ActivePlant(A=A, B=B, F=F, Cx=Cx, Du=Du, Dw=Dw, G_secondary=model.G_secondary, speed=_speed(p),
                       offsets=wheelset_offsets(p), F_load=F_load)
