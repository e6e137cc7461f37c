"""Command-line interface: ``railsusp simulate | modes | track | reproduce ...``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .params import VehicleParams, load_config

SYNTHETIC_NOTE = ("bundled tracks are synthetic stand-ins for the paper's (non-public) measured "
                  "Paddington-Bristol sections; compare ratios and trends, not absolute values")


def _vehicle(args) -> VehicleParams:
    p = load_config(args.config)["vehicle"] if getattr(args, "config", None) else VehicleParams()
    if getattr(args, "speed", None) is not None:
        p = p.replace(speed=args.speed)
    return p


def _emit(obj: dict, as_json: bool, text: str) -> None:
    if as_json:
        json.dump(obj, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(text)


def _track_meta(track) -> dict:
    info = track.info()
    meta = {"name": info["name"], "length_km": info["length_km"], "rms_mm": info["rms_mm"],
            "max_mm": info["max_mm"], "spacing_m": info["spacing_m"], "synthetic": track.synthetic}
    if track.synthetic:
        meta["note"] = SYNTHETIC_NOTE
    return meta


def cmd_simulate(args) -> int:
    from .scenarios import run_case

    p = _vehicle(args)
    from .track import resolve_track

    track = resolve_track(args.track)
    act = load_config(args.config)["actuator"] if args.config else None
    from .switching import SwitchingSettings

    sw = SwitchingSettings(E_ini=args.E_ini, E_th=args.E_th, hysteresis_J=args.hysteresis, ramp_time_s=args.ramp_time,
                           mu=args.mu, eta=args.eta)
    out = run_case(track, p, controller=args.controller, engine=args.engine, rho=args.rho,
                   eta=args.eta, mu=args.mu, actuator=args.actuator, act=act, substeps=args.substeps,
                   voltage_limit=args.voltage_limit, current_limit=args.current_limit, switching=sw)
    out["track"] = _track_meta(track)
    if "_result" in out:
        from .comfort import comfort_indices
        out["comfort"] = comfort_indices(out.pop("_result"))
    r, d = out["ride"], out["deflection"]
    lines = [f"track {track.name} ({out['track']['length_km']:.2f} km, RMS {out['track']['rms_mm']:.2f} mm)"
             f"{' [synthetic stand-in]' if track.synthetic else ''}, controller {args.controller}, "
             f"V = {p.speed:g} m/s, engine {out['engine']}\n",
             f"  RMS y_c  {r['yc']:8.2f}  y_c1 {r['yc1']:8.2f}  y_c2 {r['yc2']:8.2f}  y_ca {r['yca']:8.2f}  mm/s^2\n",
             f"  RMS psi_c {r['psic']:7.2f}  theta_c {r['thetac']:7.2f}  mrad/s^2\n",
             f"  max deflection: secondary {d['secondary_max_mm']:.2f} mm, primary {d['primary_max_mm']:.3f} mm\n"]
    if "energy" in out:
        e = out["energy"]
        lines.append(f"  energy eq (14) (eta {args.eta:g}, mu {args.mu:g}): E+ {e['E_plus']:.2f} J, "
                     f"E- {e['E_minus']:.2f} J, W {e['W']:.2f} J\n")
    if "storage_J" in out:
        lines.append(f"  storage: final {out['final_storage_J']:.2f} J, max {out['max_storage_J']:.2f} J (E_th "
                     f"{args.E_th:g} J)" + (f", {out['switches']} switches ({out['switches_per_minute']:.1f}/min)"
                                            if "switches" in out else "") + "\n")
    if "energy_electrical" in out:
        e, a = out["energy_electrical"], out["actuator"]
        lines.append(f"  electrical energy v_a i_a (mu {args.mu:g}): E+ {e['E_plus']:.2f} J, E- {e['E_minus']:.2f} J, "
                     f"W {e['W']:.2f} J; equivalent eta {100 * a['equivalent_eta']:.1f} %\n")
        lines.append(f"  actuator: c_eq {a['c_eq']:.4g} N s/m, motor speed peak {a['peak_motor_speed_rpm']:.0f} rpm, "
                     f"torque rated (RMS) {a['rms_torque_Nm']:.3f} N m, peak {a['peak_torque_Nm']:.3f} N m, "
                     f"force tracking error {100 * a['force_tracking_error']:.2f} %\n")
        lines.append(f"  closed loop: {out['closed_loop']['states']} states, max Re {out['closed_loop']['max_real_part']:.4f}"
                     f" 1/s, actuator modes {out['closed_loop']['actuator_modes_hz']} Hz\n")
    _emit(out, args.json, "".join(lines))
    return 0


def cmd_modes(args) -> int:
    from .modes import modes_report

    p = _vehicle(args)
    rep = modes_report(p)
    lines = [f"V = {rep['speed_m_s']:g} m/s, max Re(lambda) = {rep['max_real_part']:.4f} 1/s "
             f"({'stable' if rep['stable'] else 'UNSTABLE'}); linear critical speed: "
             + (f"{rep['critical_speed_m_s']:.2f} m/s ({rep['critical_speed_m_s'] * 3.6:.1f} km/h)\n"
                if rep["critical_speed_m_s"] else "none below 500 m/s\n"),
             f"{'f (Hz)':>9} {'f_d (Hz)':>9} {'zeta':>7}  dominant\n"]
    for m in rep["modes"]:
        if m["im"] >= 0:
            lines.append(f"{m['frequency_hz']:9.3f} {m['damped_frequency_hz']:9.3f} {m['damping_ratio']:7.3f}  "
                         f"{m['dominant_body']} ({m['dominant_dof']}, {100 * m['dominant_share']:.0f} %)\n")
    _emit(rep, args.json, "".join(lines))
    return 0


def cmd_track_info(args) -> int:
    from .track import resolve_track

    t = resolve_track(args.file)
    info = t.info()
    info["synthetic"] = t.synthetic
    text = "".join(f"{k}: {v}\n" for k, v in info.items() if k != "provenance")
    text += "".join(f"  {k}: {v}\n" for k, v in info["provenance"].items())
    _emit(info, args.json, text)
    return 0


def _parse_band(s: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in s.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--band expects LMIN:LMAX in metres, got {s!r}") from None
    return a, b


def _parse_envelope(s: str):
    segs = []
    for part in s.split(","):
        try:
            a, b, c = (float(x) for x in part.split(":"))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--envelope expects START:END:LEVEL[,...] (m, m, relative level), got {part!r}") from None
        segs.append((a, b, c))
    return segs


def cmd_track_synth(args) -> int:
    from .track import synthesize_track, write_track

    t = synthesize_track(psd=args.psd, length_m=args.length, spacing_m=args.spacing, rms_mm=args.rms,
                         band_m=args.band, seed=args.seed, name=Path(args.out).stem, envelope=args.envelope,
                         fade_in_m=args.fade_in)
    write_track(args.out, t)
    info = t.info()
    _emit(info, args.json, f"wrote {args.out}: {info['length_km']:.3f} km, RMS {info['rms_mm']:.3f} mm, "
                           f"max {info['max_mm']:.3f} mm\n")
    return 0


def cmd_sensitivity(args) -> int:
    from .sensitivity import sensitivity
    from .track import resolve_track

    p = _vehicle(args)
    track = resolve_track(args.track)
    if args.controller != "lqr":
        raise ValueError("sensitivity: only --controller lqr is differentiated here")
    out = sensitivity(p, track, rho=args.rho, eta=args.eta, mu=args.mu, smooth_width=args.smooth_width)
    out["track"] = _track_meta(track)
    lines = [f"d(output)/d(parameter) on {track.name}{' [synthetic stand-in]' if track.synthetic else ''}"
             f" (ride in mm/s^2 or mrad/s^2, energy in J)\n",
             f"{'':8}" + "".join(f"{k:>13}" for k in out["gradient"]["W"]) + "\n"]
    for o, g in out["gradient"].items():
        lines.append(f"{o:8}" + "".join(f"{v:13.4e}" for v in g.values()) + "\n")
    _emit(out, args.json, "".join(lines))
    return 0


def cmd_spectral(args) -> int:
    import jax.numpy as jnp
    import numpy as np

    from . import spectral
    from .controller import K_O_RHO, design_gain_checked
    from .system import closed_loop_system, passive_system

    p = _vehicle(args)
    band = args.band
    om = spectral.omega_grid(p.speed, band, args.points)
    if args.psd in ("german-low", "german-high") or args.psd.startswith("fra-"):
        St = spectral.track_psd_time(args.psd, om, p.speed, args.rms, band)
        source = args.psd
    else:  # a measured track file: its PSD estimated by Welch
        from .track import resolve_track
        St = spectral.track_psd_time_from_track(resolve_track(args.psd), om, p.speed, args.rms, band)
        source = f"Welch PSD of {args.psd}"
    if args.controller == "lqr":
        rho = tuple(K_O_RHO if args.rho is None else args.rho)
        K, _ = design_gain_checked(p, rho)
        if args.actuator == "electromechanical":
            from .actuator import electromechanical_system

            act = load_config(args.config)["actuator"] if args.config else None
            from .actuator import ActuatorParams
            sysm = electromechanical_system(p, ActuatorParams() if act is None else act, K)
        else:
            sysm = closed_loop_system(p, K)
    else:
        if args.actuator == "electromechanical":
            raise ValueError("spectral: --actuator electromechanical needs --controller lqr")
        sysm = passive_system(p)
    sr = spectral.spectral_ride(sysm, p, St, om)
    out = {"ride": {k: float(sr[k]) * 1e3 for k in ("yc", "yc1", "yc2", "yca", "psic", "thetac")},
           "ride_units": {"yc": "mm/s^2", "yc1": "mm/s^2", "yc2": "mm/s^2", "yca": "mm/s^2",
                          "psic": "mrad/s^2", "thetac": "mrad/s^2"},
           "psd": source, "band_m": list(band), "rms_mm": args.rms, "speed_m_s": float(p.speed),
           "controller": args.controller, "actuator": args.actuator}
    from .comfort import wd
    f, S = spectral.output_psd(sysm, p, St, om, "yc_dd")
    aw = float(np.sqrt(np.trapezoid(np.asarray(S) * np.abs(np.asarray(wd(f))) ** 2, np.asarray(f))))
    out["comfort"] = {"yc_wd_rms_m_s2": aw}
    if args.controller == "lqr":
        e = spectral.expected_energy_rate(sysm, p, St, om, args.eta, args.mu)
        out["energy_rate_W"] = {k: float(v) for k, v in e.items()}
        out["eta"], out["mu"] = args.eta, args.mu
    r = out["ride"]
    text = (f"spectral ({source}, RMS {args.rms} mm, band {band[0]:g}-{band[1]:g} m, V {p.speed:g} m/s, "
            f"{args.controller}): y_ca {r['yca']:.2f} mm/s^2, psi_c {r['psic']:.2f}, theta_c {r['thetac']:.2f} "
            "mrad/s^2" + (f"; expected W {out['energy_rate_W']['W']:.3f} J/s" if "energy_rate_W" in out else "") + "\n")
    _emit(out, args.json, text)
    return 0


def _write_sweep(out_dir, res) -> None:
    from .study import write_csv

    out_dir = Path(out_dir)
    from .fileio import save_json

    save_json(out_dir / "sweep.json", res)
    cols = res["columns"]
    write_csv(out_dir / "sweep.csv", cols, [[r[c] for c in cols] for r in res["rows"]])
    names = [n for n in res["params"] if n not in ("eta", "mu")]
    if len(names) == 1:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from .study import save_figure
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


def cmd_sweep(args) -> int:
    part = None
    if args.coordinator:  # before anything touches the XLA backend
        from .distributed import initialize
        if not args.out:
            raise ValueError("sweep: --coordinator needs --out (a folder every process can write)")
        part = initialize(args.coordinator, args.num_processes, args.process_id)
    from .sweep import run_sweep
    from .track import resolve_track

    p = _vehicle(args)
    track = resolve_track(args.track)
    devices = jax_devices(args.devices)
    res = run_sweep(args.spec, track, p, controller=args.controller, actuator=args.actuator, eta=args.eta,
                    mu=args.mu, chunk=args.chunk, devices=devices, process_slice=part)
    res["track"] = _track_meta(track)
    res["devices"] = len(devices) if devices else 1
    if part is not None:
        from .distributed import merge_parts, write_part
        write_part(args.out, part[0], res)
        if part[0] != 0:
            return 0
        res = merge_parts(args.out, part[1])
    if args.out:
        _write_sweep(args.out, res)
    text = "".join(f"{', '.join(f'{k}={r[k]:.4g}' for k in res['params'])}: y_ca {r['yca']:.2f} mm/s^2"
                   + (f", W {r['W']:.2f} J" if "W" in r else "") + "\n" for r in res["rows"])
    _emit(res, args.json, text)
    return 0


def jax_devices(n):
    if not n or n <= 1:
        return None
    import jax
    devs = jax.local_devices()
    if len(devs) < n:
        raise ValueError(f"--devices {n}: only {len(devs)} local device(s); on CPU set "
                         f"XLA_FLAGS=--xla_force_host_platform_device_count={n}")
    return devs[:n]


def cmd_optimize(args) -> int:
    from .codesign import default_validation, run, summary_text
    from .track import resolve_track

    p = _vehicle(args)
    names = [n.strip() for n in args.tracks.split(",") if n.strip()]
    if not names:
        raise ValueError("--tracks: give at least one track (bundled name or CSV path)")
    tracks = [resolve_track(n) for n in names]
    if args.validate is None:
        vnames = default_validation(names)
    elif args.validate.strip().lower() == "none":
        vnames = []
    else:
        vnames = [n.strip() for n in args.validate.split(",") if n.strip()]
    validate = [resolve_track(n) for n in vnames]
    act = load_config(args.config)["actuator"] if args.config else None
    vary = args.vary

    def progress(e):
        if not args.quiet:
            print(f"  iter {e['iteration']:3d}: objective {e['objective']:.6f}, max violation "
                  f"{e['max_violation']:.2e} ({e['seconds']:.1f} s)", file=sys.stderr, flush=True)

    try:
        res = run(tracks, p, actuator_model=args.actuator, eta=args.eta, mu=args.mu, vary=vary, bounds=args.bounds,
                  objective=args.objective, budget=args.budget, method=args.method, maxiter=args.maxiter,
                  validate=validate, out=args.out, resume=args.resume, progress=progress, actuator=act)
    except KeyboardInterrupt:
        where = f"; resume with --resume --out {args.out}" if args.out else " (no --out: nothing saved)"
        print(f"railsusp: optimize interrupted{where}", file=sys.stderr)
        return 130
    except (RuntimeError, FloatingPointError) as exc:
        print(f"railsusp: error: {exc}", file=sys.stderr)
        return 3
    for t in tracks:
        res["per_track"][t.name]["track"] = _track_meta(t)
    _emit(res, args.json, summary_text(res))
    return 0


def cmd_reproduce(args) -> int:
    from .reproduce import main as reproduce_main

    return reproduce_main(out=args.out, quick=args.quick, only=args.only)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="railsusp", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate the vehicle over a track and print ride indices")
    s.add_argument("--track", required=True, help="bundled name (section1..3) or CSV path")
    s.add_argument("--controller", default="passive", choices=["passive", "lqr", "switching"],
                   help="passive (scenario C), lqr = K_o (B), switching = eq (18) K_o/K_p (A)")
    s.add_argument("--E-ini", dest="E_ini", type=float, default=-50.0, help="initial storage level (J)")
    s.add_argument("--E-th", dest="E_th", type=float, default=-50.0, help="switching threshold (J)")
    s.add_argument("--hysteresis", type=float, default=1.0, help="hysteresis band (J)")
    s.add_argument("--ramp-time", type=float, default=0.5, help="lambda_s ramp time (s)")
    s.add_argument("--speed", type=float, help="vehicle speed V (m/s); default Table V (50)")
    s.add_argument("--config", help="TOML file with a [vehicle] table")
    s.add_argument("--engine", default="auto", choices=["auto", "foh", "diffrax"])
    s.add_argument("--rho", type=float, nargs=4, metavar=("R1", "R2", "R3", "R4"),
                   help="LQR weights rho1..rho4 (default K_o: 0.01 0.4 0.01 4e-11)")
    s.add_argument("--eta", type=float, default=0.35, help="actuator loss coefficient eta (eq 14)")
    s.add_argument("--mu", type=float, default=0.0, help="storage loss coefficient mu (eq 14)")
    s.add_argument("--actuator", default="ideal", choices=["ideal", "electromechanical"],
                   help="ideal force (U = -Kx) or DC motor + ball screw with PI force loop (eq 15)")
    s.add_argument("--voltage-limit", type=float, default=None, help="motor voltage limit (V), nonlinear option")
    s.add_argument("--current-limit", type=float, default=None, help="motor current limit (A), nonlinear option")
    s.add_argument("--substeps", type=int, default=None,
                   help="refine the 0.25 m track grid (default 1 ideal, 4 electromechanical)")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_simulate)

    m = sub.add_parser("modes", help="eigenvalues, damping, dominant body and critical speed")
    m.add_argument("--speed", type=float)
    m.add_argument("--config")
    m.add_argument("--json", action="store_true")
    m.set_defaults(func=cmd_modes)

    t = sub.add_parser("track", help="track files: info, synth")
    tsub = t.add_subparsers(dest="track_command", required=True)
    ti = tsub.add_parser("info", help="length, RMS, max and provenance of a track")
    ti.add_argument("file")
    ti.add_argument("--json", action="store_true")
    ti.set_defaults(func=cmd_track_info)
    ts = tsub.add_parser("synth", help="synthesise a track from a standard spectrum")
    ts.add_argument("--psd", default="german-low", help="german-low|german-high|fra-1..fra-6")
    ts.add_argument("--length", type=float, default=2500.0, help="length (m)")
    ts.add_argument("--spacing", type=float, default=0.25, help="sample spacing (m)")
    ts.add_argument("--rms", type=float, default=1.0, help="target RMS (mm)")
    ts.add_argument("--band", type=_parse_band, default=(3.0, 70.0), help="wavelength band LMIN:LMAX (m)")
    ts.add_argument("--seed", type=int, default=0)
    ts.add_argument("--fade-in", type=float, default=50.0, help="raised-cosine fade-in length (m)")
    ts.add_argument("--envelope", type=_parse_envelope, default=None,
                    help="relative level segments START:END:LEVEL,... (m)")
    ts.add_argument("--out", required=True)
    ts.add_argument("--json", action="store_true")
    ts.set_defaults(func=cmd_track_synth)

    g = sub.add_parser("sensitivity", help="exact gradients of ride and energy w.r.t. rho, eta, mu, speed")
    g.add_argument("--track", required=True)
    g.add_argument("--controller", default="lqr", choices=["lqr"])
    g.add_argument("--rho", type=float, nargs=4, metavar=("R1", "R2", "R3", "R4"))
    g.add_argument("--eta", type=float, default=0.35)
    g.add_argument("--mu", type=float, default=0.0)
    g.add_argument("--speed", type=float)
    g.add_argument("--config")
    g.add_argument("--smooth-width", type=float, default=None,
                   help="softplus width (W) for the smoothed |.| of eq (14); default exact")
    g.add_argument("--json", action="store_true")
    g.set_defaults(func=cmd_sensitivity)

    sp = sub.add_parser("spectral", help="frequency-domain ride and expected energy for a track PSD")
    sp.add_argument("--psd", default="german-low", help="german-low|german-high|fra-1..fra-6 or a track FILE")
    sp.add_argument("--rms", type=float, default=1.0, help="track RMS within the band (mm)")
    sp.add_argument("--band", type=_parse_band, default=(3.0, 70.0), help="wavelength band LMIN:LMAX (m)")
    sp.add_argument("--controller", default="passive", choices=["passive", "lqr"])
    sp.add_argument("--rho", type=float, nargs=4)
    sp.add_argument("--actuator", default="ideal", choices=["ideal", "electromechanical"],
                    help="electromechanical: the 46-state linear loop (eq 14 energy from f_act, zdot)")
    sp.add_argument("--eta", type=float, default=0.35)
    sp.add_argument("--mu", type=float, default=0.0)
    sp.add_argument("--speed", type=float)
    sp.add_argument("--config")
    sp.add_argument("--points", type=int, default=4000, help="frequency points")
    sp.add_argument("--json", action="store_true")
    sp.set_defaults(func=cmd_spectral)

    w = sub.add_parser("sweep", help="batched sweeps PARAM=START:STOP:COUNT[:log] (gridded)")
    w.add_argument("spec", nargs="+", help="e.g. rho4=1e-11:1e-10:8:log eta=0.2:0.4:5")
    w.add_argument("--track", required=True)
    w.add_argument("--controller", default="lqr", choices=["passive", "lqr"])
    w.add_argument("--actuator", default="ideal", choices=["ideal", "electromechanical"])
    w.add_argument("--eta", type=float, default=0.35)
    w.add_argument("--mu", type=float, default=0.0)
    w.add_argument("--speed", type=float)
    w.add_argument("--config")
    w.add_argument("--chunk", type=int, default=16, help="designs per compiled batch (memory bound)")
    w.add_argument("--devices", type=int, default=None, help="shard each batch over this many local devices")
    w.add_argument("--coordinator", help="host:port of the jax.distributed coordinator (multi-process)")
    w.add_argument("--num-processes", type=int, default=1)
    w.add_argument("--process-id", type=int, default=0)
    w.add_argument("--out", help="folder for sweep.json, sweep.csv, sweep.png")
    w.add_argument("--json", action="store_true")
    w.set_defaults(func=cmd_sweep)

    o = sub.add_parser("optimize", help="constrained co-design: best ride at W <= 0 over gains and actuator")
    o.add_argument("--tracks", default="section1", help="comma-separated bundled names or CSV paths")
    o.add_argument("--actuator", default="ideal", choices=["ideal", "eq17", "electromechanical"],
                   help="ideal (eq 14 with eta, mu), eq17 (ideal force, copper losses f^2/c_eq), electromechanical")
    o.add_argument("--eta", type=float, default=0.35, help="actuator loss coefficient eta (ideal actuator)")
    o.add_argument("--mu", type=float, default=0.0, help="storage loss coefficient mu")
    o.add_argument("--vary", default="rho",
                   help="free design variables: rho (rho1..rho4), rho13 (rho1 = rho3), rho1..rho4, k_t, n, r_arm, "
                        "K_p, K_i, c_eq, pi (K_p,K_i), actuator (k_t,n,r_arm)")
    o.add_argument("--bounds", default=None, help="NAME=LO:HI,... (raw units) overriding the default bounds")
    o.add_argument("--objective", default="yca", help="ride index or weighted sum, e.g. yca or yca:1,psic:0.5")
    o.add_argument("--budget", type=float, default=0.0, help="energy budget: W <= BUDGET J on every track")
    o.add_argument("--method", default="SLSQP", choices=["SLSQP", "trust-constr", "auglag"])
    o.add_argument("--maxiter", type=int, default=200)
    o.add_argument("--validate", default=None,
                   help="tracks not used in the optimisation to check the optimum on (default: the other bundled "
                        "tracks; 'none' to skip)")
    o.add_argument("--speed", type=float)
    o.add_argument("--config", help="TOML with [vehicle] and [actuator] tables")
    o.add_argument("--out", help="folder for optimize.json, checkpoint.json, history.csv, convergence.png")
    o.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.json")
    o.add_argument("--quiet", action="store_true", help="no per-iteration progress on stderr")
    o.add_argument("--json", action="store_true")
    o.set_defaults(func=cmd_optimize)

    r = sub.add_parser("reproduce", help="regenerate the paper's tables and figures")
    r.add_argument("--out", default="reproduce_out")
    r.add_argument("--quick", action="store_true", help="reduced version (under a minute)")
    r.add_argument("--only", nargs="*", help="run only these experiments")
    r.set_defaults(func=cmd_reproduce)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from .cache import enable_compilation_cache

    enable_compilation_cache()
    try:
        return args.func(args)
    except (ValueError, KeyError, FileNotFoundError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"railsusp: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
