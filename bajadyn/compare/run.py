"""``compare_model``: one model against one test manifest.

Contract
--------
:func:`compare_model` takes a model (a deck ``.dat``, a results file
``.h5``, or an already built :class:`bajadyn.model.Model`) and a test
manifest (path or :class:`bajadyn.measure.manifest.Manifest`) and returns a
:class:`CompareResult`: the single ``error`` of
docs/diagnose.md, per-channel and per-mode detail, and the
processed curves the report plots. :meth:`CompareResult.to_json` gives the
JSON object of ``compare --json`` (top-level keys ``error``, ``test``,
``model``, ``kind``, ``channels``, ``modes``, ...; numbers only, NaN written
as ``null``). Nothing here writes files (the history and the report live
in :mod:`bajadyn.compare.history` and :mod:`bajadyn.compare.report`).

Impact tests (``kind = "impact"``)
----------------------------------
The deck's real modes are solved (:func:`bajadyn.modal.solve_modes`, every
mode up to ``f_max`` = twice the highest measured frequency or of the
analysis band, at most the Nyquist frequency of the records). Each channel's
model record is the modal superposition of the response to a **half-sine
strike** of ``strike_ms`` (default 5 ms, a palm strike) at the channel's
excitation point (``excitation``, default the sensor itself: a driving-point
test) in the sensor direction, with residues ``phi_j(sensor) phi_j(strike)``
of the mass-normalised shapes and one modal damping ratio for every mode:
``damping`` if given, else the median of the damping of the modes
identified in the test records (:func:`bajadyn.compare.ident.identify`,
kept within 0.2-10 %), else 2 %. Each mode is integrated exactly for a force held
constant over steps of a tenth of the record's sample interval and
sampled at the test's sample times. A palm strike has no force
measurement, so the model record is scaled to the test record by the ratio
of their spectral norms over the analysis band (one positive factor per
channel; reported as ``scale``).

Test and model then go through the same processing: pre-event mean
removed (samples before ``t0``; the whole record when there are none), the
channel's CFC filter if given, the record from ``t = 0`` (the strike) to its
end, the single-sided amplitude spectrum (8x zero padding), peak picking
(prominence 5 % of the band maximum).

The measured modes are the ``[[frequency]]`` entries; without any, the
modes :func:`bajadyn.compare.ident.identify` finds with confidence (ERA
poles stable across model orders, above the noise floor, seen in two
channels, in the band the records support; a ``quantity = "force"``
channel is the strike's record; without ``t0`` the strike is detected).
They are paired with model modes by shape (:func:`bajadyn.compare.modes.pair_modes`):

* ``basis="shape"`` (MAC) when every measured mode has at least two
  ``[[shape]]`` components;
* else ``basis="amplitude"``: for identified modes the fitted amplitudes
  per channel against the model modes' predicted decays, with the
  per-record strike force estimated, each channel weighted by its noise
  floor and observability judged against it
  (:func:`bajadyn.compare.modes.pair_identified`); for ``[[frequency]]`` entries the
  test vector of mode i is the spectral peak near ``f_i`` in each channel, the model vector of mode j the
  spectral peak of mode j's own contribution to each channel, both
  divided by the norm of their channel's spectrum (this removes the
  unknown strike force of each record);
* else, for ``frequencies`` tests whose entries name ``grid``/``direction``:
  the observability of each model mode at that point;
* else by frequency only (noted in ``notes``).

``error`` = mean over the measured modes of ``|f_model - f_test| / f_test``
(0 inside a measured range, 1 for a measured mode left unpaired). An
unpaired model mode in the band does not count; for identified modes
:func:`_unpaired_model_detail` says whether the test could have seen it.

Per channel the ISO/TS 18571 sub-scores are computed over the first
``rating_window`` s after the strike (default 0.25 s; the standard is meant
for single events, not long decays), with the peak and time-of-peak errors
and the window where ``|test - model|`` is largest (a running mean over
``window_fraction`` of the rated interval).

Transient tests (``kind = "transient"``)
----------------------------------------
MODEL is a results file written by :class:`bajadyn.results.ResultsWriter`
(``bajadyn run MODEL.dat [OCCUPANT.ain]`` makes it), or a deck and/or an
occupant file, which compare runs once per content
(:func:`bajadyn.compare.transient.cached_run`). Each channel is read
from the documented layout (``bajadyn/results/README.md``):
``/channel/<name>`` when the file has it; a grid channel from
``/node/<quantity>`` (``/node/rotation`` for a rotational displacement),
projected on the direction; an element channel from
``/element/<family>/force`` of the family whose ``/mesh/<family>/element_id``
holds the id (axial component 0 of a beam force). Model time 0 is the
event start (the test is aligned by ``t0``). Both get the same CFC, then
:func:`bajadyn.compare.iso18571.rate_signals` (10 kHz rating grid). ``error``
= 1 - mean overall rating.

Frequencies tests (``kind = "frequencies"``)
--------------------------------------------
Modes only: pairing as above (shape, observability or frequency), same
``error``.
"""
import hashlib
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import signal as _signal
from scipy.linalg import expm

from . import ident as _ident
from . import signals as _sig
from .injury import compare_peaks
from .iso18571 import to_rating_grid, iso18571, ISO18571_DT
from .modes import modal_error, mode_decay_peak, pair_identified, pair_modes
from ..errors import BajadynError, InputError, ManifestError, ModelError
from ..measure.manifest import LineIndex, Manifest, load_manifest
from .transient import (belt_history, belt_layout, cached_run, rate_peak,
                        segment_history)
from ..measure.signals_io import load_channel
from ..measure.units import UNITS, normalise_unit

#: Default modal damping ratio when the test gives none.
DEFAULT_DAMPING = 0.02
#: Default palm-strike duration [s].
DEFAULT_STRIKE = 0.005
#: Default ISO/TS 18571 window after the strike for impact channels [s].
DEFAULT_RATING_WINDOW = 0.25
_MERGE_TOLERANCE = 0.02
_DAMPING_LIMITS = (0.002, 0.10)
_OVERSAMPLE = 10
_PAD = 8

_QUANTITY_SI = {"acceleration": ("m/s^2", "rad/s^2"), "velocity": ("m/s", "rad/s"),
                "displacement": ("m", "rad"), "force": ("N", "N m")}
_AXIS = {"x": 0, "y": 1, "z": 2}


# --------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------

@dataclass
class ChannelComparison:
    """One channel, test against model.

    Attributes
    ----------
    name, quantity : str
    unit : str
        SI unit of every value below.
    location : str
        e.g. ``"grid 3604 z"``, ``"element 7001"``.
    cfc : int or None
    t : ndarray, shape (n,)
        Rating grid [s] (0.1 ms), from the event start.
    test, model : ndarray, shape (n,)
        Processed test and model curves on ``t``.
    rating : Iso18571Rating or None
        ISO/TS 18571 result (None when the rating failed; see ``notes``).
    peak : PeakComparison or None
    worst_window : (float, float) or None
        Interval [s] where the running mean of ``|test - model|`` is largest.
    worst_level : float
        That running mean divided by ``max |test|``.
    spectrum_f : ndarray or None, shape (n_f,)
        Frequencies [Hz] of the spectra (impact tests).
    spectrum_test, spectrum_model : ndarray or None, shape (n_f,)
        Amplitude spectra (units of the channel).
    test_peaks, model_peaks : ndarray, shape (k,)
        Peak frequencies picked in the two spectra [Hz].
    scale : float or None
        Factor applied to the model record (impact: unknown strike force).
    notes : list of str
    """

    name: str
    quantity: str
    unit: str
    location: str
    cfc: object
    t: np.ndarray
    test: np.ndarray
    model: np.ndarray
    rating: object = None
    peak: object = None
    worst_window: object = None
    worst_level: float = math.nan
    spectrum_f: object = None
    spectrum_test: object = None
    spectrum_model: object = None
    test_peaks: np.ndarray = field(default_factory=lambda: np.zeros(0))
    model_peaks: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scale: object = None
    notes: list = field(default_factory=list)

    def to_json(self):
        r = self.rating
        out = {
            "name": self.name, "quantity": self.quantity, "unit": self.unit,
            "location": self.location, "cfc": self.cfc,
            "iso18571": None if r is None else {
                "corridor": r.corridor, "phase": r.phase, "magnitude": r.magnitude,
                "slope": r.slope, "overall": r.overall, "grade": r.grade,
                "lag_s": r.lag_time, "t_start_s": float(self.t[0]),
                "t_end_s": float(self.t[-1])},
            "peak": None if self.peak is None else {
                "test": self.peak.test_value, "model": self.peak.model_value,
                "relative_error": self.peak.relative_error,
                "test_time_s": self.peak.test_time, "model_time_s": self.peak.model_time,
                "time_error_s": self.peak.time_error},
            "worst_window_s": None if self.worst_window is None else list(self.worst_window),
            "worst_level": self.worst_level,
            "scale": self.scale,
            "notes": list(self.notes),
        }
        if self.spectrum_f is not None:
            out["test_peaks_hz"] = [float(v) for v in self.test_peaks]
            out["model_peaks_hz"] = [float(v) for v in self.model_peaks]
        return out


@dataclass
class ModeComparison:
    """One measured mode and its model partner.

    Attributes
    ----------
    mode : int
        The experimenter's mode number (or 1, 2, ... for identified peaks).
    label : str or None
    f_test : float
        Measured frequency [Hz] (the middle of a range).
    f_range : (float, float) or None
    model_mode : int or None
        1-based number of the paired model mode (None: unpaired).
    f_model : float
        Paired model frequency [Hz] (nan when unpaired).
    error : float
        ``|f_model - f_test| / f_test`` (0 inside the range, 1 unpaired).
    signed_error : float
        ``(f_model - f_test) / f_test`` (nan when unpaired).
    similarity : float
        MAC / amplitude similarity of the pair (nan when unpaired).
    sensors : list of str
        Channels whose spectra show a peak at this mode.
    damping : float
        Damping identified from the test records (nan when not available).
    """

    mode: int
    label: object
    f_test: float
    f_range: object
    model_mode: object
    f_model: float
    error: float
    signed_error: float
    similarity: float
    sensors: list
    damping: float = math.nan

    def to_json(self):
        return {"mode": self.mode, "label": self.label, "f_test_hz": self.f_test,
                "f_test_range_hz": None if self.f_range is None else list(self.f_range),
                "model_mode": self.model_mode, "f_model_hz": self.f_model,
                "error": self.error, "signed_error": self.signed_error,
                "similarity": self.similarity, "sensors": list(self.sensors),
                "damping_test": self.damping}


@dataclass
class CompareResult:
    """What :func:`compare_model` found.

    Attributes
    ----------
    test : str
        ``[test] name``.
    kind : str
    manifest : pathlib.Path
    model : str
        The model as given (path text, or ``"<Model>"``).
    model_hash : str or None
        ``"sha256:<hex>"`` of the deck and its includes (see
        :func:`deck_hash`), of the deck a results file names, or of the
        results file itself.
    error : float
        The single error number (docs/compare.md, "The error").
    channels : list of ChannelComparison
    peaks : list of bajadyn.compare.transient.PeakComparison
        The ``[[peak]]`` entries of a transient test.
    modes : list of ModeComparison
    model_frequencies : ndarray, shape (n_model,)
        Every model frequency considered [Hz].
    pairing_basis : str or None
    unpaired_model : list of int
        1-based model modes in the analysis band left without a partner.
    unpaired_model_detail : list of dict
        For identified measured modes: each unpaired model mode in the band
        with its predicted signal-to-noise ratio per sensor and the verdict
        ("test": below the noise floor, the test could not see it; "model":
        the test should have seen it).
    identification : bajadyn.compare.ident.Identification or None
        The modes identified in the records (impact tests).
    damping : float or None
        Modal damping used for the model records (impact).
    damping_source : str or None
    settings : dict
    notes : list of str
    """

    test: str
    kind: str
    manifest: Path
    model: str
    model_hash: object
    error: float
    channels: list = field(default_factory=list)
    modes: list = field(default_factory=list)
    model_frequencies: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pairing_basis: object = None
    unpaired_model: list = field(default_factory=list)
    unpaired_model_detail: list = field(default_factory=list)
    identification: object = None
    damping: object = None
    damping_source: object = None
    similarity_matrix: object = None
    peaks: list = field(default_factory=list)
    settings: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)

    def to_json(self):
        """The ``compare --json`` object (plain Python, NaN as None)."""
        out = {
            "error": self.error,
            "test": self.test,
            "kind": self.kind,
            "manifest": str(self.manifest),
            "model": self.model,
            "model_hash": self.model_hash,
            "channels": [c.to_json() for c in self.channels],
            "modes": [m.to_json() for m in self.modes],
            "peaks": [p.to_json() for p in self.peaks],
            "pairing": {"basis": self.pairing_basis,
                        "unpaired_test": [m.mode for m in self.modes if m.model_mode is None],
                        "unpaired_model": list(self.unpaired_model),
                        "unpaired_model_detail": list(self.unpaired_model_detail)},
            "identification": (None if self.identification is None
                               else self.identification.to_json()),
            "model_frequencies_hz": [float(f) for f in self.model_frequencies],
            "damping": {"value": self.damping, "source": self.damping_source},
            "settings": dict(self.settings),
            "notes": list(self.notes),
        }
        return _clean(out)


def _clean(value):
    """JSON-safe copy: numpy scalars to Python, NaN/inf to None."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, np.ndarray):
        return [_clean(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, Path):
        return str(value)
    return value


# --------------------------------------------------------------------------
# hashes
# --------------------------------------------------------------------------

def deck_hash(path):
    """Content hash of a deck and every file it INCLUDEs.

    SHA-256 over the SHA-256 digests of the files' bytes, in the order the
    reader met them (main deck first); paths do not enter, so a moved or
    renamed deck keeps its hash.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    str
        ``"sha256:<64 hex digits>"``.
    """
    from ..deck.reader import read_deck

    files = read_deck(path).files or [path]
    outer = hashlib.sha256()
    for name in files:
        with open(name, "rb") as fh:
            outer.update(hashlib.sha256(fh.read()).digest())
    return "sha256:" + outer.hexdigest()


def _file_hash(path):
    with open(path, "rb") as fh:
        return "sha256:" + hashlib.sha256(fh.read()).hexdigest()


# --------------------------------------------------------------------------
# modal impulse responses
# --------------------------------------------------------------------------

def half_sine(t, duration, amplitude=1.0, start=0.0):
    """Half-sine pulse ``amplitude sin(pi (t - start) / duration)`` on
    ``[start, start + duration]``, zero elsewhere.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s].
    duration, start : float
        [s].
    amplitude : float
        Peak (e.g. N).

    Returns
    -------
    ndarray, shape (n,)
    """
    t = np.asarray(t, dtype=np.float64)
    x = (t - start) / duration
    return np.where((x >= 0.0) & (x <= 1.0), amplitude * np.sin(np.pi * np.clip(x, 0, 1)), 0.0)


def modal_accelerations(freq_hz, zeta, force, h):
    """Acceleration histories of unit-residue modes driven by one force.

    Mode j obeys ``q'' + 2 zeta_j w_j q' + w_j^2 q = f(t)`` and contributes
    ``q''`` (per unit residue ``phi(sensor) phi(strike)``). Each mode is
    integrated exactly for ``f`` held constant over each step ``h``
    (zero-order hold, matrix exponential of the 2x2 system); the output
    includes the direct term ``f``.

    Parameters
    ----------
    freq_hz : ndarray, shape (n_mode,)
        Undamped natural frequencies [Hz].
    zeta : float or ndarray, shape (n_mode,)
        Damping ratios.
    force : ndarray, shape (n_step,)
        Force samples at ``k h`` [N].
    h : float
        Step [s].

    Returns
    -------
    ndarray, shape (n_mode, n_step)
        ``q''_j(k h)`` [m/s^2 per (kg^-1 N)].
    """
    freq_hz = np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))
    zeta = np.broadcast_to(np.asarray(zeta, dtype=np.float64), freq_hz.shape)
    force = np.asarray(force, dtype=np.float64)
    out = np.empty((freq_hz.size, force.size))
    for j, (f, z) in enumerate(zip(freq_hz, zeta)):
        w = 2.0 * np.pi * max(f, 1e-6)
        a = np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]])
        ad = _expm2(a, h, w, z)
        bd = np.linalg.solve(a, (ad - np.eye(2)) @ np.array([0.0, 1.0]))
        c = np.array([-w * w, -2.0 * z * w])
        # x[k+1] = ad x[k] + bd f[k];  y[k] = c x[k] + f[k]  -> transfer function
        num, den = _signal.ss2tf(ad, bd.reshape(2, 1), c.reshape(1, 2), np.array([[1.0]]))
        out[j] = _signal.lfilter(num[0], den, force)
    return out


def _expm2(a, h, w, z):
    """``expm(a h)`` of a single-mode state matrix: closed form for an
    underdamped mode (eigenvalues ``-s +- i w_d``:
    ``e^(-s h) [cos(w_d h) I + sin(w_d h) / w_d (a + s I)]``), else expm."""
    if not 0.0 <= z < 1.0:
        return expm(a * h)
    s = z * w
    wd = w * math.sqrt(1.0 - z * z)
    return math.exp(-s * h) * (math.cos(wd * h) * np.eye(2)
                               + math.sin(wd * h) / wd * (a + s * np.eye(2)))


def strike_response(freq_hz, zeta, t, duration, oversample=_OVERSAMPLE):
    """Unit-residue modal accelerations for a unit half-sine strike at t = 0.

    Parameters
    ----------
    freq_hz : ndarray, shape (n_mode,)
    zeta : float or ndarray
    t : ndarray, shape (n,)
        Uniform sample times [s] starting at 0.
    duration : float
        Strike duration [s].
    oversample : int
        Integration steps per sample interval.

    Returns
    -------
    ndarray, shape (n_mode, n)
    """
    t = np.asarray(t, dtype=np.float64)
    dt = (t[-1] - t[0]) / max(t.size - 1, 1)
    h = dt / oversample
    fine = t[0] + h * np.arange(t.size * oversample)
    force = half_sine(fine + 0.5 * h, duration)          # midpoint value over each hold
    acc = modal_accelerations(freq_hz, zeta, force, h)
    return acc[:, ::oversample][:, :t.size]


# --------------------------------------------------------------------------
# model loading
# --------------------------------------------------------------------------

def _resolve_model(model_or_path, manifest):
    """(kind, object, label, path or None) for what the user gave."""
    from ..model.model import Model

    if model_or_path is None:
        if manifest.test.model is None:
            raise InputError(f"{manifest.path}: no MODEL given and the manifest's [test] has "
                             f"no 'model' key")
        model_or_path = manifest.test.model
    if isinstance(model_or_path, Model):
        return "model", model_or_path, "<Model>", None
    path = Path(model_or_path)
    if not path.is_file():
        raise InputError(f"{path}: model file not found")
    suffix = path.suffix.lower()
    if suffix in (".h5", ".hdf5"):
        return "h5", None, str(model_or_path), path
    if suffix in (".dat", ".bdf", ".nas", ".blk", ".inp"):
        return "deck", None, str(model_or_path), path
    raise InputError(f"{path}: MODEL must be a deck (.dat) or a results file (.h5), "
                     f"got {path.suffix!r}")


def _h5_info(path):
    import h5py

    try:
        with h5py.File(path, "r") as fh:
            fmt = fh.attrs.get("format", "")
            fmt = fmt.decode() if isinstance(fmt, bytes) else str(fmt)
            inputs = fh.attrs.get("inputs_sha256", "{}")
            inputs = inputs.decode() if isinstance(inputs, bytes) else str(inputs)
            deck_sha = fh.attrs.get("deck_sha256")
            deck = fh.attrs.get("deck")
    except OSError as exc:
        raise InputError(f"{path}: not a readable HDF5 file: {exc}") from None
    import json
    try:
        inputs = json.loads(inputs) if inputs else {}
    except ValueError:
        inputs = {}
    if deck is not None:
        deck = deck.decode() if isinstance(deck, bytes) else str(deck)
        if deck_sha is not None:
            inputs.setdefault(deck, deck_sha.decode() if isinstance(deck_sha, bytes)
                              else str(deck_sha))
    return fmt, inputs


def _h5_hash(path, inputs):
    decks = {k: v for k, v in inputs.items() if str(k).lower().endswith((".dat", ".bdf"))}
    if len(decks) == 1:
        (deck, sha), = decks.items()
        if Path(deck).is_file():
            return deck_hash(deck)          # the same hash as comparing the deck itself
        return sha if str(sha).startswith("sha256:") else f"sha256:{sha}"
    return _file_hash(path)


def _modes_from_modal_h5(path):
    import h5py

    from ..modal.solve import ModalResult

    with h5py.File(path, "r") as fh:
        if "modal/frequency" not in fh or "modal/shape" not in fh:
            raise InputError(f"{path}: a bajadyn-modal file without /modal/frequency or "
                             f"/modal/shape")
        freq = fh["modal/frequency"][()]
        shapes = fh["modal/shape"][()]
        node_id = fh["mesh/node_id"][()]
    n = freq.size
    z = np.zeros((n, 6))
    return ModalResult(freq_hz=freq, eigenvalue=(2 * np.pi * freq) ** 2, shapes=shapes,
                       generalized_mass=np.ones(n), participation=z, effective_mass=z,
                       effective_mass_fraction=z, total_mass=np.zeros(6),
                       ref_point=np.zeros(3), node_id=node_id, dof=np.zeros(0, np.int64),
                       autospc=np.zeros(0, np.int64), mass="file")


# --------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------

def compare_model(model_or_path, manifest, *, modes=None, damping=None,
                  strike=DEFAULT_STRIKE, f_max=None, rating_window=DEFAULT_RATING_WINDOW,
                  window_fraction=0.1, prominence=0.05, occupant=None, end_time=None,
                  progress=None, log=None, identification=None, modal_only=False):
    """Compare a model with a test.

    Parameters
    ----------
    model_or_path : str, pathlib.Path, bajadyn.model.Model or None
        A deck (``.dat``), a results file (``.h5``: transient results of
        ``bajadyn.results``, or a ``bajadyn-modal`` file, or a results file
        naming its deck), or a built Model. ``None``: the manifest's
        ``[test] model``.
    manifest : str, pathlib.Path or Manifest
    modes : ModalResult, optional
        Precomputed modes of the model (skips the modal solution; e.g. for
        a diagnosis that evaluates many variants).
    damping : float, optional
        Modal damping ratio of the model records (impact); default:
        estimated from the test, else 2 %.
    strike : float
        Palm-strike (half-sine) duration of the model records [s].
    f_max : float, optional
        Highest model frequency solved [Hz] (default: see module docstring).
    rating_window : float
        ISO/TS 18571 window after the strike for impact channels [s].
    window_fraction : float
        Width of the largest-disagreement window, as a fraction of the rated
        interval.
    prominence : float
        Peak-picking prominence (fraction of the band maximum).
    occupant : path, optional
        Occupant file (``.ain``) of a transient test: with a deck, the
        coupled run; alone, an occupant-only run (default: the manifest's
        ``[test] occupant``). Transient tests given a deck and/or an occupant
        file run the model themselves, once per content
        (:func:`bajadyn.compare.transient.cached_run`).
    end_time : float, optional
        End time of such a run [s] (default: the deck's).
    progress, log : callable, optional
        Progress ``(done, total)`` of such a run; ``log(text)`` for notes.
    identification : bajadyn.compare.ident.Identification, optional
        Impact tests: the identification of this manifest's records from an
        earlier comparison (``result.identification``), reused: it depends
        on the records only (a diagnosis compares many variants of a model).
    modal_only : bool
        Impact and frequencies tests: only the modal error and the mode
        table, no per-channel ISO/TS 18571 ratings, spectra or peaks and no
        unpaired-mode detail (``channels`` and ``unpaired_model_detail``
        empty); the error and the pairing are the full comparison's.

    Returns
    -------
    CompareResult

    Raises
    ------
    bajadyn.errors.ManifestError, InputError, ModelError
        Bad manifest, missing files, a grid or element the model lacks.
    """
    if not isinstance(manifest, Manifest):
        manifest = load_manifest(manifest)
    if (model_or_path is None and manifest.test.model is None and manifest.test.kind == "transient"
            and (occupant is not None or manifest.test.occupant is not None)):
        kind, model_obj, label, path = "none", None, "", None       # occupant-only run
    else:
        kind, model_obj, label, path = _resolve_model(model_or_path, manifest)
    settings = {"strike_s": strike, "rating_window_s": rating_window,
                "window_fraction": window_fraction, "prominence": prominence}
    if manifest.test.kind == "transient":
        if kind == "model":
            raise InputError("a transient test needs a deck file (.dat) or a results file "
                             "(.h5), not a built Model")
        run_hash = None
        if kind in ("deck", "none"):
            if occupant is None and manifest.test.occupant is not None:
                occupant = manifest.test.occupant
            label = " + ".join(str(p) for p in (path, occupant) if p is not None)
            path, run_hash = cached_run(path, occupant, end_time=end_time, progress=progress,
                                        log=log)
        fmt, inputs = _h5_info(path)
        result = _compare_transient(path, manifest, window_fraction,
                                    _occupant_of(occupant, inputs, manifest))
        result.model = label
        result.model_hash = run_hash or _h5_hash(path, inputs)
        result.settings.update(settings)
        return result

    if occupant is not None:
        raise InputError(f"an occupant file ({occupant}) is only used by transient tests; "
                         f"this test is {manifest.test.kind!r}")
    model_hash = None
    if kind == "h5":
        fmt, inputs = _h5_info(path)
        model_hash = _h5_hash(path, inputs)
        if fmt == "bajadyn-modal" and modes is None:
            modes = _modes_from_modal_h5(path)
        else:
            decks = [k for k in inputs if str(k).lower().endswith((".dat", ".bdf"))]
            if len(decks) != 1 or not Path(decks[0]).is_file():
                raise InputError(f"{path}: an {manifest.test.kind} test needs modes; this "
                                 f"results file names no single readable deck "
                                 f"(inputs: {sorted(inputs) or 'none'})")
            path = Path(decks[0])
            kind = "deck"
    if kind == "deck":
        from ..model import build_model
        model_obj = build_model(path)
        if model_hash is None:
            model_hash = deck_hash(path)
    result = _compare_modal(model_obj, manifest, modes, damping, strike, f_max,
                            rating_window, window_fraction, prominence, identification,
                            modal_only)
    result.model, result.model_hash = label, model_hash
    result.settings.update(settings)
    return result


# --------------------------------------------------------------------------
# modal (impact / frequencies)
# --------------------------------------------------------------------------

def _dof_vector(direction):
    """(offset 0 or 3, unit vector (3,)) of a manifest Direction."""
    return (3 if direction.rotational else 0), np.asarray(direction.vector, dtype=np.float64)


def _shape_at(modes, node_pos, grid, direction):
    off, vec = _dof_vector(direction)
    return modes.shapes[:, node_pos[grid], off:off + 3] @ vec


def _node_positions(modes, grids, where):
    """dict grid -> index into modes.node_id; ManifestError for missing grids."""
    ids = np.asarray(modes.node_id)
    out = {}
    for grid, (manifest_path, line, label, key) in zip(grids, where):
        k = int(np.searchsorted(ids, grid))
        if k >= ids.size or ids[k] != grid:
            err = ManifestError(f"{manifest_path}:{line}: {label}, key '{key}': GRID {grid} "
                                f"is not in the model")
            err.file, err.line, err.key = str(manifest_path), line, key
            raise err
        out[grid] = k
    return out


@dataclass
class _Record:
    """A processed impact channel (internal)."""

    channel: object
    t: np.ndarray            # from 0 (strike), uniform
    dt: float
    x: np.ndarray            # processed test values
    f: np.ndarray
    spectrum: np.ndarray
    norm: float
    band: np.ndarray


def _prepare_test_record(channel, t0, f_band, data=None):
    data = load_channel(channel, t0) if data is None else data
    t, x = data.t, data.values
    if not _sig.is_uniform(t, rtol=1e-4):
        raise ManifestError(f"{channel.manifest}:{channel.line}: [[channel]] "
                            f"{channel.index + 1} {channel.name!r}: an impact record must "
                            f"be uniformly sampled")
    dt = (t[-1] - t[0]) / (t.size - 1)
    pre = t < 0.0
    offset = x[pre].mean() if pre.sum() >= 10 else x.mean()
    x = x - offset
    if channel.cfc is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", _sig.SamplingWarning)
            x = _sig.cfc_filter(x, dt, channel.cfc)
    post = t >= -0.5 * dt
    if post.sum() < 16:
        raise ManifestError(f"{channel.manifest}:{channel.line}: [[channel]] "
                            f"{channel.index + 1} {channel.name!r}: fewer than 16 samples "
                            f"after the strike (t0 = {t0} s)")
    t_post = t[post] - t[post][0]
    x_post = x[post]
    f, spectrum = _sig.amplitude_spectrum(x_post, dt, pad_factor=_PAD)
    hi = min(f_band[1], 0.5 / dt)
    band = (f >= f_band[0]) & (f <= hi)
    norm = float(np.linalg.norm(spectrum[band])) or 1.0
    return _Record(channel, t_post, dt, x_post, f, spectrum, norm, band)


def _peak_near(f, spectrum, f_center, f_range=None, rel=0.005, width=0.0):
    """Largest spectrum value within ``max(rel f, width)`` of a frequency or range."""
    half = max(rel * f_center, width)
    if f_range is not None:
        lo, hi = f_range[0] - half, f_range[1] + half
    else:
        lo, hi = f_center - half, f_center + half
    sel = (f >= lo) & (f <= hi)
    if not sel.any():
        return 0.0
    return float(spectrum[sel].max())


def _identify(manifest, response, forces, ident=None):
    """Modes identified in the response records (:mod:`bajadyn.compare.ident`),
    with the raw records aligned to the detected strike; (Identification,
    {channel name: ChannelData aligned so the strike is at 0}). ``ident``: an
    identification of these records made before (it depends on the records
    only), reused instead of identifying again."""
    t0 = manifest.test.t0
    strike = None
    if forces:
        fd = load_channel(forces[0], t0)
        try:
            strike = _ident.strike_from_force(fd.t, fd.values)
        except ValueError:
            raise ManifestError(f"{manifest.path}:{forces[0].line}: [[channel]] "
                                f"{forces[0].index + 1} {forces[0].name!r}: the force record "
                                f"is flat") from None
    raw, rec_in = {}, []
    for ch in response:
        data = load_channel(ch, t0)
        if not _sig.is_uniform(data.t, rtol=1e-4):
            raise ManifestError(f"{ch.manifest}:{ch.line}: [[channel]] {ch.index + 1} "
                                f"{ch.name!r}: an impact record must be uniformly sampled")
        raw[ch.name] = data
        cap = why = None
        if ch.cfc is not None:
            cap = 5.0 / 3.0 * ch.cfc
            why = f"the CFC {ch.cfc} class of {ch.name!r} (its -3 dB frequency)"
        rec_in.append(_ident.RecordIn(ch.name, data.t, data.values,
                                      t0_known=manifest.test.t0_given or strike is not None,
                                      f_cap=cap, f_cap_why=why))
    if ident is None:
        ident = _ident.identify(rec_in, strike)
    aligned = {}
    for ch in response:
        data = raw[ch.name]
        shift = 0.0
        if strike is not None:
            shift = strike.starts[0]
        elif not manifest.test.t0_given:
            shift = ident.channel(ch.name).t_strike
        aligned[ch.name] = type(data)(name=data.name, t=data.t - shift, values=data.values,
                                      quantity=data.quantity, unit=data.unit,
                                      source=data.source)
    return ident, aligned


def _compare_modal(model, manifest, modes, damping, strike, f_max, rating_window,
                   window_fraction, prominence, identification=None, modal_only=False):
    notes = []
    channels, forces = _impact_channels(manifest, notes)
    freqs_given = list(manifest.frequencies)
    f_top_test = max([fr.hz_range[1] if fr.hz_range else fr.hz for fr in freqs_given],
                     default=0.0)
    ident, records, f_band = _test_records(manifest, channels, forces, identification,
                                           f_top_test, notes)
    test_f, test_ranges, test_modes = _measured_modes(manifest, ident, f_band, notes)

    # model modes
    if f_max is None:
        f_max = 1.6 * max(f_band[1], f_top_test)
        if records:
            f_max = min(f_max, min(0.5 / r.dt for r in records))
    if modes is None:
        modes = solve_range(model, f_max)
    keep = np.asarray(modes.freq_hz) > 0.5            # drop rigid-body roots
    model_f = np.asarray(modes.freq_hz)[keep]
    model_index = np.nonzero(keep)[0]
    if model_f.size == 0:
        raise ModelError("the model has no elastic modes below "
                         f"{f_max:.1f} Hz to compare with")
    node_pos = _manifest_node_positions(manifest, channels, modes)
    shapes_kept = modes.shapes[keep]

    class _Kept:                                      # modes restricted to `keep`
        shapes = shapes_kept
    kept = _Kept()

    zeta, source = _record_damping(damping, ident)
    sim = _model_records(records, model_f, zeta, strike, kept, node_pos, test_f, test_ranges,
                         f_band, prominence, modal_only, rating_window, window_fraction)
    pairing = _pair(manifest, ident, records, sim, test_f, model_f, zeta, strike, kept,
                    node_pos, notes)
    merr = modal_error(test_f, model_f, pairing, test_ranges)
    mode_rows = _mode_rows(ident, freqs_given, pairing, merr, test_f, test_ranges, test_modes,
                           model_f, model_index, sim.sensors_seen)
    in_band = [int(model_index[j]) + 1 for j in pairing.unpaired_model
               if f_band[0] <= model_f[j] <= f_band[1]]
    unpaired_detail = []
    if ident is not None and records and not freqs_given and not modal_only:
        unpaired_detail = _unpaired_model_detail(
            [j for j in pairing.unpaired_model if f_band[0] <= model_f[j] <= f_band[1]],
            model_f, model_index, sim.predicted, ident,
            [(test_f[i], ident.modes[i].zeta, int(model_index[j]) + 1)
             for i, j in zip(pairing.test_index, pairing.model_index)])
        count = {v: sum(d["verdict"] == v for d in unpaired_detail)
                 for v in ("model", "either", "test")}
        if unpaired_detail:
            notes.append(f"{len(unpaired_detail)} model mode(s) in the band have no measured "
                         f"partner (they do not count): {count['model']} the test should "
                         f"have seen (the model has a mode the structure does not show, or a "
                         f"wrong one), {count['either']} near the noise floor or overlapping "
                         f"a measured mode (the test may have missed them), {count['test']} "
                         f"below the noise floor at every sensor or closer to a measured mode "
                         f"than the identification resolves (the test could not see them)")
    if merr.n_unpaired:
        notes.append(f"{merr.n_unpaired} measured mode(s) have no model partner and count "
                     f"100 % each")
    return CompareResult(
        test=manifest.test.name, kind=manifest.test.kind, manifest=manifest.path, model="",
        model_hash=None, error=float(merr.error), channels=sim.channel_results, modes=mode_rows,
        model_frequencies=np.asarray(model_f), pairing_basis=pairing.basis,
        unpaired_model=in_band, unpaired_model_detail=unpaired_detail,
        identification=ident, damping=zeta if records else None,
        damping_source=source if records else None,
        similarity_matrix=pairing.similarity_matrix,
        settings={"f_band_hz": list(f_band), "f_max_hz": float(f_max), "strike_s": float(strike)}, notes=notes)


def _impact_channels(manifest, notes):
    """(response channels, force channels) of an impact test: grid sensors
    only; a force channel is the strike's record (a hammer), not a response."""
    channels = [ch for ch in manifest.channels]
    for ch in channels:
        if ch.location != "grid":
            raise ManifestError(f"{manifest.path}:{ch.line}: [[channel]] {ch.index + 1} "
                                f"{ch.name!r}: an impact test compares grid sensors; "
                                f"'{ch.location}' channels need a transient test")
    forces = [ch for ch in channels if ch.quantity == "force"]
    channels = [ch for ch in channels if ch.quantity != "force"]
    if forces and len(forces) > 1:
        notes.append(f"{len(forces)} force channels: the strike is taken from "
                     f"{forces[0].name!r}")
    return channels, forces


def _test_records(manifest, channels, forces, identification, f_top_test, notes):
    """(identification or None, prepared test records, the band [Hz]): the
    band from the manifest's [[frequency]] entries, else from what the
    identification says the records support, capped below Nyquist."""
    freqs_given = manifest.frequencies
    ident = None
    records = []
    if channels:
        ident, aligned = _identify(manifest, channels, forces, identification)
        notes.extend(ident.notes)
    if f_top_test > 0:
        f_band = (max(1.0, 0.5 * min(fr.hz_range[0] if fr.hz_range else fr.hz
                                     for fr in freqs_given)), 1.15 * f_top_test)
    elif ident is not None:
        f_band = (ident.band[0], ident.f_supported)
    else:
        f_band = (2.0, 200.0)
    for ch in channels:
        records.append(_prepare_test_record(ch, 0.0, f_band, aligned[ch.name]))
    if records:
        nyquist = min(0.5 / r.dt for r in records)
        f_band = (f_band[0], min(f_band[1], 0.9 * nyquist))
    return ident, records, f_band


def _measured_modes(manifest, ident, f_band, notes):
    """(frequencies [Hz], their ranges or None, (mode number, label)) of the
    test: the manifest's [[frequency]] entries, else the identified modes."""
    freqs_given = manifest.frequencies
    if freqs_given:
        return (np.array([fr.hz for fr in freqs_given]), [fr.hz_range for fr in freqs_given],
                [(fr.mode, fr.label) for fr in freqs_given])
    if ident is None or not ident.modes:
        floors = ", ".join(f"{c.name} {c.noise_floor:.3g}" for c in (
            ident.channels if ident else []) if c.usable)
        raise InputError(f"{manifest.path}: no mode identified with confidence in the "
                         f"channels between {f_band[0]:.1f} and {f_band[1]:.1f} Hz (a mode "
                         f"must be stable across model orders, above the noise floor and "
                         f"seen in two channels; noise floors: {floors or 'none'}), and "
                         f"the manifest has no [[frequency]] entries")
    test_f = np.array([m.f_hz for m in ident.modes])
    notes.append(f"measured modes: {test_f.size} identified in the channels (ERA, stable "
                 f"across model orders and channels, above the noise floor) between "
                 f"{f_band[0]:.1f} and {f_band[1]:.1f} Hz")
    return test_f, [None] * test_f.size, [(k + 1, None) for k in range(test_f.size)]


def _manifest_node_positions(manifest, channels, modes):
    """Node rows of every GRID the manifest names (channels, excitations,
    [[frequency]] and [[shape]] entries), an unknown GRID an error at its
    manifest line."""
    grids, where = [], []
    for ch in channels:
        grids.append(ch.grid)
        where.append((manifest.path, ch.line_of("grid"), f"[[channel]] {ch.index + 1} "
                      f"{ch.name!r}", "grid"))
        if ch.excitation is not None:
            grids.append(ch.excitation.grid)
            where.append((manifest.path, ch.excitation.line,
                          f"[[channel]] {ch.index + 1} {ch.name!r} excitation", "grid"))
    for k, fr in enumerate(manifest.frequencies):
        if fr.grid is not None:
            grids.append(fr.grid)
            where.append((manifest.path, fr.line, f"[[frequency]] {k + 1}", "grid"))
    for k, sh in enumerate(manifest.shapes):
        grids.append(sh.grid)
        where.append((manifest.path, sh.line, f"[[shape]] {k + 1}", "grid"))
    if manifest.frequencies or manifest.shapes:
        lines = LineIndex(manifest.path.read_text(encoding="utf-8"))
        for k in range(len(where)):
            path_, line, label, key = where[k]
            for table in ("frequency", "shape"):
                prefix = f"[[{table}]] "
                if label.startswith(prefix):
                    index = int(label[len(prefix):]) - 1
                    where[k] = (path_, lines.line(table, index, key), label, key)
    return _node_positions(modes, grids, where)


def _record_damping(damping, ident):
    """(modal damping ratio of the model records, where it comes from)."""
    finite = [m.zeta for m in ident.modes] if ident is not None else []
    finite = [z for z in finite if np.isfinite(z) and z > 0]
    if damping is not None:
        return float(damping), "given"
    if finite:
        return (float(np.clip(np.median(finite), *_DAMPING_LIMITS)),
                f"median of {len(finite)} identified modes")
    return DEFAULT_DAMPING, "default"


class _ModelRecords:
    """What `_model_records` gives: per-channel ratings, the pairing vectors
    (test and model, per record and mode), the channels that saw each test
    mode, and per record (record, unit responses, residues, scale)."""

    def __init__(self, n_test):
        self.channel_results = []
        self.test_vectors = self.model_vectors = None
        self.sensors_seen = [[] for _ in range(n_test)]
        self.predicted = []


def _model_records(records, model_f, zeta, strike, kept, node_pos, test_f, test_ranges, f_band,
                   prominence, modal_only, rating_window, window_fraction):
    """The model's record at each test channel (its modes' strike responses
    at the channel's rate, CFC and residues, scaled to the test's spectral
    norm), the pairing vectors and, unless ``modal_only``, each channel's
    rating."""
    sim = _ModelRecords(test_f.size)
    if not records:
        return sim
    test_vectors = np.zeros((len(records), test_f.size))
    model_vectors = np.zeros((len(records), model_f.size))
    pure = np.zeros((len(records), model_f.size))
    cache = {}
    for s, rec in enumerate(records):
        ch = rec.channel
        key = (rec.dt, rec.t.size, ch.cfc)
        if key not in cache:
            unit = strike_response(model_f, zeta, rec.t, strike)
            if ch.cfc is not None:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", _sig.SamplingWarning)
                    unit = _sig.cfc_filter(unit.T, rec.dt, ch.cfc).T
            mode_peak = np.empty(model_f.size)
            for j in range(model_f.size):
                fj, aj = _sig.amplitude_spectrum(unit[j], rec.dt, pad_factor=_PAD)
                mode_peak[j] = _peak_near(fj, aj, model_f[j], rel=0.01)
            cache[key] = (unit, mode_peak)
        unit, mode_peak = cache[key]
        phi_s = _shape_at(kept, node_pos, ch.grid, ch.direction)
        if ch.excitation is not None:
            phi_e = _shape_at(kept, node_pos, ch.excitation.grid, ch.excitation.direction)
        else:
            phi_e = phi_s
        residue = phi_s * phi_e
        x_model = residue @ unit
        f_m, spec_m = _sig.amplitude_spectrum(x_model, rec.dt, pad_factor=_PAD)
        norm_m = float(np.linalg.norm(spec_m[rec.band])) or 1.0
        scale = rec.norm / norm_m
        x_model = scale * x_model
        spec_m = scale * spec_m
        sim.predicted.append((rec, unit, residue, scale))
        # pairing vectors, each divided by its channel's spectral norm (the
        # unknown strike force of each record cancels); the model's through the
        # same peak reading of its own spectrum as the test's
        width = 1.0 / max(rec.t[-1], rec.dt)
        pure[s] = np.abs(residue) * mode_peak / norm_m
        for j in range(model_f.size):
            model_vectors[s, j] = _peak_near(f_m, spec_m, model_f[j], width=width) \
                / (scale * norm_m)
        for i, f_i in enumerate(test_f):
            test_vectors[s, i] = _peak_near(rec.f, rec.spectrum, f_i, test_ranges[i],
                                            width=width) / rec.norm
        pk_t = _sig.pick_peaks(rec.f, rec.spectrum, prominence, *_band_of(rec, f_band))
        pk_m = _sig.pick_peaks(f_m, spec_m, prominence, *_band_of(rec, f_band))
        for i, f_i in enumerate(test_f):
            lo, hi = (test_ranges[i] if test_ranges[i] else (f_i, f_i))
            half = max(0.005 * f_i, width)
            near = (pk_t.frequency >= lo - half) & (pk_t.frequency <= hi + half)
            if near.any():
                sim.sensors_seen[i].append(ch.name)
        if modal_only:
            continue
        cr = _rate_channel(ch, rec.t, rec.x, rec.t, x_model, 0.0,
                           min(rating_window, rec.t[-1]), window_fraction)
        cr.spectrum_f = rec.f
        cr.spectrum_test = rec.spectrum
        cr.spectrum_model = spec_m
        cr.test_peaks = pk_t.frequency
        cr.model_peaks = pk_m.frequency
        cr.scale = float(scale)
        sim.channel_results.append(cr)
    # a mode's own residues say whether the sensors can see it at all: give each
    # model vector the norm of the mode's pure contribution (observability)
    total_norm = np.linalg.norm(model_vectors, axis=0)
    pure_norm = np.linalg.norm(pure, axis=0)
    sim.model_vectors = model_vectors * np.where(total_norm > 0, pure_norm / np.where(
        total_norm > 0, total_norm, 1.0), 0.0)
    sim.test_vectors = test_vectors
    return sim


def _pair(manifest, ident, records, sim, test_f, model_f, zeta, strike, kept, node_pos, notes):
    """Test modes to model modes, on the best basis the manifest allows:
    measured shapes (two or more points per mode), the identified modes'
    fitted amplitudes, the records' spectral amplitudes, the observability at
    each [[frequency]]'s grid, or frequency alone."""
    freqs_given = manifest.frequencies
    n_shape = {}
    for sh in manifest.shapes:
        n_shape[sh.mode] = n_shape.get(sh.mode, 0) + 1
    if freqs_given and all(n_shape.get(fr.mode, 0) >= 2 for fr in freqs_given):
        dofs = sorted({(sh.grid, sh.direction.vector, sh.direction.rotational)
                       for sh in manifest.shapes})
        dof_index = {d: k for k, d in enumerate(dofs)}
        tv = np.full((len(dofs), test_f.size), np.nan)
        mode_pos = {fr.mode: i for i, fr in enumerate(freqs_given)}
        for sh in manifest.shapes:
            tv[dof_index[(sh.grid, sh.direction.vector, sh.direction.rotational)],
               mode_pos[sh.mode]] = sh.value
        mv = np.zeros((len(dofs), model_f.size))
        for d, (grid, vec, rot) in enumerate(dofs):
            off = 3 if rot else 0
            mv[d] = kept.shapes[:, node_pos[grid], off:off + 3] @ np.asarray(vec)
        return pair_modes(test_f, model_f, tv, mv, basis="shape")
    if records and not freqs_given:
        # identified modes: the fitted amplitudes per channel against the model modes'
        # predicted decays, the strike force of each record estimated
        return _identified_pairing(ident, sim.predicted, model_f, zeta, strike).pairing
    if records:
        return pair_modes(test_f, model_f, sim.test_vectors, sim.model_vectors,
                          basis="amplitude")
    if freqs_given and all(fr.grid is not None for fr in freqs_given):
        tv = np.full((len(freqs_given), test_f.size), np.nan)
        mv = np.zeros((len(freqs_given), model_f.size))
        for i, fr in enumerate(freqs_given):
            tv[i, i] = 1.0
            mv[i] = np.abs(_shape_at(kept, node_pos, fr.grid, fr.direction))
        notes.append("paired by observability at each mode's 'grid'/'direction' (no "
                     "channels or shapes in the manifest)")
        return pair_modes(test_f, model_f, tv, mv, basis="amplitude")
    notes.append("paired by frequency only: give [[shape]] entries, channels or "
                 "'grid'/'direction' per [[frequency]] to pair by shape")
    return pair_modes(test_f, model_f, basis="frequency")


def _mode_rows(ident, freqs_given, pairing, merr, test_f, test_ranges, test_modes, model_f,
               model_index, sensors_seen):
    """One `ModeComparison` per test mode (its partner, error, similarity,
    the channels that saw it, its identified damping)."""
    ident_f = [m.f_hz for m in ident.modes] if ident is not None else []
    rows = []
    partner = dict(zip(pairing.test_index.tolist(), pairing.model_index.tolist()))
    for i, (number, label) in enumerate(test_modes):
        j = partner.get(i)
        f_model = float(model_f[j]) if j is not None else math.nan
        damp = math.nan
        if freqs_given and ident_f:
            k = int(np.argmin(np.abs(np.asarray(ident_f) - test_f[i])))
            if abs(ident_f[k] - test_f[i]) <= 0.03 * test_f[i]:
                damp = ident.modes[k].zeta
        elif not freqs_given:
            damp = ident.modes[i].zeta
            sensors_seen[i] = list(ident.modes[i].channels)
        rows.append(ModeComparison(
            mode=int(number), label=label, f_test=float(test_f[i]), f_range=test_ranges[i],
            model_mode=None if j is None else int(model_index[j]) + 1, f_model=f_model,
            error=float(merr.per_mode[i]),
            signed_error=(f_model - test_f[i]) / test_f[i] if j is not None else math.nan,
            similarity=float(pairing.similarity_matrix[i, j]) if j is not None else math.nan,
            sensors=sensors_seen[i], damping=damp))
    return rows


def identified_arrays(ident, channel_names):
    """(amplitude, its sigma, seen (n_channel, n_test), noise floor (n_channel,),
    t_start, decay dt, samples (n_channel, 1 each)) of the identified modes at
    the named channels, for :func:`bajadyn.compare.modes.pair_identified`; nan
    amplitudes (and an infinite floor) where a channel was not usable."""
    n_c, n_t = len(channel_names), len(ident.modes)
    amp = np.full((n_c, n_t), np.nan)
    amp_sigma = np.full((n_c, n_t), np.nan)
    seen = np.zeros((n_c, n_t), dtype=bool)
    floor = np.full(n_c, np.inf)
    t_start, dt, n = np.zeros((n_c, 1)), np.ones((n_c, 1)), np.ones((n_c, 1))
    for s, name in enumerate(channel_names):
        ci = ident.channel(name)
        if not ci.usable:
            continue
        floor[s] = ci.noise_floor
        t_start[s], dt[s], n[s] = ci.t_start, ci.decay_dt, ci.n_samples
        for i, m in enumerate(ident.modes):
            amp[s, i] = m.amplitude.get(name, np.nan)
            amp_sigma[s, i] = m.amplitude_sigma.get(name, ci.noise_floor)
            seen[s, i] = name in m.per_channel
    return amp, amp_sigma, seen, floor, t_start, dt, n


def _identified_pairing(ident, predicted, model_f, zeta, strike):
    """compare.modes.pair_identified on the identification and the model records'
    residues (unit strike of ``strike`` s, damping ``zeta``)."""
    names = [rec.channel.name for rec, *_ in predicted]
    amp, amp_sigma, seen, floor, t_start, dt, n = identified_arrays(ident, names)
    residues = np.array([residue for _, _, residue, _ in predicted])
    unit_peak = mode_decay_peak(model_f, zeta, strike, t_start, dt, n)
    return pair_identified([m.f_hz for m in ident.modes], amp, seen, floor, model_f, residues,
                           unit_peak, ident.settings["snr_min"], ident.settings["min_channels"],
                           amplitude_sigma=amp_sigma)


def _unpaired_model_detail(unpaired, model_f, model_index, predicted, ident, paired=()):
    """Why each unpaired model mode in the band has no measured partner: its
    predicted signal-to-noise ratio at each sensor (the mode's own part of the
    scaled model record, read like the identification reads a test mode,
    over that channel's noise floor). ``verdict`` "model": predicted at least
    3x the identification's threshold at the sensors a mode needs, so the
    test would have seen it and the model has a mode the structure does not
    show (or a wrong one); "either": between 1x and 3x, the test may have
    missed it (also when it lies inside the half-power band ``f (1 +- zeta)``
    of a measured mode that has a partner: overlapping modes); "test": below
    the threshold, or within the identification's frequency tolerance across
    channels (``df_rel``) of such a mode, the test could not see it: poles that
    close are one mode to the method. ``paired``: (measured frequency [Hz],
    its damping ratio, the model mode number of its partner)."""
    need = ident.settings["min_channels"]
    snr_min = ident.settings["snr_min"]
    df_rel = ident.settings["df_rel"]
    out = []
    for j in unpaired:
        snr = {}
        for rec, unit, residue, scale in predicted:
            ci = ident.channel(rec.channel.name)
            if not ci.usable or not np.isfinite(ci.noise_floor) or ci.noise_floor <= 0:
                continue
            k0 = int(round(ci.t_start / rec.dt))
            part = scale * residue[j] * unit[j, k0:]
            snr[rec.channel.name] = _ident.peak_amplitude(part, rec.dt, model_f[j]) \
                / ci.noise_floor
        seen = sorted(snr.values(), reverse=True)
        second = seen[need - 1] if len(seen) >= need else 0.0
        gap, f_near, z_near, n_near = min(
            ((abs(f - model_f[j]), f, z, n) for f, z, n in paired), default=(math.inf,) * 4)
        if gap <= df_rel * model_f[j]:
            verdict = "test"
            why = (f"{100 * gap / model_f[j]:.2f} % from the measured mode at {f_near:.2f} Hz "
                   f"(paired with model mode {n_near}), within the identification's "
                   f"{100 * df_rel:g} % tolerance across channels: the test cannot separate "
                   f"the two")
        elif math.isfinite(gap) and gap <= z_near * f_near and second >= snr_min:
            verdict = "either"
            why = (f"inside the half-power band of the measured mode at {f_near:.2f} Hz "
                   f"(damping {100 * z_near:.2f} %, paired with model mode {n_near}; "
                   f"predicted signal-to-noise {second:.1f}): overlapping modes, the test may "
                   f"have missed it")
        elif second >= 3.0 * snr_min:
            verdict = "model"
            why = (f"the test should have seen it (predicted signal-to-noise {second:.1f} at "
                   f"{need} sensor(s), 3x the identification's threshold): the model has a "
                   f"mode the structure does not show, or a wrong one")
        elif second >= snr_min:
            verdict = "either"
            why = (f"near the test's noise floor (predicted signal-to-noise {second:.1f}): "
                   f"the test may have missed it")
        else:
            verdict = "test"
            why = (f"below the test's noise floor at the sensors (best predicted "
                   f"signal-to-noise {seen[0] if seen else 0.0:.1f}): the test could not "
                   f"see it")
        out.append({"model_mode": int(model_index[j]) + 1, "f_model_hz": float(model_f[j]),
                    "predicted_snr": snr, "verdict": verdict, "why": why})
    return out


def solve_range(model, f_max, n_start=40, n_limit=640):
    """Every mode of ``model`` below ``f_max`` [Hz]: the requested count starts at
    ``n_start`` and doubles until fewer modes than asked come back (the range
    is covered) or ``n_limit`` is reached. Cheaper than one large request
    (ARPACK's cost grows with the number of vectors asked for).

    Returns
    -------
    ModalResult
    """
    from ..modal import solve_modes

    n = n_start
    while True:
        modes = solve_modes(model, n_modes=n, f_range=(0.0, float(f_max)))
        if modes.n_mode < n or n >= n_limit:
            return modes
        n *= 2


def _band_of(rec, f_band):
    return f_band[0], min(f_band[1], 0.5 / rec.dt)


# --------------------------------------------------------------------------
# per-channel rating (both kinds)
# --------------------------------------------------------------------------

def _rate_channel(ch, t_test, x_test, t_model, x_model, t_start, t_end, window_fraction):
    unit_si = _QUANTITY_SI[ch.quantity][1 if (ch.direction is not None
                                             and ch.direction.rotational) else 0]
    if ch.location == "grid":
        location = f"grid {ch.grid} {ch.direction.label}"
    elif ch.location == "element":
        location = f"element {ch.element}"
    elif ch.location == "belt":
        location = f"belt {ch.belt} point {ch.point}"
    else:
        location = f"segment {ch.segment} {ch.axis} ({ch.frame})"
    notes = []
    try:
        grid, ref, cmp_ = to_rating_grid(t_test, x_test, t_model, x_model, t_start, t_end)
    except ValueError as exc:
        raise InputError(f"{ch.manifest}:{ch.line}: [[channel]] {ch.index + 1} "
                         f"{ch.name!r}: test and model do not overlap in time ({exc})") from None
    rating = None
    if grid.size >= 20:
        rating = iso18571(ref, cmp_, ISO18571_DT)
    else:
        notes.append("fewer than 20 samples in common: not rated")
    peak = compare_peaks(grid, ref, grid, cmp_, mode="abs")
    worst, level = _worst_window(grid, ref, cmp_, window_fraction)
    return ChannelComparison(name=ch.name, quantity=ch.quantity, unit=unit_si,
                             location=location, cfc=ch.cfc, t=grid, test=ref, model=cmp_,
                             rating=rating, peak=peak, worst_window=worst,
                             worst_level=level, notes=notes)


def _worst_window(t, ref, cmp_, fraction):
    """Interval of width ``fraction`` of the span with the largest mean |ref - cmp|."""
    n = t.size
    width = int(max(3, round(fraction * n)))
    if width >= n:
        return (float(t[0]), float(t[-1])), float(np.mean(np.abs(ref - cmp_)))
    diff = np.abs(ref - cmp_)
    c = np.concatenate([[0.0], np.cumsum(diff)])
    means = (c[width:] - c[:-width]) / width
    k = int(np.argmax(means))
    scale = float(np.max(np.abs(ref))) or 1.0
    return (float(t[k]), float(t[k + width - 1])), float(means[k] / scale)


# --------------------------------------------------------------------------
# transient
# --------------------------------------------------------------------------

def _si_factor(units_text, ch):
    if not units_text:
        return 1.0
    key = normalise_unit(units_text)
    if key is None:
        raise InputError(f"results dataset for channel {ch.name!r} has unknown units "
                         f"{units_text!r}")
    quantity, factor, _ = UNITS[key]
    if quantity != ch.quantity:
        raise InputError(f"results dataset for channel {ch.name!r} is in {units_text!r} "
                         f"({quantity}), the channel measures {ch.quantity}")
    return factor


def _model_channel(res, ch, path, table="channel", belts=None):
    """(t [s], values SI) of channel (or peak) ``ch`` from an open Results
    (``belts``: :func:`bajadyn.compare.transient.belt_layout` of the
    occupant file, for ``belt`` channels)."""
    t = res.time
    name = f"channel/{ch.name}"
    if name in res:
        values = np.asarray(res.get(name), dtype=np.float64)
        return t[:values.shape[0]], values * _si_factor(res.units(name), ch)
    where = f"{ch.manifest}:{ch.line}: [[{table}]] {ch.index + 1} {ch.name!r}"
    if ch.location == "grid":
        rot = ch.direction.rotational
        if rot and ch.quantity != "displacement":
            raise InputError(f"{where}: the results layout holds rotations only as "
                             f"/node/rotation (displacement); no {ch.quantity}")
        if ch.quantity == "acceleration" and not rot and "instrument/node_acceleration" in res:
            # a node accelerometer (PARAM,ACCGRID): filtered at the solver step,
            # where the output frames' /node/acceleration aliases
            ids = np.asarray(res.get("instrument/node_id"))
            hit = np.nonzero(ids == ch.grid)[0]
            if hit.size:
                ds = "instrument/node_acceleration"
                t_i = np.asarray(res.get("instrument/time"), dtype=np.float64)
                values = np.asarray(res.get(ds)[:, int(hit[0]), :], dtype=np.float64) @ \
                    np.asarray(ch.direction.vector)
                return t_i[:values.shape[0]], values * _si_factor(res.units(ds), ch)
        ds = "node/rotation" if rot else f"node/{ch.quantity}"
        if ch.quantity == "force" or ds not in res:
            raise InputError(f"{where}: {path} has no /{ds} (and no /{name})")
        ids = np.asarray(res.get("mesh/node_id"))
        k = int(np.searchsorted(ids, ch.grid))
        if k >= ids.size or ids[k] != ch.grid:
            raise InputError(f"{where}: GRID {ch.grid} is not in {path}")
        values = np.asarray(res.get(ds)[:, k, :], dtype=np.float64) @ np.asarray(
            ch.direction.vector)
        return t[:values.shape[0]], values * _si_factor(res.units(ds), ch)
    if ch.location == "element":
        if ch.quantity != "force":
            raise InputError(f"{where}: element channels are axial forces (quantity "
                             f"'force'), got {ch.quantity!r}")
        for fam in ("belt", "rod", "beam", "spring"):
            ids_name = f"mesh/{fam}/element_id"
            ds = f"element/{fam}/force"
            if ids_name in res and ds in res:
                ids = np.asarray(res.get(ids_name))
                hit = np.nonzero(ids == ch.element)[0]
                if hit.size:
                    data = res.get(ds)
                    values = np.asarray(data[:, int(hit[0])], dtype=np.float64)
                    if values.ndim > 1:
                        values = values[:, 0]
                    return t[:values.shape[0]], values * _si_factor(res.units(ds), ch)
        raise InputError(f"{where}: element {ch.element} has no force history in {path} "
                         f"(looked in /element/{{belt,rod,beam,spring}}/force)")
    if ch.location == "belt":
        return belt_history(res, ch, where, belts)
    return segment_history(res, ch, where)


def _uniform(t, x):
    if _sig.is_uniform(t, rtol=1e-4):
        return t, x, (t[-1] - t[0]) / (t.size - 1)
    dt = float(np.median(np.diff(t)))
    grid = _sig.uniform_grid(t[0], t[-1], dt)
    return grid, _sig.resample(t, x, grid, method="linear"), dt


def _occupant_of(occupant, inputs, manifest):
    """The occupant file whose belts a ``belt`` channel reads: the one given
    (or run), else the results file's own input when its SHA-256 matches;
    None when the manifest has no belt location or none is known."""
    if not any(c.location == "belt" for c in (*manifest.channels, *manifest.peaks)):
        return None
    if occupant is not None:
        return occupant
    for name, sha in inputs.items():
        if str(name).lower().endswith(".ain") and Path(name).is_file():
            if _file_hash(name).split(":", 1)[1] == str(sha).split(":")[-1]:
                return name
    return None


def _compare_transient(path, manifest, window_fraction, occupant=None):
    from ..results import open_results

    belts = belt_layout(occupant) if occupant is not None else None
    channels = []
    try:
        res_cm = open_results(path)
    except BajadynError:
        raise
    except OSError as exc:
        raise InputError(f"{path}: not a readable results file: {exc}") from None
    notes = []
    with res_cm as res:
        if not res.complete:
            notes.append(f"results status is {res.status!r}: compared over the frames written")
        for ch in manifest.channels:
            data = load_channel(ch, manifest.test.t0)
            t_m, x_m = _model_channel(res, ch, path, belts=belts)
            t_t, x_t = data.t, data.values
            if ch.cfc is not None:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", _sig.SamplingWarning)
                    t_t, x_t, dt_t = _uniform(t_t, x_t)
                    x_t = _sig.cfc_filter(x_t, dt_t, ch.cfc)
                    t_m, x_m, dt_m = _uniform(t_m, x_m)
                    x_m = _sig.cfc_filter(x_m, dt_m, ch.cfc)
            channels.append(_rate_channel(ch, t_t, x_t, t_m, x_m, None, None,
                                          window_fraction))
        peaks = []
        for pk in manifest.peaks:
            t_m, x_m = _model_channel(res, pk, path, table="peak", belts=belts)
            if pk.cfc is not None:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", _sig.SamplingWarning)
                    t_m, x_m, dt_m = _uniform(t_m, x_m)
                    x_m = _sig.cfc_filter(x_m, dt_m, pk.cfc)
            peaks.append(rate_peak(pk, t_m, x_m))
    # diagnose.md: 1 - rating per channel, the relative error per [[peak]], one mean
    errors = [1.0 - c.rating.overall for c in channels if c.rating is not None]
    errors += [p.error for p in peaks]
    if not errors:
        raise InputError(f"{manifest.path}: no channel could be rated and there is no [[peak]]")
    error = float(np.mean(errors))
    return CompareResult(test=manifest.test.name, kind="transient", manifest=manifest.path,
                         model=str(path), model_hash=None, error=error, channels=channels,
                         peaks=peaks, notes=notes)
