"""The numpy/scipy way of doing the project's jobs: what a researcher would write without JAX.

Plant matrices come from the model once (a researcher would have them from their own
assembly); everything per design is scipy/numpy (no JAX call inside the loop): ``scipy.linalg.solve_continuous_are``
(input scaled to R ~ 1, as the oracle tests do), the exact FOH discretisation by
``scipy.linalg.expm``, the recurrence as a Python loop of numpy mat-vecs, ride and eq (14)
energy from the samples, and ``scipy.optimize.minimize(SLSQP)`` with forward finite
differences (step 1e-4 in log coordinates) for optimisations.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.optimize

import railsusp_jax as rs
from railsusp_jax.simulate import wheelset_inputs


class NumpyModel:
    """Active plant, output rows and track inputs of one vehicle and track, as numpy arrays."""

    def __init__(self, p: rs.VehicleParams, track):
        plant = rs.active_plant(p)
        self.A, self.B, self.F, self.Cx, self.Du, self.Dw = (np.asarray(m) for m in plant)
        self.p = p
        w, dt = wheelset_inputs(track, plant)
        self.w, self.dt = np.asarray(w), float(dt)
        self.n = self.A.shape[0]
        self.Cr, self.Dr = self.Cx[:3], self.Du[:3]  # ride rows of eq (11)

    def _weights(self, rho):
        """(A, B, Q, R, N) of eqs (10)-(13), in numpy."""
        Q1 = np.diag(rho[:3])
        Q = self.Cr.T @ Q1 @ self.Cr
        R = self.Dr.T @ Q1 @ self.Dr + rho[3] * np.eye(2)
        return self.A, self.B, 0.5 * (Q + Q.T), 0.5 * (R + R.T), self.Cr.T @ Q1 @ self.Dr

    def gain(self, rho):
        """K for u = -K x from scipy's CARE (inputs scaled so that R ~ 1)."""
        A, B, Q, R, N = self._weights(rho)
        s = 1.0 / np.sqrt(R[0, 0])  # u = s v: R_v = s^2 R ~ 1
        X = scipy.linalg.solve_continuous_are(A, B * s, Q, R * s * s, s=N * s)
        return np.linalg.solve(R, B.T @ X + N.T)

    def run(self, K, strokes: bool = False):
        """FOH recurrence as a Python loop; returns (ride dict in m/s^2, A+, A-) like the library
        (and the maximum secondary and primary deflections, m, with ``strokes``)."""
        n, m = self.n, 4
        Acl = self.A - self.B @ K
        blk = np.zeros((n + 2 * m, n + 2 * m))
        blk[:n, :n] = Acl * self.dt
        blk[:n, n:n + m] = self.F * self.dt
        blk[n:n + m, n + m:] = np.eye(m)
        ex = scipy.linalg.expm(blk)
        Phi, G0, G1 = ex[:n, :n], ex[:n, n:n + m], ex[:n, n + m:]
        w = self.w
        drive = w[:-1] @ (G0 - G1).T + w[1:] @ G1.T
        X = np.empty((w.shape[0], n))
        x = np.zeros(n)
        X[0] = x
        for k in range(drive.shape[0]):
            x = Phi @ x + drive[k]
            X[k + 1] = x
        Cy = self.Cx[:5] - self.Du[:5] @ K
        Y = X @ Cy.T + w @ self.Dw[:5].T
        r = np.sqrt(np.mean(Y**2, axis=0))
        ride = {"yc": r[0], "psic": r[1], "thetac": r[2], "yc1": r[3], "yc2": r[4]}
        ride["yca"] = (r[0] + r[3] + r[4]) / 3.0
        U = -X @ K.T
        zd = X @ np.asarray(self.Cx[7:9]).T
        P = U * zd
        trap = lambda y: self.dt * (y.sum(axis=0) - 0.5 * (y[0] + y[-1]))  # noqa: E731
        out = (ride, float(trap(np.maximum(P, 0)).sum()), float(trap(np.maximum(-P, 0)).sum()))
        if not strokes:
            return out
        zmax = np.max(np.abs(X @ np.asarray(self.Cx[5:7]).T))
        pmax = np.max(np.abs(X @ np.asarray(self.Cx[9:13]).T + w @ np.asarray(self.Dw[9:13]).T))
        return out + (float(zmax), float(pmax))

    def design(self, rho, eta, mu):
        """(y_ca in m/s^2, W in J) of one design."""
        ride, Ap, Am = self.run(self.gain(rho))
        return ride["yca"], (1 + eta) * Ap - (1 - mu) * (1 - eta) * Am


def sweep_rho4(model: NumpyModel, rho4s, eta=0.35, mu=0.0):
    """The numpy loop over a rho4 sweep: y_ca (mm/s^2) and W (J) per design."""
    out = []
    for r4 in rho4s:
        y, W = model.design((0.01, 0.4, 0.01, float(r4)), eta, mu)
        out.append((1e3 * y, W))
    return np.array(out)


def optimize_rho(model: NumpyModel, eta=0.35, mu=0.0, fd_step=1e-4, maxiter=100):
    """What ``railsusp optimize --vary rho`` does, the scipy way: SLSQP over log(rho1, rho3, rho4) (rho2 = 0.4
    holds the common scale), minimise y_ca subject to W <= 0 and the strokes (60 mm secondary, 10 mm
    primary), bounds as the library's, gradients by scipy's forward finite differences (step ``fd_step``
    in log coordinates). Returns (objective mm/s^2, rho, evaluations)."""
    cache = {}
    count = [0]

    def ev(x):
        key = x.tobytes()
        if key not in cache:
            r1, r3, r4 = np.exp(x)
            count[0] += 1
            ride, Ap, Am, zmax, pmax = model.run(model.gain((r1, 0.4, r3, r4)), strokes=True)
            W = (1 + eta) * Ap - (1 - mu) * (1 - eta) * Am
            cache[key] = (ride["yca"], np.array([W / 10.0, zmax / 0.06 - 1.0, pmax / 0.01 - 1.0]))
        return cache[key]

    x0 = np.log([0.01, 0.01, 4e-11])
    f0 = ev(x0)[0]
    res = scipy.optimize.minimize(
        lambda x: ev(x)[0] / f0, x0, method="SLSQP",
        constraints=[{"type": "ineq", "fun": lambda x: -ev(x)[1]}],
        bounds=[(np.log(1e-7), np.log(10.0)), (np.log(1e-7), np.log(10.0)), (np.log(1e-13), np.log(1e-8))],
        options={"ftol": 1e-10, "maxiter": maxiter, "eps": fd_step})
    r1, r3, r4 = np.exp(res.x)
    return 1e3 * ev(res.x)[0], (r1, 0.4, r3, r4), count[0]
