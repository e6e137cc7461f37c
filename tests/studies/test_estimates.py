"""Resource estimates before allocating: `track synth`, `--ensemble` and sweeps refuse a job whose estimated
memory exceeds the limit (the machine's available memory, $RAILSUSP_MAX_MEMORY, --max-memory), naming the
size it would need, before anything is synthesised or simulated; each estimate's per-sample cost is checked
against the real cost of a small run (no timing)."""

import functools
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.cli import main


class Called(Exception):
    pass


def _fail(*a, **k):
    raise Called("the allocation was reached")


@pytest.fixture
def no_work(monkeypatch):
    """Synthesis, the sweep's grid and its programs fail if reached: a refusal must come first."""
    import railsusp_jax.studies._ensemble as ens
    import railsusp_jax.studies._sweep as sw
    import railsusp_jax.track._synthesis as syn
    monkeypatch.setattr(syn, "base_amplitudes", _fail)
    monkeypatch.setattr(ens, "synthesize_track", _fail)
    monkeypatch.setattr(sw, "parse_spec", _fail)
    monkeypatch.setattr(sw, "batched_runner", _fail)


def run(capsys, *args):
    rc = main(list(args))
    out = capsys.readouterr()
    lines = [ln for ln in out.err.splitlines() if ln.strip()]
    assert "Traceback" not in out.err and len(lines) == 1, out.err
    return rc, lines[0]


def test_track_synth_of_1e9_m_is_refused_before_any_allocation(tmp_path, capsys, no_work):
    rc, line = run(capsys, "track", "synth", "--length", "1e9", "--out", str(tmp_path / "big.csv"))
    assert rc == 2 and "would need about" in line, line
    from railsusp_jax.track._resources import gigabytes
    from railsusp_jax.track._synthesis import SYNTH_BYTES_PER_SAMPLE
    need = (4e9 + 1) * SYNTH_BYTES_PER_SAMPLE
    assert f"would need about {gigabytes(need)} of memory" in line and "--max-memory" in line
    assert gigabytes(need) == f"{need / 1e9:.3g} GB"  # 768 GB
    assert not (tmp_path / "big.csv").exists()


def test_ensemble_of_1024_realisations_of_1e6_m_is_refused_before_any_synthesis(capsys, no_work):
    rc, line = run(capsys, "optimize", "--ensemble", "german-low:realisations=1024:length=1e6", "--quiet")
    assert rc == 2 and "--ensemble" in line and "would need about" in line, line
    from railsusp_jax.studies._ensemble import TrackClass, ensemble_memory
    need = ensemble_memory(TrackClass("german-low", 1024, 1e6), 64)
    assert need > 1024 * 4e6 * 16  # at least the training tracks' arrays
    from railsusp_jax.track._resources import gigabytes
    assert f"would need about {gigabytes(need)} of memory" in line and "$RAILSUSP_MAX_MEMORY" in line
    assert gigabytes(need) == f"{need / 1e12:.3g} TB"  # 8.46 TB


@pytest.mark.parametrize("specs,extra", [
    (["rho4=1e-11:1e-10:100000", "rho1=0:1:100000"], []),  # 1e10 designs: the grid alone
    (["rho4=1e-11:1e-10:4"], ["--max-memory", "0.001"]),  # 1 MB: one chunk of 16 designs over 10,001 samples
])
def test_sweep_beyond_the_limit_is_refused_before_its_grid_is_built(capsys, no_work, specs, extra):
    rc, line = run(capsys, "sweep", *specs, "--track", "section1", *extra)
    assert rc == 2 and line.startswith("railsusp: error: sweep: batches of 16 designs") and "would need about" in line
    assert "--max-memory" in line


def test_the_limit_can_be_raised_and_the_estimate_then_lets_the_job_through(monkeypatch, no_work):
    with pytest.raises(ValueError, match="would need about"):
        rs.synthesize_track(length_m=1e9)
    with pytest.raises(Called):  # the estimate passes: the synthesis is reached
        rs.synthesize_track(length_m=1e9, max_memory=1e15)
    monkeypatch.setenv("RAILSUSP_MAX_MEMORY", "1e6")  # GB
    with pytest.raises(Called):
        rs.synthesize_track(length_m=1e9)


def test_memory_limit_sources(monkeypatch):
    from railsusp_jax.track import _resources as res
    monkeypatch.delenv(res.MEMORY_ENV, raising=False)
    limit, source = res.memory_limit()
    assert limit > 0 and source  # /proc/meminfo here, else sysconf, else the cap
    assert res.memory_limit(2e9) == (2e9, "the given maximum")
    monkeypatch.setenv(res.MEMORY_ENV, "3.5")
    assert res.memory_limit() == (3.5e9, "$RAILSUSP_MAX_MEMORY")
    for bad in ("lots", "-1", "0", "nan", "inf"):
        monkeypatch.setenv(res.MEMORY_ENV, bad)
        with pytest.raises(ValueError, match=r"\$RAILSUSP_MAX_MEMORY: expected a size in GB"):
            res.memory_limit()
    with pytest.raises(ValueError, match="max_memory: a size in bytes > 0"):
        res.memory_limit(-5)


def test_available_memory_falls_back_to_sysconf_then_to_the_documented_cap(monkeypatch):
    import builtins
    import os

    from railsusp_jax.track import _resources as res
    real_open = builtins.open

    def no_proc(path, *a, **k):
        if str(path) == "/proc/meminfo":
            raise OSError("no /proc")
        return real_open(path, *a, **k)

    monkeypatch.setattr(builtins, "open", no_proc)
    monkeypatch.setattr(os, "sysconf", lambda name: {"SC_AVPHYS_PAGES": 1000, "SC_PAGE_SIZE": 4096}[name])
    assert res.available_memory() == (4096000.0, "available physical pages (os.sysconf)")

    def no_sysconf(name):
        raise ValueError(name)

    monkeypatch.setattr(os, "sysconf", no_sysconf)
    assert res.available_memory()[0] == res.FALLBACK_LIMIT_BYTES == 4e9


# VmHWM, this process's peak resident memory (ru_maxrss would start at the parent's size: it survives exec)
_RSS_SCRIPT = """
import sys
import jax
jax.config.update("jax_enable_x64", True)
import railsusp_jax as rs

def peak():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmHWM:"))

rs.synthesize_track(length_m=1000.0)
before = peak()
n = int(sys.argv[1])
rs.synthesize_track(length_m=(n - 1) * 0.25, seed=4)
print((peak() - before) / n)
"""


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="VmHWM of /proc/self/status (Linux)")
def test_synthesis_estimate_is_the_measured_peak_memory_per_sample_within_a_factor_of_two():
    """Peak resident memory of a fresh process synthesising a prime number of samples (the inverse FFT's
    worst case, Bluestein's algorithm) against SYNTH_BYTES_PER_SAMPLE."""
    from railsusp_jax.track._synthesis import SYNTH_BYTES_PER_SAMPLE
    out = subprocess.run([sys.executable, "-c", _RSS_SCRIPT, "1000003"], capture_output=True, text=True,
                         env=dict(os.environ, JAX_PLATFORMS="cpu"), timeout=300)
    assert out.returncode == 0, out.stderr
    real = float(out.stdout.split()[-1])
    assert real <= SYNTH_BYTES_PER_SAMPLE <= 2 * real, real


def test_ensemble_estimate_counts_the_arrays_of_every_realisation():
    from railsusp_jax.studies import _ensemble as ens

    tc = ens.TrackClass("german-low", 3, 150.0)
    tracks = tc.training() + tc.validation(2)
    assert sum(t.distance.nbytes + t.lateral.nbytes for t in tracks) == 5 * tc.samples * ens.TRACK_BYTES_PER_SAMPLE
    per = ens.ensemble_memory(tc, 2) / tc.samples
    assert per == (5 * ens.TRACK_BYTES_PER_SAMPLE + ens.SYNTH_BYTES_PER_SAMPLE
                   + 3 * ens.ENSEMBLE_JACOBIAN_BYTES_PER_SAMPLE)


def _temp_bytes(fn, *args) -> float:
    """XLA's memory analysis of the compiled program: its temporaries and outputs (bytes)."""
    m = jax.jit(fn).lower(*args).compile().memory_analysis()
    return float(m.temp_size_in_bytes + m.output_size_in_bytes)


def _per_sample(fn_of_length, lengths=(200.0, 400.0)) -> float:
    """The growth of a program's memory per track sample between two lengths (0.25 m spacing)."""
    a, b = (fn_of_length(L) for L in lengths)
    return (b - a) / ((lengths[1] - lengths[0]) / 0.25)


@pytest.mark.slow
def test_ensemble_estimate_per_realisation_sample_is_the_compiled_programs_within_a_factor_of_three():
    from railsusp_jax.design import CoDesignProblem
    from railsusp_jax.studies import _ensemble as ens

    def program(L, what):
        tr = tuple(ens.TrackClass("german-low", 2, L).training())
        prob = CoDesignProblem(tr, batch_tracks=True)
        return _temp_bytes(lambda pr, x: getattr(pr, what)(x), prob, prob.space.x0()) / len(tr)

    jac = _per_sample(functools.partial(program, what="jacobian"))
    meas = _per_sample(functools.partial(program, what="measures"))
    assert jac <= ens.ENSEMBLE_JACOBIAN_BYTES_PER_SAMPLE <= 3 * jac, jac
    assert meas <= ens.ENSEMBLE_MEASURES_BYTES_PER_SAMPLE <= 3 * meas, meas


@pytest.mark.slow
@pytest.mark.parametrize("em", [False, True])
def test_sweep_estimate_per_design_sample_is_the_compiled_programs_within_a_factor_of_three(em):
    from railsusp_jax.control import LQR
    from railsusp_jax.studies import _sweep as sw

    sub = 4 if em else 1

    def program(L):
        fn = functools.partial(sw._batch_points, controller=LQR(), electromechanical=em, names=("rho4",),
                               substeps=sub)
        track = rs.bundled_track("section1").crop(0.0, L)
        return _temp_bytes(fn, rs.VehicleParams(), track, jnp.asarray(np.full((2, 1), 4e-11))) / (2 * sub)

    per = _per_sample(program)
    estimate = sw.SWEEP_EM_BYTES_PER_SAMPLE if em else sw.SWEEP_BYTES_PER_SAMPLE
    assert per <= estimate <= 3 * per, per
