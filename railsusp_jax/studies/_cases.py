"""The named simulation cases of the CLI and Section VI: scenarios A (eq 18 switching),
B (K_o alone) and C (passive), with the ideal or the electromechanical actuator.

:func:`run_case` returns a typed :class:`CaseResult`; :func:`case_json` turns it into the
JSON of ``railsusp simulate --json`` (paper units). Every case goes through the one
closed-loop path (:func:`railsusp_jax.control.build_system`) and a compiled run.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..control import (LQR, AbstractController, Passive, K_FRUGAL_RHO, OutputWeights, SwitchingSettings, build_system, check_riccati, lqr_weights,
                       switching_system)
from ..metrics import (DEFAULT_SUBSTEPS, LONG_SAMPLES, RAD_S_TO_RPM, RIDE_UNITS, ActuatorDuty, Deflections,
                       EnergyFlows, RideIndices, Works, actuator_duty, critical_speed, deflections, electrical_energy,
                       electrical_energy_history, electrical_from_works, energy, energy_history, eq14_from_works,
                       equivalent_eta, long_run_summary, mechanical_works, ride, storage_report)
from .._errors import NumericalError, UnstableSystemError
from .._programs import Program
from ..model import ActuatorParams, VehicleParams
from ..simulate import Simulation, diffrax_simulator, simulate
from ..simulate._engines import require_covers_vehicle as _require_covers
from ..track import Track


@dataclasses.dataclass(frozen=True)
class CaseResult:
    """One simulated case: the run, its ride and deflections, energies (J) and metadata.

    ``energy`` is eq (14) (for the electromechanical actuator the estimate from f_act and
    zdot), ``electrical`` the electrical energy int v_a i_a, ``storage`` the storage
    level W(t) = E_ini + consumed energy as (t, W) and, for switching, ``blend`` lambda_s(t)."""

    controller: AbstractController
    actuator: str  #: the JSON actuator_model: "ideal" or "electromechanical"
    sim: Simulation | None  #: None for a long track run in chunks (metrics.long_run_summary)
    ride: RideIndices
    deflections: Deflections
    speed: float
    engine: str
    substeps: int = 1
    weights: OutputWeights | None = None
    eta: float | None = None
    mu: float | None = None
    energy: EnergyFlows | None = None
    electrical: EnergyFlows | None = None
    duty: ActuatorDuty | None = None
    actuator_params: ActuatorParams | None = None
    storage: tuple | None = None
    blend: np.ndarray | None = None
    settings: SwitchingSettings | None = None
    weights_frugal: OutputWeights | None = None
    closed_loop: dict = dataclasses.field(default_factory=dict)
    limits: dict | None = None
    works: Works | None = None
    equivalent_eta: float | None = None


def _passive_case(p, track, *, engine):
    """One compiled program: the passive run, its ride and deflections, and A (for the stability check)."""
    system = build_system(p, Passive())[0]
    sim = simulate(system, track, engine=engine, check=False)  # A is returned and checked on the host
    return sim, ride(sim), deflections(sim), system.A


def _lqr_case(p, track, weights, actuator, voltage_limit, current_limit, eta, mu, *, substeps, engine):
    """One compiled program per case: build the loop (one Riccati solve), run it, and every metric
    the case reports (ride, deflections, works, energy and its history, actuator duty)."""
    system, sol = build_system(p, LQR(), weights, actuator, voltage_limit=voltage_limit, current_limit=current_limit)
    em, limited = actuator is not None, hasattr(system, "lin")  # limited: the saturated (nonlinear) loop
    A = system.lin.A if limited else system.A
    simulator = diffrax_simulator(rtol=1e-8, atol=1e-10) if limited else None
    sim = simulate(system, track, engine="auto" if limited else engine, substeps=substeps, simulator=simulator,
                   check=False)  # A is returned and checked on the host
    out = dict(sim=sim, S=sol.S, A=A, riccati=lqr_weights(sol.plant, sol.weights), ride=ride(sim),
               deflections=deflections(sim), t=sim.t)
    if em:
        works = mechanical_works(sim)
        elec = electrical_energy(sim, mu)
        out.update(works=works, energy=eq14_from_works(works.plus, works.minus, eta, mu), electrical=elec,
                   duty=actuator_duty(sim, actuator), W_t=electrical_energy_history(sim, mu),
                   equivalent_eta=equivalent_eta(elec.W, works.plus, works.minus, mu))
    else:
        out.update(energy=energy(sim, eta, mu), W_t=energy_history(sim, eta, mu))
    return out


def _switching_case_run(system, track, *, substeps):
    sim = simulate(system, track, substeps=substeps, simulator=diffrax_simulator(rtol=1e-8, atol=1e-10), check=False)
    return sim, ride(sim), deflections(sim), sim.t, jnp.all(jnp.isfinite(sim.y))


_PASSIVE = Program("passive_case", _passive_case)
_LQR = Program("lqr_case", _lqr_case)
_SWITCHING = Program("switching_case", _switching_case_run)


def _check_finite(sim: Simulation, what: str) -> None:
    if not np.all(np.isfinite(np.asarray(sim.y))):
        raise NumericalError(f"{what} produced non-finite values (unstable loop or solver failure)")


def require_covers_vehicle(track: Track, p: VehicleParams) -> None:
    """Refuse a track on which the last wheelset never runs (the ride of such a run means nothing; the rule of
    :func:`railsusp_jax.simulate.simulate`, checked before anything is compiled)."""
    _require_covers(track, float(np.max(np.asarray(p.wheelset_offsets))))


def run_case(track: Track, p: VehicleParams, controller: AbstractController | None = None, engine: str = "auto",
             rho=None, eta: float = 0.35, mu: float = 0.0, act: ActuatorParams | None = None,
             substeps: int | None = None, voltage_limit=None, current_limit=None,
             switching: SwitchingSettings | None = None, rho_frugal=None) -> CaseResult:
    """Simulate one case. Scenarios of Section VI: A = :class:`~railsusp_jax.control.Switching`,
    B = :class:`~railsusp_jax.control.LQR` (K_o only, with its storage history), C =
    :class:`~railsusp_jax.control.Passive`; A' = :class:`~railsusp_jax.control.Guarded` (eq 18 with the
    energy guard). ``act``: the electromechanical actuator (None: the ideal one)."""
    controller = Passive() if controller is None else controller
    if not isinstance(controller, AbstractController):
        raise ValueError(f"controller: expected a controller object (Passive(), LQR(), ...), got {controller!r}")
    em = act is not None
    require_covers_vehicle(track, p)
    settings = SwitchingSettings() if switching is None else switching
    eng = "foh" if engine == "auto" else engine
    sub = (DEFAULT_SUBSTEPS if em else 1) if substeps is None else substeps
    n_samples = (len(track.distance) - 1) * (sub if controller.has_gain else 1) + 1
    if n_samples > LONG_SAMPLES:
        if controller.switching or voltage_limit is not None or current_limit is not None or eng == "diffrax":
            raise ValueError(f"track {track.name!r}: {n_samples} samples; the diffrax engine (switching, limits) "
                             f"keeps the whole run in memory and takes at most {LONG_SAMPLES}: crop the track "
                             "(Track.crop) or use the FOH cases (passive, lqr) that run long tracks in chunks")
        return _long_case(track, p, controller, rho, eta, mu, act, sub, settings)
    if not controller.has_gain:
        if em:
            raise ValueError("actuator: the electromechanical actuator needs an LQR, switching or guarded controller")
        sim, r, d, A = _PASSIVE(p, track, engine=engine)
        _require_passive_stable(A, p)
        _check_finite(sim, "the passive simulation")
        return CaseResult(controller, "ideal", sim, r, d, float(p.speed), eng)
    w = OutputWeights.of(rho)
    if controller.switching:
        return _switching_case(track, p, act, settings, w, OutputWeights.of(rho_frugal) if rho_frugal is not None
                               else None, 1 if substeps is None else substeps, controller)
    limited = voltage_limit is not None or current_limit is not None
    if limited and not em:
        raise ValueError("voltage_limit: voltage and current limits need the electromechanical actuator")
    o = _LQR(p, track, w, act, voltage_limit, current_limit, eta, mu, substeps=sub, engine=engine)
    sim = o["sim"]
    # host-side Riccati diagnostics of the one solve (raises RiccatiError on a bad one)
    diag = check_riccati(*o["riccati"], o["S"])
    eig = _require_stable(o["A"], f"the {'electromechanical ' if em else ''}closed loop", p)
    _check_finite(sim, "the closed-loop simulation")
    cl = {"max_real_part": float(np.max(eig.real)), "riccati_residual": diag["residual"]}
    t = sim.valid(np.asarray(o["t"]))
    W_t = sim.valid(np.asarray(o["W_t"]))
    if not em:
        return CaseResult(controller, "ideal", sim, o["ride"], o["deflections"], float(p.speed), eng, sub, w, eta, mu,
                          energy=o["energy"], storage=(t, settings.E_ini + W_t), settings=settings, closed_loop=cl)
    cl.update(_actuator_modes(eig), note="eigenvalues of the unsaturated (linear) loop" if limited else "linear loop")
    return CaseResult(controller, "electromechanical", sim, o["ride"], o["deflections"], float(p.speed),
                      "diffrax" if limited else "foh", sub, w, eta, mu, energy=o["energy"], electrical=o["electrical"],
                      duty=o["duty"], actuator_params=act, storage=(t, settings.E_ini + W_t), settings=settings,
                      closed_loop=cl, limits={"voltage_V": voltage_limit, "current_A": current_limit},
                      works=o["works"], equivalent_eta=float(o["equivalent_eta"]))


def _require_passive_stable(A, p) -> np.ndarray:
    """Eigenvalues of the passive vehicle's A; an unstable vehicle is refused with its critical speed."""
    vc = critical_speed(p) if np.max(np.linalg.eigvals(np.asarray(A)).real) >= 0 else None
    hint = (f"its linear critical speed is {vc:.1f} m/s; use a lower speed" if vc is not None
            else "its critical speed is outside 5-500 m/s")
    return _require_stable(A, "the passive vehicle", p, hint)


def _require_stable(A, what: str, p, hint: str | None = None) -> np.ndarray:
    """Eigenvalues of A; an unstable vehicle or loop is refused."""
    eig = np.linalg.eigvals(np.asarray(A))
    if np.max(eig.real) >= 0:
        if hint is None:
            hint = "check the weights" + (", PI gains and actuator parameters" if what.startswith("the electro") else "")
        raise UnstableSystemError(f"{what} is unstable at V = {float(p.speed):g} m/s (max Re = "
                                  f"{np.max(eig.real):.4g} 1/s): {hint}; the run would mean nothing")
    return eig


def _actuator_modes(eig) -> dict:
    """State count and the lightly damped actuator modes (|Im| > 100 Hz) of an electromechanical loop."""
    osc = eig[np.abs(eig.imag) > 2 * np.pi * 100]
    return {"states": int(eig.size), "actuator_modes_hz": sorted({round(float(abs(z.imag)) / (2 * np.pi), 1)
                                                                  for z in osc})}


def _long_case(track, p, controller, rho, eta, mu, act, substeps, settings) -> CaseResult:
    """A case on a track too long to keep the run in memory: metrics.long_run_summary (chunks, state
    carried across); ``sim`` is None and the storage history has one point per chunk."""
    em = act is not None
    if not controller.has_gain:
        if em:
            raise ValueError("actuator: the electromechanical actuator needs an LQR, switching or guarded controller")
        system, sol = build_system(p, Passive())
        _require_passive_stable(system.A, p)
        s = long_run_summary(system, track, substeps=1)
        return CaseResult(controller, "ideal", None, s.ride, s.deflections, float(p.speed), "foh-chunked")
    w = OutputWeights.of(rho)
    system, sol = build_system(p, LQR(), w, act)
    diag = check_riccati(*lqr_weights(sol.plant, sol.weights), sol.S)
    eig = _require_stable(system.A, f"the {'electromechanical ' if em else ''}closed loop", p)
    s = long_run_summary(system, track, substeps=substeps, actuator=act)
    for v in (s.ride.yca, s.works.plus, s.works.minus):
        if not np.isfinite(float(v)):
            raise NumericalError("the long run produced non-finite values")
    wc = np.asarray(s.works_chunks)
    t = np.concatenate([[0.0], np.asarray(s.t_chunks)])
    cl = {"max_real_part": float(np.max(eig.real)), "riccati_residual": diag["residual"]}
    if not em:
        W_t = np.concatenate([[0.0], np.asarray(eq14_from_works(wc[:, 0], wc[:, 1], eta, mu).W)])
        return CaseResult(controller, "ideal", None, s.ride, s.deflections, float(p.speed), "foh-chunked", substeps, w,
                          eta, mu, energy=eq14_from_works(s.works.plus, s.works.minus, eta, mu),
                          storage=(t, settings.E_ini + W_t), settings=settings, closed_loop=cl, works=s.works)
    W_t = np.concatenate([[0.0], np.asarray(electrical_from_works(wc[:, 2], wc[:, 3], mu).W)])
    cl.update(_actuator_modes(eig), note="linear loop")
    elec = electrical_from_works(s.electrical.plus, s.electrical.minus, mu)
    return CaseResult(controller, "electromechanical", None, s.ride, s.deflections, float(p.speed), "foh-chunked", substeps,
                      w, eta, mu, energy=eq14_from_works(s.works.plus, s.works.minus, eta, mu), electrical=elec,
                      duty=s.duty, actuator_params=act, storage=(t, settings.E_ini + W_t), settings=settings,
                      closed_loop=cl, limits={"voltage_V": None, "current_A": None}, works=s.works,
                      equivalent_eta=float(equivalent_eta(elec.W, s.works.plus, s.works.minus, mu)))


def _switching_case(track, p, act, settings, w_o, w_f, substeps, controller) -> CaseResult:
    # the storage is an ODE state (exact quadrature): no substeps needed for the energy; the adaptive
    # solver resolves the 200-300 Hz actuator modes between the 5 ms samples itself
    guarded = controller.guarded
    system = switching_system(p, w_o, w_f, settings, act, guarded=guarded)
    sim, r, d, t, finite = _SWITCHING(system, track, substeps=substeps)
    if not bool(finite):
        raise NumericalError(f"the {'guarded' if guarded else 'switching'} simulation produced non-finite values "
                             "(unstable loop or solver failure)")
    t = np.asarray(t)
    return CaseResult(controller, "electromechanical" if act is not None else "ideal", sim, r, d, float(p.speed), "diffrax", substeps, w_o, settings.eta, settings.mu,
                      actuator_params=act, storage=(t, np.asarray(sim["storage_J"])),
                      blend=np.asarray(sim["lambda_s"]), settings=settings,
                      weights_frugal=OutputWeights.of(K_FRUGAL_RHO if w_f is None else w_f))


def case_json(r: CaseResult) -> dict:
    """The JSON of ``railsusp simulate --json`` (paper units: mm/s^2, mrad/s^2, mm, J)."""
    out = {"ride": r.ride.paper_units(), "ride_units": dict(RIDE_UNITS), "deflection": r.deflections.paper_units()}
    if not r.controller.has_gain:
        out.update(controller=r.controller.name, engine=r.engine, speed_m_s=r.speed)
        return out
    if r.controller.switching:
        s = r.settings
        out.update(storage_report(r.storage[0], r.storage[1], r.blend, s.E_th))
        if r.controller.guarded:
            g = np.asarray(r.sim["guard_level"])
            out["guard"] = {"margin_J": float(s.guard_margin_J), "width_J": float(s.guard_width_J),
                            "ceiling_J": float(s.E_th + s.guard_margin_J), "time_share_active": float(np.mean(g > 0.5)),
                            "max_rise_above_E_th_J": float(np.max(r.storage[1]) - s.E_th)}
        out.update({"controller": r.controller.name, "scenario": "A'" if r.controller.guarded else "A", "actuator_model": r.actuator, "engine": "diffrax",
                    "substeps": r.substeps, "speed_m_s": r.speed,
                    "settings": {k: None if getattr(s, k) is None else float(getattr(s, k))
                                 for k in SwitchingSettings.__dataclass_fields__},
                    "rho_o": list(r.weights.to_dict().values()), "rho_p": list(r.weights_frugal.to_dict().values())})
        return out
    rho = r.weights.to_dict()
    if r.actuator_params is None:
        out["energy"] = {**r.energy.to_dict(), "law": "eq (14)", "eta": r.eta, "mu": r.mu}
        out.update({"controller": "lqr", "engine": r.engine, "speed_m_s": r.speed, "rho": rho, "eta": r.eta,
                    "mu": r.mu, "closed_loop": dict(r.closed_loop)})
    else:
        d, a = r.duty, r.actuator_params
        out["energy_electrical"] = r.electrical.to_dict()
        out["energy"] = {**r.energy.to_dict(), "law": "eq (14) estimate from f_act and zdot of this run, at the "
                         "eta given (--eta), not the actuator's own losses", "eta": r.eta, "mu": r.mu,
                         "note": "eq (14) estimate from f_act and zdot of this run; the actuator's W is "
                                 "energy_electrical.W"}
        out["energy_electrical"]["law"] = "int v_a i_a (the motors' electrical energy), storage loss mu"
        out["energy_electrical"]["mu"] = r.mu
        n = float(a.screw_pitch)
        limit_rpm = 3000.0
        out["actuator"] = {
            "c_eq": float(a.c_eq),
            "peak_motor_speed_rpm": float(d.peak_motor_speed) * RAD_S_TO_RPM,
            "rms_motor_speed_rpm": float(d.rms_motor_speed) * RAD_S_TO_RPM,
            "rms_torque_Nm": float(d.rms_torque), "peak_torque_Nm": float(d.peak_torque),
            "rated_torque_Nm": float(d.rms_torque),
            "rms_current_A": float(d.rms_current), "peak_current_A": float(d.peak_current),
            "rms_voltage_V": float(d.rms_voltage), "peak_voltage_V": float(d.peak_voltage),
            "rms_force_N": float(d.rms_force), "peak_force_N": float(d.peak_force),
            "stroke_max_mm": float(d.stroke_max) * 1e3,
            "force_tracking_error": float(d.tracking_error),
            "screw_pitch_m_per_rad": n,
            "screw_pitch_for_speed_limit_m_per_rad": float(d.peak_zdot) / (limit_rpm / RAD_S_TO_RPM),
            "speed_limit_rpm": limit_rpm,
            "equivalent_eta": r.equivalent_eta,
            "torque_eq16_rms_Nm": n * float(d.rms_force), "torque_eq16_peak_Nm": n * float(d.peak_force),
        }
        cl = dict(r.closed_loop)
        out["closed_loop"] = {"states": cl["states"], "max_real_part": cl["max_real_part"], "note": cl["note"],
                              "actuator_modes_hz": cl["actuator_modes_hz"], "riccati_residual": cl["riccati_residual"]}
        out["limits"] = dict(r.limits)
        out.update({"controller": "lqr", "actuator_model": "electromechanical", "engine": r.engine,
                    "substeps": r.substeps, "speed_m_s": r.speed, "eta": r.eta, "mu": r.mu, "rho": rho})
    s = r.settings
    out.update(storage_report(r.storage[0], r.storage[1], E_th=s.E_th))
    out["scenario"] = "B"
    out["E_ini_J"] = float(s.E_ini)
    return out
