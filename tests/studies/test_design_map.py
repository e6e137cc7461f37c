"""The 50 x 50 design map under the curving constraint (#26): no grid point's design exceeds the stroke limit.

``railsusp optimize --tracks section1 --vary rho --design-map eta=0.05:0.5:50 mu=0:0.5:50``, then for all
2,500 grid points, from the map's design per point: the settled (quasi-static) secondary stroke under the
steady lateral acceleration by an independent numpy equilibrium (A_cl x = -b_load, numpy.linalg.solve,
the gain from the point's LQR weights), plus the point's peak dynamic stroke, within the limit."""

import csv
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from railsusp_jax.cli import main
from railsusp_jax.control import close_loop, lqr_design
from railsusp_jax.design import DesignSpace, Limits
from railsusp_jax.model import VehicleParams, active_plant
from railsusp_jax.simulate import simulate
from railsusp_jax.track import bundled_track

CSV_FACTS = ("W_J", "secondary_stroke_mm", "quasi_static_stroke_mm", "curving_stroke_mm", "peak_force_N",
             "at_bound")


def _numpy_settled_mm(p, plant_A, plant_B, K, a_lat):
    """(|z_ss,1|, |z_ss,2|) (mm) of the ideal loop A - B K under a_lat on car body and bogies: numpy only."""
    f = np.zeros(17)
    f[0], f[3], f[6] = p.car_body_mass, p.bogie_mass, p.bogie_mass  # y_c, y_t1, y_t2 (kg)
    m = np.array([p.car_body_mass, p.bogie_mass, p.bogie_mass])
    acc = np.zeros(17)
    acc[[0, 3, 6]] = f[[0, 3, 6]] / m  # M^-1 f: a_lat on each loaded body
    b = np.concatenate([np.zeros(17), acc]) * a_lat
    x = np.linalg.solve(plant_A - plant_B @ K, -b)
    # z_i = y_c -(-1)^i l psi_c - h_cs theta_c - h_ts theta_ti - y_ti (Table V geometry, eqs 3, 6)
    l, hcs, hts = p.bogie_pivot_half_spacing, p.body_cg_to_secondary_lateral, p.bogie_cg_to_secondary_lateral
    z1 = x[0] + l * x[1] - hcs * x[2] - hts * x[5] - x[3]
    z2 = x[0] - l * x[1] - hcs * x[2] - hts * x[8] - x[6]
    return 1e3 * np.array([abs(z1), abs(z2)])


@pytest.mark.slow
def test_design_map_50x50_keeps_every_point_within_the_curving_stroke(tmp_path):
    out = tmp_path / "map"
    assert main(["optimize", "--tracks", "section1", "--vary", "rho", "--design-map", "eta=0.05:0.5:50",
                 "mu=0:0.5:50", "--out", str(out), "--quiet"]) == 0
    res = json.loads((out / "design_map.json").read_text())
    with open(out / "design_map.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2500 and all(k in rows[0] for k in CSV_FACTS)
    assert res["infeasible_points"] == 0
    lim = Limits()
    assert res["curving"]["constrained"] and res["curving"]["lateral_acceleration_m_s2"] == lim.lateral_acceleration_m_s2

    p = VehicleParams()
    plant = active_plant(p)
    A, B = np.asarray(plant.A), np.asarray(plant.B)
    space = DesignSpace.from_spec("rho")
    names = res["free_variables"]
    assert tuple(names) == space.names
    X = np.log(np.array([[float(r[n]) for n in names] for r in rows]))  # the map's design per point
    gains = jax.jit(jax.vmap(lambda x: lqr_design(plant, space.rho_of(x)).K))
    K = np.concatenate([np.asarray(gains(jnp.asarray(X[i:i + 250]))) for i in range(0, len(X), 250)])
    settled = np.array([_numpy_settled_mm(p, A, B, k, lim.lateral_acceleration_m_s2) for k in K])
    dynamic = np.array([[float(r[f"secondary_stroke{i}_mm"]) for i in (1, 2)] for r in rows])  # per actuator
    assert np.all(np.isfinite(settled)) and np.all(np.isfinite(dynamic))
    # the map's own settled columns are the same equilibrium
    np.testing.assert_allclose([[float(r[f"quasi_static_stroke{i}_mm"]) for i in (1, 2)] for r in rows], settled,
                               rtol=1e-7)
    np.testing.assert_allclose([float(r["secondary_stroke_mm"]) for r in rows], dynamic.max(axis=1), rtol=1e-12)
    # the peak over both curve directions of z_ss,i + z_i(t) is max_i (|z_ss,i| + max_t |z_i(t)|)
    total = np.max(settled + dynamic, axis=1)
    limit_mm = lim.secondary_stroke_m * 1e3
    assert np.max(total) <= limit_mm, (np.max(total), rows[int(np.argmax(total))])
    np.testing.assert_allclose([float(r["curving_stroke_mm"]) for r in rows], total, rtol=1e-7)
    dynamic = dynamic.max(axis=1)
    settled = settled.max(axis=1)
    # the dynamic column itself, by independent runs at a few points
    track = bundled_track("section1")
    for i in np.random.default_rng(0).choice(len(rows), size=6, replace=False):
        sol = lqr_design(plant, space.rho_of(jnp.asarray(X[i])))
        sim = simulate(close_loop(p, sol), track)
        peak = 1e3 * float(np.max(np.abs(np.stack([np.asarray(sim["z1"]), np.asarray(sim["z2"])]))))
        assert peak == pytest.approx(dynamic[i], rel=1e-9)
    print(f"largest settled + peak dynamic stroke {np.max(total):.3f} mm (settled {settled[np.argmax(total)]:.3f}, "
          f"dynamic {dynamic[np.argmax(total)]:.3f}) at {rows[int(np.argmax(total))]['eta']}, "
          f"{rows[int(np.argmax(total))]['mu']}; low-eta corner y* {rows[0]['objective']} mm/s^2")
