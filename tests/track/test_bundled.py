"""The bundled stand-ins' provenance: the recorded generator arguments round-trip through
synthesis, and provenance from another generator is refused. (That each bundled file regenerates
bit for bit is tested with the generator: tests/studies/test_standins.py.)"""

import numpy as np
import pytest

from railsusp_jax.track import bundled_track, synthesis_kwargs_from_provenance, synthesize_track


def test_provenance_round_trip_and_a_changed_seed_differs():
    t = bundled_track("section1")
    kw = synthesis_kwargs_from_provenance(t.provenance)
    again = synthesize_track(name="x", **kw)
    other = synthesize_track(name="x", **dict(kw, seed=kw["seed"] + 1))
    np.testing.assert_allclose(np.asarray(again.lateral), np.asarray(t.lateral), atol=5.1e-10)  # CSV: 1 nm
    assert np.max(np.abs(np.asarray(other.lateral) - np.asarray(t.lateral))) > 1e-4


def test_provenance_from_another_generator_is_refused():
    with pytest.raises(ValueError, match="synthesize_track"):
        synthesis_kwargs_from_provenance({"generator": "measured"})
