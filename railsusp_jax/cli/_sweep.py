"""``railsusp sweep``: batched gridded sweeps PARAM=START:STOP:COUNT[:log], on one or several
devices or processes."""

from __future__ import annotations

from pathlib import Path

import jax

from .._outdir import check_folder, output_folder
from ..control import CONTROLLERS
from ..model import ActuatorParams
from ..studies import _distributed, run_sweep, save_figure, save_json, write_csv
from ..studies._sweep import sweepable
from ..track import resolve_track
from ._common import (INPUTS_KEY, actuator, emit, energy_parent, inputs_echo, json_parent, positive_int,
                      track_meta, vehicle, vehicle_parent)


def _params_help() -> str:
    """The sweepable parameters with their units, for --help (argparse's % escaped)."""
    em = sweepable(True)
    ideal = sweepable(False)
    one = lambda names: ", ".join(f"{k} ({em[k]})" if em[k] != "-" else k for k in names)  # noqa: E731
    return ("PARAM=START:STOP:COUNT[:log] (SI); e.g. rho4=1e-11:1e-10:8:log eta=0.2:0.4:5. PARAM is one of: "
            f"{one(ideal)}; with --actuator electromechanical also {one(k for k in em if k not in ideal)} (c_eq "
            "moves the screw pitch)").replace("%", "%%")
from ._track import add_max_memory, max_memory_of, memory_in_options


def add_parser(sub):
    w = sub.add_parser("sweep", help="batched sweeps PARAM=START:STOP:COUNT[:log] (gridded)",
                       parents=[vehicle_parent(), energy_parent(), json_parent()])
    w.add_argument("spec", nargs="+", metavar="PARAM=START:STOP:COUNT[:log]", help=_params_help())
    w.add_argument("--track", required=True)
    w.add_argument("--controller", default="lqr", choices=["passive", "lqr"])
    w.add_argument("--actuator", default="ideal", choices=["ideal", "electromechanical"])
    w.add_argument("--chunk", type=positive_int, default=16, help="designs per compiled batch (memory bound)")
    w.add_argument("--devices", type=positive_int, default=None, help="shard each batch over this many local devices")
    w.add_argument("--coordinator", help="host:port of the jax.distributed coordinator (multi-process)")
    w.add_argument("--num-processes", type=positive_int, default=1)
    w.add_argument("--process-id", type=int, default=0)
    w.add_argument("--out", help="folder for sweep.json, sweep.csv, sweep.png")
    add_max_memory(w)
    w.add_argument("--force", action="store_true",
                   help="replace an earlier sweep in --out (only once the new one finishes)")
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


#: the files of a sweep's --out folder (part-*.json: a multi-process sweep's parts)
SWEEP_FILES = ("sweep.json", "sweep.csv", "sweep.png", "part-*.json")


def run(args) -> int:
    """One sweep; --out is locked for the run and an earlier sweep there refused unless --force. A
    multi-process sweep: every process checks the folder before connecting, process 0 locks it and
    clears old parts under --force (its parts are written in place, not staged)."""
    if args.coordinator and not args.out:
        raise ValueError("sweep: --coordinator needs --out (a folder every process can write)")
    lead = not args.coordinator or args.process_id == 0
    rule = dict(entries=SWEEP_FILES, what="sweep", force=args.force, finished="sweep.json")
    if args.out and not lead:
        check_folder(args.out, **rule)
    with output_folder(args.out if lead else None, stage=not args.coordinator, **rule) as where:
        if args.coordinator and where is not None:
            for f in sorted(where.glob("part-*.json")):  # only left here under --force
                f.unlink()
        res = _run(args, args.out if where is None else where)
    if res is not None:  # after the files are in place
        text = "".join(f"{', '.join(f'{k}={r[k]:.4g}' for k in res['params'])}: y_ca {r['yca']:.2f} mm/s^2"
                       + (f", W {r['W']:.2f} J" if "W" in r else "") + "\n" for r in res["rows"])
        emit(res, args.json, text)
    return 0


def _run(args, out) -> dict | None:
    """The sweep's result, written into ``out`` (None in a multi-process sweep's other processes)."""
    part = None
    if args.coordinator:  # before anything touches the XLA backend
        part = _distributed.initialize(args.coordinator, args.num_processes, args.process_id)
    p = vehicle(args)
    track = resolve_track(args.track)
    devices = jax_devices(args.devices)
    with memory_in_options():
        res = run_sweep(args.spec, track, p, controller=CONTROLLERS[args.controller](),
                        electromechanical=args.actuator == "electromechanical", eta=args.eta, mu=args.mu,
                        chunk=args.chunk, devices=devices, process_slice=part, max_memory=max_memory_of(args))
    res["track"] = track_meta(track)
    res["devices"] = len(devices) if devices else 1
    em = args.actuator == "electromechanical"
    res[INPUTS_KEY] = inputs_echo(args, p=p, act=(actuator(args) or ActuatorParams()) if em else (
        "passive" if args.controller == "passive" else "ideal"), rho=None if args.controller == "lqr" else False,
        tracks=[track], eta=args.eta, mu=args.mu, note="the swept parameters override these values (K: K_o's gain "
                                                        "at the unswept vehicle)")
    if part is not None:
        _distributed.write_part(out, part[0], res)
        if part[0] != 0:
            return None
        res = _distributed.merge_parts(out, part[1])
    if out:
        write_sweep(out, res)
    return res
