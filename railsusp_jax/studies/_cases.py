"""Named simulation cases used by the CLI and the experiments."""

from __future__ import annotations

from .controller import K_O_RHO
from .params import VehicleParams
from .ride import ride_indices, ride_report
from .simulate import simulate
from .system import passive_system
from .track import Track


def run_case(track: Track, p: VehicleParams, controller: str = "passive", engine: str = "auto",
             rho=None, eta: float = 0.35, mu: float = 0.0, actuator: str = "ideal", act=None,
             substeps: int | None = None, voltage_limit=None, current_limit=None, switching=None) -> dict:
    """Simulate one case and return a JSON-ready dict (paper units).

    Scenarios of Section VI: A = ``controller="switching"``, B = ``"lqr"`` (K_o only),
    C = ``"passive"``. A and B carry the storage history ``storage_J`` from E_ini."""
    if controller == "switching":
        from .switching import run_switching_case

        return run_switching_case(track, p, electromechanical=(actuator == "electromechanical"), act=act,
                                  settings=switching, substeps=substeps, rho_o=rho if rho is not None else K_O_RHO)
    if actuator == "electromechanical":
        if controller != "lqr":
            raise ValueError("--actuator electromechanical needs --controller lqr (or switching)")
        from .electromech import DEFAULT_SUBSTEPS, run_em_case

        out = run_em_case(track, p, act, rho=rho, eta=eta, mu=mu,
                          substeps=DEFAULT_SUBSTEPS if substeps is None else substeps,
                          voltage_limit=voltage_limit, current_limit=current_limit, with_history=True)
        return _with_storage(out, switching)
    if actuator != "ideal":
        raise ValueError(f"unknown actuator {actuator!r}; expected 'ideal' or 'electromechanical'")
    if controller == "passive":
        system = passive_system(p)
        res = simulate(system, track, p, engine=engine)
        out = ride_report(ride_indices(res))
        out["_result"] = res
        out.update({"controller": "passive", "engine": "foh" if engine == "auto" else engine,
                    "speed_m_s": float(p.speed)})
        return out
    from .controller import run_lqr_case

    return _with_storage(run_lqr_case(track, p, engine=engine, rho=rho, eta=eta, mu=mu, with_history=True),
                         switching)


def _with_storage(out: dict, switching) -> dict:
    """Scenario B: storage level E_ini + W(t) (exact, no smoothing) from the run's energy history."""
    from .switching import SwitchingSettings, storage_report

    s = SwitchingSettings() if switching is None else switching
    t, W = out.pop("_history")
    out.update(storage_report(t, s.E_ini + W, E_th=s.E_th))
    out["scenario"] = "B"
    out["E_ini_J"] = float(s.E_ini)
    return out
