"""What a modal diagnosis fits to: the measured modes of a test.

Contract
--------
`ModalTarget` holds plain arrays: measured frequencies (values or
``[min, max]`` ranges), optional measured vectors at sensor components
(mode-shape components from ``[[shape]]``, or spectral peak amplitudes
identified from impact channels), and the scatter the residuals are
scaled by.  `target_from_manifest` builds one from a test manifest
(docs/compare.md, "The test manifest"):

* ``[[frequency]]`` entries give the modes; ``[[shape]]`` entries give
  shape components (pairing and shape residuals on the ``"shape"`` basis);
* an ``impact`` test with ``[[channel]]`` records and no ``[[frequency]]``
  entries: with the baseline model, the modes compare identifies in the
  records (`target_from_identification`, basis ``"identified"``: what
  ``bajadyn diagnose`` uses, so that fit and compare judge the same modes
  paired the same way); without a model, each grid
  channel's record goes through
  `bajadyn.compare.signals.identify_modes`; peaks of different channels
  within `CLUSTER_TOLERANCE` of each other are one mode, whose frequency is
  the median and whose range is the spread over the channels; the peak
  amplitudes at the sensors are the ``"amplitude"`` basis (paired against
  the model's driving-point residues, as compare does).

Scatter (the sigma of the residuals)
------------------------------------
* A measured range: residual 0 inside it (as the error of docs/compare.md),
  the distance outside it divided by ``max(half width, FREQUENCY_FLOOR f)``.
* A single value: ``FREQUENCY_SCATTER f`` (0.5 %, a typical repeatability
  of impact-test frequencies), unless the caller gives another.
* Shape components: each measured vector is normalised to unit length;
  the residual of a component is ``(x - alpha a) sqrt(n_c) / SHAPE_SCATTER``
  with ``a`` the unit model vector, ``alpha`` its best scale and
  ``SHAPE_SCATTER`` = 5 % of the vector's RMS component, so that
  ``sum r^2 = n_c (1 - MAC) / SHAPE_SCATTER^2``.
"""
import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError

FREQUENCY_SCATTER = 0.005
FREQUENCY_FLOOR = 0.002
SHAPE_SCATTER = 0.05
CLUSTER_TOLERANCE = 0.03
#: Least sigma_f of an identified mode, relative to its frequency: a test's frequencies
#: repeat to about 0.5 % between set-ups (temperature, mounting, sensor mass), which the
#: scatter within one set of records does not show.
IDENTIFIED_FLOOR = FREQUENCY_SCATTER

_AXES = {"x": (0, (1.0, 0.0, 0.0)), "y": (1, (0.0, 1.0, 0.0)), "z": (2, (0.0, 0.0, 1.0))}


@dataclass(frozen=True, eq=False)
class ModalTarget:
    """Measured modes.  n_test modes, n_comp sensor components.

    Attributes
    ----------
    name : str
        Test name.
    f_test : ndarray (n_test,) [Hz]
        Measured value (middle of a range).
    f_range : ndarray (n_test, 2) [Hz]
        ``[min, max]``; nan for single values.
    sigma_f : ndarray (n_test,) [Hz]
        Scale of the frequency residuals (module docstring).
    comp_grid : ndarray (n_comp,) int64
        GRID id of each measured component.
    comp_dir : ndarray (n_comp, 3)
        Unit direction in basic; ``comp_rot`` (n_comp,) bool for rotations.
    vectors : ndarray (n_comp, n_test) or None
        Shape components or peak amplitudes; nan = not measured.
    basis : str
        ``"shape"``, ``"amplitude"`` or ``"frequency"``.
    exc_grid, exc_dir, exc_rot : arrays (n_comp,), (n_comp, 3), (n_comp,)
        Struck point of each sensor (amplitude basis).
    shape_scatter : float
    labels : tuple of str
    reading : IdentifiedReading or None
        Basis ``"identified"``: how the records were read (the amplitudes'
        sigmas, which channel saw which mode, noise floors, decay windows),
        for `bajadyn.compare.modes.pair_identified`; ``vectors`` are the
        fitted amplitudes.
    """

    name: str
    f_test: np.ndarray
    f_range: np.ndarray
    sigma_f: np.ndarray
    comp_grid: np.ndarray
    comp_dir: np.ndarray
    comp_rot: np.ndarray
    vectors: object
    basis: str
    exc_grid: np.ndarray
    exc_dir: np.ndarray
    exc_rot: np.ndarray
    shape_scatter: float = SHAPE_SCATTER
    labels: tuple = ()
    reading: object = None

    @property
    def n_test(self):
        return len(self.f_test)

    @property
    def ranges(self):
        """List for `bajadyn.compare.modes.modal_error` (None for single values)."""
        return [None if np.isnan(r[0]) else (float(r[0]), float(r[1])) for r in self.f_range]

    @property
    def n_residual(self):
        n = self.n_test
        if self.vectors is not None and self.basis not in ("frequency", "identified"):
            n += int(np.isfinite(self.vectors).sum())
        return n


@dataclass(frozen=True, eq=False)
class IdentifiedReading:
    """How compare's identification read each channel (basis ``"identified"``).

    amplitude_sigma, seen (n_comp, n_test); noise_floor (n_comp,); t_start,
    decay_dt, n_samples (n_comp, 1) [s, s, -]; zeta: the model records'
    damping; strike_s [s]; snr_min, need: the identification's threshold and
    channel count; n_model: model modes to solve (the baseline's below twice the
    highest identified frequency, the candidates of `pair_identified`, plus 4)."""

    amplitude_sigma: np.ndarray
    seen: np.ndarray
    noise_floor: np.ndarray
    t_start: np.ndarray
    decay_dt: np.ndarray
    n_samples: np.ndarray
    zeta: float
    strike_s: float
    snr_min: float
    need: int
    n_model: int = 0

    def unit_peak(self, f_model):
        """(n_comp, n_model): `bajadyn.compare.modes.mode_decay_peak` of model modes."""
        from ..compare.modes import mode_decay_peak
        return mode_decay_peak(f_model, self.zeta, self.strike_s, self.t_start, self.decay_dt,
                               self.n_samples)


def frequency_sigma(f_test, f_range, scatter=FREQUENCY_SCATTER, floor=FREQUENCY_FLOOR):
    """sigma_f (module docstring)."""
    f_test = np.asarray(f_test, float)
    f_range = np.asarray(f_range, float).reshape(-1, 2)
    half = 0.5 * (f_range[:, 1] - f_range[:, 0])
    return np.where(np.isnan(half), scatter * f_test, np.maximum(half, floor * f_test))


def make_target(f_test, f_range=None, comp_grid=(), comp_dir=None, comp_rot=None, vectors=None,
                basis=None, exc_grid=None, exc_dir=None, exc_rot=None, name="test",
                frequency_scatter=FREQUENCY_SCATTER, shape_scatter=SHAPE_SCATTER, labels=()):
    """A `ModalTarget` from arrays (the Python entry for data that are not a manifest).

    ``f_range`` (n_test, 2) with nan rows for single values; ``comp_dir``
    (n_comp, 3) unit vectors; ``vectors`` (n_comp, n_test).  ``basis``
    defaults to ``"shape"`` with vectors, ``"frequency"`` without.
    """
    f_test = np.asarray(f_test, float)
    n = len(f_test)
    f_range = np.full((n, 2), np.nan) if f_range is None else np.asarray(f_range, float).reshape(n, 2)
    comp_grid = np.asarray(comp_grid, np.int64)
    nc = len(comp_grid)
    comp_dir = np.zeros((nc, 3)) if comp_dir is None else np.asarray(comp_dir, float).reshape(nc, 3)
    norm = np.linalg.norm(comp_dir, axis=1)
    comp_dir = comp_dir / np.where(norm > 0, norm, 1.0)[:, None]
    comp_rot = np.zeros(nc, bool) if comp_rot is None else np.asarray(comp_rot, bool)
    if vectors is not None:
        vectors = np.asarray(vectors, float).reshape(nc, n)
    if basis is None:
        basis = "shape" if vectors is not None and nc else "frequency"
    if basis != "frequency" and (vectors is None or nc == 0):
        raise ValueError(f"basis {basis!r} needs vectors at sensor components")
    exc_grid = comp_grid.copy() if exc_grid is None else np.asarray(exc_grid, np.int64)
    exc_dir = comp_dir.copy() if exc_dir is None else np.asarray(exc_dir, float).reshape(nc, 3)
    exc_rot = comp_rot.copy() if exc_rot is None else np.asarray(exc_rot, bool)
    if np.any(f_test <= 0) or not np.all(np.isfinite(f_test)):
        raise InputError("measured frequencies must be finite and > 0")
    return ModalTarget(name=name, f_test=f_test, f_range=f_range,
                       sigma_f=frequency_sigma(f_test, f_range, frequency_scatter),
                       comp_grid=comp_grid, comp_dir=comp_dir, comp_rot=comp_rot,
                       vectors=vectors if basis != "frequency" else None, basis=basis,
                       exc_grid=exc_grid, exc_dir=exc_dir, exc_rot=exc_rot,
                       shape_scatter=float(shape_scatter), labels=tuple(labels))


def _direction(d):
    """(vector (3,), rotational) of a manifest `Direction`."""
    return np.asarray(d.vector, float), bool(d.rotational)


def target_from_manifest(manifest, frequency_scatter=FREQUENCY_SCATTER, shape_scatter=SHAPE_SCATTER,
                         model=None):
    """The `ModalTarget` of an ``impact`` or ``frequencies`` manifest (module docstring).

    ``model``: for a records-only impact test, the baseline model whose comparison
    identifies the measured modes (`target_from_identification`, what ``bajadyn diagnose``
    does); without it the records are peak-picked here (`_target_from_channels`)."""
    kind = manifest.test.kind
    if model is not None and kind == "impact" and not manifest.frequencies and manifest.channels:
        from ..compare.run import compare_model
        return target_from_identification(compare_model(model, manifest), manifest)
    if kind not in ("impact", "frequencies"):
        raise InputError(f"{manifest.path}: a {kind!r} test is not a modal test")
    if manifest.frequencies:
        freqs = sorted(manifest.frequencies, key=lambda fr: fr.mode)
        f_test = [fr.hz for fr in freqs]
        f_range = [fr.hz_range if fr.hz_range else (math.nan, math.nan) for fr in freqs]
        labels = [fr.label or f"mode {fr.mode}" for fr in freqs]
        if not manifest.shapes:
            return make_target(f_test, f_range, name=manifest.test.name, labels=labels,
                               frequency_scatter=frequency_scatter, shape_scatter=shape_scatter)
        col = {fr.mode: i for i, fr in enumerate(freqs)}
        rows, keys = [], {}
        for sh in manifest.shapes:
            key = (sh.grid, sh.direction.label)
            if key not in keys:
                keys[key] = len(rows)
                rows.append(sh)
        vectors = np.full((len(rows), len(freqs)), np.nan)
        for sh in manifest.shapes:
            vectors[keys[(sh.grid, sh.direction.label)], col[sh.mode]] = sh.value
        dirs = [_direction(sh.direction) for sh in rows]
        return make_target(f_test, f_range, comp_grid=[sh.grid for sh in rows],
                           comp_dir=[d[0] for d in dirs], comp_rot=[d[1] for d in dirs],
                           vectors=vectors, basis="shape", name=manifest.test.name, labels=labels,
                           frequency_scatter=frequency_scatter, shape_scatter=shape_scatter)
    return _target_from_channels(manifest, frequency_scatter, shape_scatter)


def target_from_identification(result, manifest, frequency_floor=IDENTIFIED_FLOOR):
    """The `ModalTarget` of a records-only impact test from compare's identification
    (``result.identification`` of `bajadyn.compare.run.compare_model`).

    The measured modes are the identified ones; ``sigma_f`` of each is its
    scatter across channels and model orders (``f_scatter_hz``), at least
    ``frequency_floor`` of the frequency (the scatter of a mode seen in two
    channels rests on two numbers, and set-ups differ by more); the fit pairs by
    likelihood on compare's similarities (`bajadyn.diagnose.evaluate.likelihood_pairing`
    on `bajadyn.compare.modes.pair_identified`'s whitened MACs, basis
    ``"identified"``), and the reported errors are compare's own
    (`bajadyn.diagnose.command.with_compare_errors`; `diagnose_modal` alone reports
    the fit's).  Only frequency residuals enter chi2: the
    amplitudes carry an unknown strike force and sensor gain per record and
    mode, so they pair modes but do not measure them.
    """
    from ..compare.modes import MODEL_RATIO_MAX
    from ..compare.run import DEFAULT_STRIKE, identified_arrays
    ident = result.identification
    if ident is None or not ident.modes:
        raise InputError(f"{manifest.path}: compare identified no modes in the channels")
    channels = [ch for ch in manifest.channels if ch.grid is not None and ch.quantity != "force"]
    names = [ch.name for ch in channels]
    amp, amp_sigma, seen, floor, t_start, dt, n = identified_arrays(ident, names)
    f_test = np.array([m.f_hz for m in ident.modes])
    scatter = np.array([m.f_scatter_hz for m in ident.modes])
    strike = float((result.settings or {}).get("strike_s", DEFAULT_STRIKE))
    reading = IdentifiedReading(amplitude_sigma=amp_sigma, seen=seen, noise_floor=floor,
                                t_start=t_start, decay_dt=dt, n_samples=n,
                                zeta=float(result.damping), strike_s=strike,
                                snr_min=float(ident.settings["snr_min"]),
                                need=int(ident.settings["min_channels"]),
                                n_model=int(np.sum(np.asarray(result.model_frequencies)
                                                   <= MODEL_RATIO_MAX * f_test.max())) + 4)
    dirs = [_direction(ch.direction) for ch in channels]
    exc = [ch.excitation for ch in channels]
    exc_grid = [e.grid if e is not None else ch.grid for e, ch in zip(exc, channels)]
    exc_d = [_direction(e.direction) if e is not None else d for e, d in zip(exc, dirs)]
    target = make_target(f_test, comp_grid=[ch.grid for ch in channels],
                         comp_dir=[d[0] for d in dirs], comp_rot=[d[1] for d in dirs],
                         vectors=amp, basis="identified", exc_grid=exc_grid,
                         exc_dir=[d[0] for d in exc_d], exc_rot=[d[1] for d in exc_d],
                         name=manifest.test.name,
                         labels=[f"{m.f_hz:.2f} Hz" for m in ident.modes])
    sigma = np.maximum(scatter, frequency_floor * f_test)
    return replace(target, sigma_f=sigma, reading=reading)


def _amplitude_target(manifest, channels, f_test, f_range, vectors, labels, frequency_scatter,
                      shape_scatter):
    """An ``"amplitude"`` target: the channels' sensors and struck points."""
    dirs = [_direction(ch.direction) for ch in channels]
    exc = [ch.excitation for ch in channels]
    exc_grid = [e.grid if e is not None else ch.grid for e, ch in zip(exc, channels)]
    exc_d = [_direction(e.direction) if e is not None else d for e, d in zip(exc, dirs)]
    return make_target(f_test, f_range, comp_grid=[ch.grid for ch in channels],
                       comp_dir=[d[0] for d in dirs], comp_rot=[d[1] for d in dirs],
                       vectors=vectors, basis="amplitude", exc_grid=exc_grid,
                       exc_dir=[d[0] for d in exc_d], exc_rot=[d[1] for d in exc_d],
                       name=manifest.test.name, labels=labels,
                       frequency_scatter=frequency_scatter, shape_scatter=shape_scatter)


def _target_from_channels(manifest, frequency_scatter, shape_scatter):
    from ..compare.signals import identify_modes
    from ..measure.signals_io import load_channel

    channels = [ch for ch in manifest.channels if ch.grid is not None]
    if not channels:
        raise InputError(f"{manifest.path}: an impact test needs grid channels or [[frequency]] "
                         "entries for a modal diagnosis")
    peaks = []  # (f, amplitude, channel index)
    for c, ch in enumerate(channels):
        data = load_channel(ch, manifest.test.t0)
        t = data.t[data.t >= 0.0] if np.any(data.t >= 0.0) else data.t
        x = data.values[-len(t):]
        dt = float(np.median(np.diff(t)))
        modes = identify_modes(x, dt, prominence=0.05, f_min=1.0)
        for f, a in zip(modes.frequency, modes.amplitude):
            if np.isfinite(f) and f > 0:
                peaks.append((float(f), float(a), c))
    if not peaks:
        raise InputError(f"{manifest.path}: no modes found in the channels")
    peaks.sort()
    clusters = [[peaks[0]]]
    for p in peaks[1:]:
        ref = np.median([q[0] for q in clusters[-1]])
        if p[0] <= ref * (1.0 + CLUSTER_TOLERANCE) and all(q[2] != p[2] for q in clusters[-1]):
            clusters[-1].append(p)
        else:
            clusters.append([p])
    f_test, f_range = [], []
    vectors = np.full((len(channels), len(clusters)), np.nan)
    for m, cl in enumerate(clusters):
        fs = np.array([q[0] for q in cl])
        f_test.append(float(np.median(fs)))
        f_range.append((fs.min(), fs.max()) if len(fs) > 1 else (math.nan, math.nan))
        for f, a, c in cl:
            vectors[c, m] = a
    return _amplitude_target(manifest, channels, f_test, f_range, vectors, (), frequency_scatter,
                             shape_scatter)
