"""``railsusp sweep``: batched gridded sweeps PARAM=START:STOP:COUNT[:log], on one or several
devices or processes."""

from __future__ import annotations

from pathlib import Path

import jax

from ..control import CONTROLLERS
from ..studies import _distributed, run_sweep, save_figure, save_json, write_csv
from ..track import resolve_track
from ._common import (emit, energy_parent, json_parent, positive_int, track_meta, vehicle, vehicle_parent)


def add_parser(sub):
    w = sub.add_parser("sweep", help="batched sweeps PARAM=START:STOP:COUNT[:log] (gridded)",
                       parents=[vehicle_parent(), energy_parent(), json_parent()])
    w.add_argument("spec", nargs="+", help="e.g. rho4=1e-11:1e-10:8:log eta=0.2:0.4:5")
    w.add_argument("--track", required=True)
    w.add_argument("--controller", default="lqr", choices=["passive", "lqr"])
    w.add_argument("--actuator", default="ideal", choices=["ideal", "electromechanical"])
    w.add_argument("--chunk", type=positive_int, default=16, help="designs per compiled batch (memory bound)")
    w.add_argument("--devices", type=positive_int, default=None, help="shard each batch over this many local devices")
    w.add_argument("--coordinator", help="host:port of the jax.distributed coordinator (multi-process)")
    w.add_argument("--num-processes", type=positive_int, default=1)
    w.add_argument("--process-id", type=int, default=0)
    w.add_argument("--out", help="folder for sweep.json, sweep.csv, sweep.png")
    w.set_defaults(func=run)


def _plot(out_dir: Path, res: dict) -> None:
    names = [n for n in res["params"] if n not in ("eta", "mu")]
    if len(names) != 1:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = names[0]
    first = [r for r in res["rows"] if r["eta"] == res["rows"][0]["eta"] and r["mu"] == res["rows"][0]["mu"]]
    x = [r[n] for r in first]
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    ax.plot(x, [r["yca"] for r in first], "b-o", ms=3, label="RMS y_ca")
    ax.set_xlabel(n)
    ax.set_ylabel("RMS y_ca (mm/s$^2$)", color="b")
    if n in res.get("log_params", []):
        ax.set_xscale("log")
    if "W" in first[0]:
        ax2 = ax.twinx()
        key = "W_elec" if "W_elec" in first[0] else "W"
        ax2.plot(x, [r[key] for r in first], "r-s", ms=3, label=f"{key} (J)")
        ax2.axhline(0, color="r", lw=0.6, ls=":")
        ax2.set_ylabel(f"{key} (J), eta {first[0]['eta']:g}, mu {first[0]['mu']:g}", color="r")
    tr = res.get("track", {})
    ax.set_title(f"sweep of {n} on {tr.get('name', '')}" + (" (synthetic stand-in)" if tr.get("synthetic") else ""))
    save_figure(fig, out_dir / "sweep.png")
    plt.close(fig)


def write_sweep(out_dir, res) -> None:
    out_dir = Path(out_dir)
    save_json(out_dir / "sweep.json", res)
    cols = res["columns"]
    write_csv(out_dir / "sweep.csv", cols, [[r[c] for c in cols] for r in res["rows"]])
    _plot(out_dir, res)


def jax_devices(n):
    if not n or n <= 1:
        return None
    devs = jax.local_devices()
    if len(devs) < n:
        raise ValueError(f"--devices {n}: only {len(devs)} local device(s); on CPU set "
                         f"XLA_FLAGS=--xla_force_host_platform_device_count={n}")
    return devs[:n]


def run(args) -> int:
    part = None
    if args.coordinator:  # before anything touches the XLA backend
        if not args.out:
            raise ValueError("sweep: --coordinator needs --out (a folder every process can write)")
        part = _distributed.initialize(args.coordinator, args.num_processes, args.process_id)
    p = vehicle(args)
    track = resolve_track(args.track)
    devices = jax_devices(args.devices)
    res = run_sweep(args.spec, track, p, controller=CONTROLLERS[args.controller](),
                    electromechanical=args.actuator == "electromechanical", eta=args.eta,
                    mu=args.mu, chunk=args.chunk, devices=devices, process_slice=part)
    res["track"] = track_meta(track)
    res["devices"] = len(devices) if devices else 1
    if part is not None:
        _distributed.write_part(args.out, part[0], res)
        if part[0] != 0:
            return 0
        res = _distributed.merge_parts(args.out, part[1])
    if args.out:
        write_sweep(args.out, res)
    text = "".join(f"{', '.join(f'{k}={r[k]:.4g}' for k in res['params'])}: y_ca {r['yca']:.2f} mm/s^2"
                   + (f", W {r['W']:.2f} J" if "W" in r else "") + "\n" for r in res["rows"])
    emit(res, args.json, text)
    return 0
