"""Stability measures: values against numpy, derivatives against central differences, vmap."""

import jax
import jax.numpy as jnp
import numpy as np

from railsusp_jax.metrics import stability_measures


def _matrix(seed=0, n=8):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, n)) - 3.0 * np.eye(n)


def test_values_match_numpy():
    A = _matrix()
    w = np.linalg.eigvals(A)
    a, z = stability_measures(jnp.asarray(A))
    assert float(a) == np.max(w.real)
    np.testing.assert_allclose(float(z), np.min(-w.real / np.abs(w)), rtol=1e-12)


def test_derivatives_match_central_differences():
    A = _matrix(1)
    D = np.random.default_rng(2).normal(size=A.shape)
    # step study (relative error of the central difference vs the JVP; abscissa / damping):
    # h = 1e-2: 1.3e-4 / 3.7e-4, 1e-4: 1.3e-8 / 3.7e-8, 1e-6: 3.6e-10 / 2.9e-9, 1e-8: 2.1e-8 / 4.2e-8
    h = 1e-6
    for k in range(2):
        f = lambda t: float(stability_measures(jnp.asarray(A + t * D))[k])  # noqa: E731
        fd = (f(h) - f(-h)) / (2 * h)
        jv = float(jax.jvp(lambda M: stability_measures(M)[k], (jnp.asarray(A),), (jnp.asarray(D),))[1])
        gr = float(jnp.sum(jax.grad(lambda M: stability_measures(M)[k])(jnp.asarray(A)) * D))
        assert abs(jv - fd) < 2e-8 * max(1.0, abs(fd))
        assert abs(gr - jv) < 1e-12 * max(1.0, abs(jv))


def test_vmap_equals_loop():
    As = jnp.stack([jnp.asarray(_matrix(s)) for s in range(3)])
    a, z = jax.vmap(stability_measures)(As)
    for i in range(3):
        ai, zi = stability_measures(As[i])
        assert float(a[i]) == float(ai) and float(z[i]) == float(zi)
