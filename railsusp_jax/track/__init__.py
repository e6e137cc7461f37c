"""Track layer: the Track pytree, strict CSV loader/writer, the import of measured files, standard alignment PSDs,
seeded synthesis and the bundled synthetic stand-in tracks."""

from . import _psd as spectra
from ._bundled import BUNDLED, EXTRA_BUNDLED, available_tracks, bundled_track, extra_track_dirs, resolve_track
from ._psd import PSD_NAMES, MeasuredPSD, fra, german, get_psd, measured_psd
from ._synthesis import DEFAULT_BAND_M, TILT_REFERENCE_M, spectral_shape, synthesis_kwargs_from_provenance, synthesize_track
from ._import import ImportReport, import_track, import_track_pieces
from ._quality import EN13848_BANDS, track_quality
from ._route import BUNDLED_ROUTES, Route, Segment, StoreWindow, joined_line, load_route, route_runs
from ._track import HEADER, Track, TrackError, load_track, make_track, pad_to_common, pad_track, write_track

__all__ = [
    "Track", "TrackError", "load_track", "write_track", "import_track", "ImportReport", "bundled_track", "resolve_track", "synthesize_track", "PSD_NAMES", "measured_psd",
    "track_quality", "load_route",
    "BUNDLED",
]
