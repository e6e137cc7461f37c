"""``simulate --out DIR``: time histories and PSDs as CSV, SI with the unit in each column name, through the
--out folder rules (docs/outputs.md)."""

import csv
import json

import numpy as np

from tests._helpers import cli_run


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_simulate_out_writes_histories_and_psds(capsys, tmp_path):
    out = tmp_path / "sim"
    args = ["simulate", "--track", "section1", "--controller", "lqr", "--out", out, "--json"]
    rc, text, err = cli_run(capsys, *args)
    assert rc == 0, err
    d = json.loads(text)
    assert json.loads((out / "simulate.json").read_text()) == d and "inputs" in d
    head, th = read_csv(out / "time_histories.csv")
    for col in ("t_s", "distance_m", "yc_dd_m_s2", "psic_dd_rad_s2", "z1_m", "zdot1_m_s", "U1_N", "U2_N",
                "power1_W", "storage_level_J"):
        assert col in head, col
    c = {k: th[:, i] for i, k in enumerate(head)}
    # the columns are the run: their RMS is the JSON's ride (mm/s^2), their peak the stroke, the storage the JSON's
    for key, col in (("yc", "yc_dd_m_s2"), ("yca", None), ("psic", "psic_dd_rad_s2")):
        if col:
            assert abs(np.sqrt(np.mean(c[col] ** 2)) * 1e3 / d["ride"][key] - 1) < 1e-8
    assert abs(max(np.abs(c["z1_m"]).max(), np.abs(c["z2_m"]).max()) * 1e3 / d["deflection"]["secondary_max_mm"]
               - 1) < 1e-8
    assert abs(c["storage_level_J"][-1] - d["final_storage_J"]) < 1e-6
    assert np.allclose(c["distance_m"], c["t_s"] * d["speed_m_s"], rtol=1e-9)
    # the PSD is Welch's one-sided density of the column as documented (Hann, 1024 samples, half overlap), and
    # integrates to about its variance (6 % above on section1: the overlapping windows weight the 50 m fade-in less)
    from scipy.signal import welch

    ph, psd = read_csv(out / "psd.csv")
    assert ph[0] == "frequency_Hz" and "yc_dd_psd_m2_s4_per_Hz" in ph and "U1_psd_N2_per_Hz" in ph
    f, S = psd[:, 0], psd[:, ph.index("yc_dd_psd_m2_s4_per_Hz")]
    fr, Sr = welch(c["yc_dd_m_s2"], fs=1.0 / c["t_s"][1], nperseg=1024)
    assert np.allclose(f, fr, rtol=1e-9) and np.allclose(S, Sr, rtol=1e-6, atol=1e-9 * Sr.max())
    assert abs(np.trapezoid(S, f) / np.var(c["yc_dd_m_s2"]) - 1) < 0.1
    # an earlier export is refused without --force, replaced with it
    rc, _, err = cli_run(capsys, *args)
    assert rc == 2 and "--force" in err
    rc, _, err = cli_run(capsys, *args, "--force")
    assert rc == 0, err


def test_force_without_out_is_refused(capsys):
    rc, _, err = cli_run(capsys, "simulate", "--track", "section1", "--force")
    assert rc == 2 and "--force" in err and "--out" in err and len(err.strip().splitlines()) == 1
