import jax.numpy as jnp
import numpy as np
import pytest

from railsusp_jax.metrics import continuous_comfort, sperling, wd, wd_weighted

# ISO 2631-1:1997 Table 3 (= EN 12299 W_d), weighting factors x 1000 incl. band limiting
WD_TABLE = {0.5: 853, 1.0: 1011, 2.0: 890, 4.0: 512, 8.0: 253, 16.0: 125}


@pytest.mark.parametrize("f,ref", WD_TABLE.items())
def test_wd_matches_standard_table(f, ref):
    assert abs(abs(complex(wd(f))) * 1000 - ref) <= 1.0  # the table's rounding (3 digits)


def test_wd_applied_exactly_in_frequency_domain():
    dt, T = 0.005, 40.0
    t = np.arange(0, T, dt)
    for f in (0.5, 4.0, 16.0):  # on FFT bins: no leakage
        y = np.sin(2 * np.pi * f * t)
        aw = np.asarray(wd_weighted(jnp.asarray(y), dt))
        assert abs(np.sqrt(np.mean(aw**2)) * np.sqrt(2) / abs(complex(wd(f))) - 1) < 1e-9


def test_continuous_comfort_windows():
    dt = 0.01
    t = np.arange(0, 60.0, dt)
    y = 0.1 * np.sin(2 * np.pi * 1.0 * t)
    cc = continuous_comfort(y, dt)
    assert cc.size == 12
    np.testing.assert_allclose(cc, 0.1 / np.sqrt(2) * abs(complex(wd(1.0))), rtol=2e-3)


def test_sperling_single_tone():
    dt = 0.005
    t = np.arange(0, 20.0, dt)
    b_m = 0.2  # m/s^2 peak
    for f, F in ((2.0, 0.8 * 2.0**2), (10.0, 650 / 10.0**2)):
        y = b_m * np.sin(2 * np.pi * f * t)
        wz = float(sperling(jnp.asarray(y), dt))
        assert abs(wz - 0.896 * ((b_m * 100) ** 3 * F / f) ** 0.1) < 1e-6
