"""Batched parameter sweeps: ``railsusp sweep PARAM=START:STOP:COUNT[:log] ...``.

Structure exploited: eta and mu never need a new simulation (every eq (14) energy follows
from the mechanical works A+, A-, and W_elec from the electrical works with mu), so the
simulated batch is only the product of the other parameters; that batch is ``vmap``-ed in
fixed-size chunks (bounded memory, one compiled program; the last chunk is padded) and,
with several devices, each chunk is sharded over a 1-D device mesh along the batch axis.

Sweepable: rho1..rho4, eta, mu, every VehicleParams field (speed, secondary_lateral_stiffness,
...), with ``--actuator electromechanical`` every ActuatorParams field (torque_constant,
screw_pitch, ...) and ``c_eq`` (set through the screw pitch, n = k_t / sqrt(c_eq r_arm), as
everywhere in the project: :meth:`ActuatorParams.with_c_eq`).
"""

from __future__ import annotations

import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from .._errors import NumericalError, UnstableSystemError
from .._programs import Program
from ..control import K_O_RHO, LQR, AbstractController, build_system
from ..metrics import RIDE_KEYS, eq14_from_works, electrical_from_works
from ..model import ACTUATOR_INFO, PARAM_INFO, ActuatorParams, VehicleParams
from ..model._config import RHO_INFO
from ..simulate import simulate
from ..track._resources import require_memory
from ._batch import summarise
from ._cases import require_covers_vehicle

ENERGY_PARAMS = ("eta", "mu")
RHO = ("rho1", "rho2", "rho3", "rho4")


def spec_fields(spec: str) -> tuple[str, float, float, int, bool]:
    """'rho4=1e-11:1e-10:5[:log]' -> ('rho4', start, stop, count, log), checked; allocates nothing."""
    try:
        name, rng = spec.split("=", 1)
        parts = rng.split(":")
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
        log = len(parts) > 3 and parts[3] == "log"
        if len(parts) > 4 or (len(parts) == 4 and not log):
            raise ValueError
    except (ValueError, IndexError):
        raise ValueError(f"sweep spec {spec!r}: expected PARAM=START:STOP:COUNT[:log]") from None
    if count < 1:
        raise ValueError(f"sweep spec {spec!r}: COUNT must be >= 1")
    if not (np.isfinite(start) and np.isfinite(stop)):
        raise ValueError(f"sweep spec {spec!r}: START and STOP must be finite")
    if log and (start <= 0 or stop <= 0):
        raise ValueError(f"sweep spec {spec!r}: a log sweep needs positive bounds")
    return name.strip(), start, stop, count, log


def parse_spec(spec: str) -> tuple[str, np.ndarray]:
    """'rho4=1e-11:1e-10:5[:log]' -> ('rho4', values)."""
    name, start, stop, count, log = spec_fields(spec)
    vals = np.geomspace(start, stop, count) if log else np.linspace(start, stop, count)
    return name, vals


#: peak bytes per design and simulated sample of one batched sweep program (the vmapped simulation's
#: states and outputs and its summaries, forward only), with the ideal actuator or passive (XLA's memory
#: analysis of the compiled program: 92 LQR, 62 passive) and with the electromechanical one (520 per substep
#: sample); tests/studies/test_estimates.py
SWEEP_BYTES_PER_SAMPLE = 128
SWEEP_EM_BYTES_PER_SAMPLE = 640
#: bytes per result row (a dict of about 20 floats, and its JSON text: 4.1-4.4 kB measured) and per simulated
#: design (its grid point, its results)
SWEEP_ROW_BYTES = 4608
SWEEP_DESIGN_BYTES = 512


def sweep_memory(specs: list[str], samples: int, chunk: int, electromechanical: bool = False) -> float:
    """Estimated peak bytes of :func:`run_sweep`: one chunk of ``chunk`` designs simulated over ``samples``
    samples (substeps counted), the grid's points and results, and its rows (simulated designs times eta
    and mu values). Allocates nothing."""
    counts = {}
    for s in specs:
        name, *_, count, _log = spec_fields(s)
        counts[name] = count
    designs = math.prod(c for n, c in counts.items() if n not in ENERGY_PARAMS)
    rows = designs * math.prod(c for n, c in counts.items() if n in ENERGY_PARAMS)
    per_sample = SWEEP_EM_BYTES_PER_SAMPLE if electromechanical else SWEEP_BYTES_PER_SAMPLE
    return float(chunk) * samples * per_sample + designs * SWEEP_DESIGN_BYTES + rows * SWEEP_ROW_BYTES


#: host-side rules of the swept quantities that are not fields of VehicleParams / ActuatorParams
_VALUE_RULES = {"eta": ("in [0, 1]", lambda v: (v >= 0) & (v <= 1)), "mu": ("in [0, 1]", lambda v: (v >= 0) & (v <= 1)),
                "c_eq": ("finite and > 0", lambda v: v > 0), "rho4": ("finite and > 0", lambda v: v > 0),
                **{r: ("finite and >= 0", lambda v: v >= 0) for r in RHO[:3]}}


def _check_values(parsed) -> None:
    """The grid's values on the host, by the rules of single runs (message names the parameter)."""
    for name, v in parsed:
        if name in PARAM_INFO:
            VehicleParams().replace(**{name: np.asarray(v)})  # element-wise range check, names the field
        elif name in ACTUATOR_INFO:
            ActuatorParams().replace(**{name: np.asarray(v)})
        elif name in _VALUE_RULES:
            rule, ok = _VALUE_RULES[name]
            bad = ~(np.isfinite(v) & ok(v))
            if np.any(bad):
                raise ValueError(f"sweep {name}: values must be {rule}, got {v[bad][0]:g}")


def sweepable(electromechanical: bool = False) -> dict[str, str]:
    """The parameters a sweep accepts, name -> unit: rho1..rho4 (eqs 10-13), eta and mu (eq 14), every
    :class:`VehicleParams` field (Table V) and, with the electromechanical actuator, every
    :class:`ActuatorParams` field (Table VI) and c_eq (N s/m, set through the screw pitch)."""
    out = {k: u for k, (u, _) in RHO_INFO.items()} | {"eta": "-", "mu": "-"}
    out |= {k: v[1] for k, v in PARAM_INFO.items()}
    if electromechanical:
        out |= {k: v[1] for k, v in ACTUATOR_INFO.items()} | {"c_eq": "N s/m"}
    return out


def _check_names(names, electromechanical: bool):
    known = set(sweepable(electromechanical))
    bad = [n for n in names if n not in known]
    if bad:
        raise ValueError(f"cannot sweep {bad}; sweepable: {', '.join(sorted(known))}")
    if len(set(names)) != len(names):
        raise ValueError(f"a parameter is given twice: {names}")


def _design(p: VehicleParams, names: tuple, vals):
    """(values by name, vehicle, LQR weights) of one design point."""
    d = dict(zip(names, vals))
    vp = p.replace(**{k: v for k, v in d.items() if k in PARAM_INFO}) if any(k in PARAM_INFO for k in d) else p
    return d, vp, jnp.stack([d.get(k, K_O_RHO[i]) for i, k in enumerate(RHO)])


def _point_fn(p: VehicleParams, track, controller, electromechanical: bool, names: tuple, substeps: int):
    """f(values (n_sim,)) -> dict of SI outputs for one simulated design (the one closed-loop path)."""
    keys = RIDE_KEYS + ("secondary_max", "primary_max")

    def f(vals):
        d, vp, rho = _design(p, names, vals)
        act = None
        if controller.has_gain and electromechanical:
            act = ActuatorParams().replace(**{k: v for k, v in d.items() if k in ACTUATOR_INFO or k == "c_eq"})
        system, _ = build_system(vp, controller, rho, act)
        out = summarise(simulate(system, track, substeps=substeps if act is not None else 1), act)
        extra = ("A_plus", "A_minus") if controller.has_gain else ()
        extra += ("P_plus", "P_minus") if act is not None else ()
        # the loop's spectral abscissa: an unstable design's run means nothing and is refused on the host
        return {**{k: out[k] for k in keys + extra}, "max_real_part": jnp.max(jnp.linalg.eigvals(system.A).real)}

    return f


def _batch_points(p, track, vals, *, controller, electromechanical, names, substeps):
    return jax.vmap(_point_fn(p, track, controller, electromechanical, names, substeps))(vals)


#: one compiled (and, from the CLI, disk-cached) program per sweep shape
_BATCH = Program("sweep_batch", _batch_points)


def batched_runner(p, track, controller, electromechanical: bool, names, substeps=1, devices=None):
    """jit(vmap(point)) and, for several devices, the sharding of its (chunk, n) input.

    Several devices: ``shard_map`` runs the unpartitioned per-device program on each
    device's slice of the batch. (Letting the SPMD partitioner split the vmapped
    computation instead was seen to hang here: the matrix exponential's and the Riccati
    solve's data-dependent loops then span devices. With shard_map every loop is local.)"""
    if devices is None or len(devices) <= 1:
        return (lambda vals: _BATCH(p, track, vals, controller=controller, electromechanical=electromechanical, names=tuple(names),
                                    substeps=substeps)), None
    f_local = jax.vmap(_point_fn(p, track, controller, electromechanical, tuple(names), substeps))
    sharding = None
    if devices is not None and len(devices) > 1:
        mesh = Mesh(np.array(devices), ("batch",))
        sharding = NamedSharding(mesh, PartitionSpec("batch"))
        f = jax.jit(jax.shard_map(f_local, mesh=mesh, in_specs=PartitionSpec("batch"),
                                  out_specs=PartitionSpec("batch"), check_vma=False))
    else:
        f = jax.jit(f_local)
    return f, sharding


def run_batch(points: np.ndarray, runner, sharding, chunk: int) -> dict:
    """Evaluate (N, n) design points in fixed-size chunks (padded), optionally sharded."""
    if sharding is not None:
        # one design per device per call: with several designs per device, the vmapped scan on
        # forced host-platform CPU devices was seen to stall (XLA CPU thread pools shared by the
        # fake devices); one each runs at full speed and still fills every device
        chunk = sharding.mesh.devices.size
    outs = []
    for start in range(0, len(points), chunk):
        blk = points[start:start + chunk]
        n = len(blk)
        if n < chunk:
            blk = np.concatenate([blk, np.repeat(blk[-1:], chunk - n, axis=0)])
        x = jnp.asarray(blk)
        if sharding is not None:
            x = jax.device_put(x, sharding)
        r = runner(x)
        outs.append({k: np.asarray(v)[:n] for k, v in r.items()})
    return {k: np.concatenate([o[k] for o in outs]) for k in outs[0]}


def _refuse_meaningless(res: dict, idx, names, points, controller) -> None:
    """An unstable design (or a non-finite result) in a sweep is an error naming the design, not a row."""
    if not res:
        return
    re_max = np.asarray(res["max_real_part"])
    finite = np.all([np.isfinite(np.asarray(v, dtype=float)).reshape(len(re_max), -1).all(axis=1)
                     for v in res.values()], axis=0)

    def design(j):
        return f"sweep design {int(idx[j])} ({', '.join(f'{n} = {v:g}' for n, v in zip(names, points[idx[j]])) or 'the base design'})"

    unstable = re_max >= 0
    if np.any(unstable):
        j = int(np.flatnonzero(unstable)[0])
        what = "the closed loop" if controller.has_gain else "the passive vehicle"
        raise UnstableSystemError(f"{design(j)}: {what} is unstable (max Re = {re_max[j]:.4g} 1/s); "
                                  f"{int(np.sum(unstable))} of {len(re_max)} designs affected")
    if not np.all(finite):
        raise NumericalError(f"{design(int(np.flatnonzero(~finite)[0]))}: the run produced non-finite values")


def run_sweep(specs: list[str], track, p: VehicleParams | None = None, controller: AbstractController | None = None,
              electromechanical: bool = False, eta: float = 0.35, mu: float = 0.0, chunk: int = 16,
              devices=None, substeps: int | None = None, process_slice: tuple[int, int] | None = None,
              max_memory: float | None = None) -> dict:
    """Run a gridded sweep; returns {"params", "rows", "columns"} (ride in mm/s^2 / mrad/s^2, energy J).

    ``process_slice = (index, count)`` evaluates only every count-th simulated design starting
    at index (for multi-process runs, see :mod:`railsusp_jax.distributed`). A sweep whose estimated
    memory (:func:`sweep_memory`) exceeds the limit (``max_memory`` bytes, else ``$RAILSUSP_MAX_MEMORY``
    GB, else the machine's available memory) is refused before its grid is built."""
    p, controller = VehicleParams() if p is None else p, LQR() if controller is None else controller
    electromechanical = electromechanical and controller.has_gain
    sub = (4 if electromechanical else 1) if substeps is None else substeps
    samples = (len(track.distance) - 1) * sub + 1
    per_call = len(devices) if devices is not None and len(devices) > 1 else chunk
    require_memory(sweep_memory(specs, samples, per_call, electromechanical), f"sweep: batches of {per_call} "
                   f"designs over {samples:.3g} samples", max_memory)
    parsed = [parse_spec(s) for s in specs]
    names = [n for n, _ in parsed]
    _check_names(names, electromechanical)
    _check_values(parsed)
    require_covers_vehicle(track, p)
    if not controller.has_gain and any(n in RHO for n in names):
        raise ValueError("controller: rho sweeps need the LQR controller")
    sim_axes = [(n, v) for n, v in parsed if n not in ENERGY_PARAMS]
    en_axes = {n: v for n, v in parsed if n in ENERGY_PARAMS}
    etas = en_axes.get("eta", np.array([eta]))
    mus = en_axes.get("mu", np.array([mu]))
    sim_names = [n for n, _ in sim_axes]
    sim_points = (np.array(list(itertools.product(*[v for _, v in sim_axes])), dtype=float)
                  if sim_axes else np.zeros((1, 0)))
    idx = np.arange(len(sim_points))
    if process_slice is not None:
        idx = idx[process_slice[0]::process_slice[1]]
    runner, sharding = batched_runner(p, track, controller, electromechanical, sim_names, sub, devices)
    pts = sim_points[idx] if sim_points.shape[1] else np.zeros((len(idx), 0))
    res = run_batch(pts if len(pts) else np.zeros((1, 0)), runner, sharding, chunk) if len(idx) else {}
    _refuse_meaningless(res, idx, sim_names, sim_points, controller)
    rows = []
    for j, i in enumerate(idx):
        base = {n: float(v) for n, v in zip(sim_names, sim_points[i])}
        ride = {k: float(res[k][j]) * 1e3 for k in RIDE_KEYS}
        defl = {"secondary_max_mm": float(res["secondary_max"][j]) * 1e3,
                "primary_max_mm": float(res["primary_max"][j]) * 1e3}
        for e in etas:
            for m in mus:
                row = {**base, "eta": float(e), "mu": float(m), **ride, **defl, "design_index": int(i)}
                if controller.has_gain:
                    en = eq14_from_works(float(res["A_plus"][j]), float(res["A_minus"][j]), float(e), float(m))
                    row.update(E_plus=en.E_plus, E_minus=en.E_minus, W=en.W)
                    if "P_plus" in res:
                        el = electrical_from_works(float(res["P_plus"][j]), float(res["P_minus"][j]), float(m))
                        row.update(W_elec=el.W, E_plus_elec=el.E_plus, E_minus_elec=el.E_minus)
                rows.append(row)
    columns = list(rows[0]) if rows else []
    log_params = [s.split("=", 1)[0].strip() for s in specs if s.rstrip().endswith(":log")]
    return {"params": {n: v.tolist() for n, v in parsed}, "log_params": log_params,
            "simulated_designs": int(len(idx)),
            "rows": rows, "columns": columns, "controller": controller.name, "actuator": "electromechanical" if electromechanical else "ideal",
            "c_eq_moves": "screw_pitch"}
