"""Modal parameter identification of impact-test records (free decays).

Contract
--------
:func:`identify` takes the records of an impact test (one
:class:`RecordIn` per response channel: times with the strike at ``t = 0``
or unknown, values in SI units) and returns an :class:`Identification`:
the modes the records support (frequency, damping ratio, the channels that
saw them, the scatter across model orders and channels, the signal-to-noise
ratio), the analysis band and why, per-channel notes (detected strike, a
double hit, clipping, a dead channel) and the poles of a stabilisation
diagram. Plain arrays in, frozen dataclasses out; nothing is read or
written here.

Method (why ERA)
----------------
A palm strike is short and unmeasured, so each record after the strike is
a free decay ``y_k = sum_j c_j z_j^k`` (plus a constant offset and a slow
drift, which are real poles near ``z = 1``). The Eigensystem Realization
Algorithm (Juang & Pappa 1985) works on exactly that: the Hankel matrix of
the decay, truncated to order ``n`` by its SVD, gives ``n`` poles through
the shift invariance of the observability matrix. It needs no force
spectrum (LSCF/PolyMAX fit FRFs, which a palm strike does not give; SSI-COV
is built for ambient responses), it runs per channel, so channels with
different rates and lengths are no problem, and one SVD serves every model
order, so a stabilisation diagram costs little. The frequency-domain LSCF
of sdypy-EMA is the independent peer of the tests.

A mode is reported only when

1. in a channel, a pole is **stable across model orders** (the pole of
   order ``n`` has one at the previous order (``n - 4``, ``n - 8`` for a clean record) within ``df_rel`` in frequency and
   ``dz_rel`` in damping) in at least ``min_stable`` of the orders;
2. its amplitude, fitted by least squares to the decay, stands at least
   ``snr_min`` above the channel's **noise floor** (the rms of the
   residual's spectrum over the band: the spectral peak of the mode's own
   contribution divided by it); a noise bin exceeds 4x its rms with
   probability ``exp(-16)``;
3. it is **consistent across channels**: seen (1 and 2) in at least
   ``min_channels`` channels (2 when there are two or more usable
   channels) whose frequencies agree within ``df_rel``.

A chained group of poles (criteria 1 and 3) holding two poles of one order or
two modes of one channel is split (:func:`_split_by_label`). Every record's
amplitude fits take the top order's out-of-band and over-damped poles as
nuisance terms, and its noise floor is at least ``DYNAMIC_RANGE`` of its
spectral peak. A record whose Hankel singular values reach no noise plateau
within the default orders (:func:`signal_rank`: a clean record, a
simulation's) is analysed with more rows to order 300, where a pole also
needs modal amplitude coherence (:func:`modal_coherence`).

The band is ``[max(0.5, 5 / T), f_hi]``: five cycles of the shortest decay
``T``; ``f_hi`` = 0.4 times the lowest sample rate (above it the
anti-alias filter of the acquisition acts), at most the -3 dB frequency
(5/3 CFC) of any channel's CFC class. Above the highest frequency where
any channel's spectrum stands out of its noise floor (a sensor's roll-off,
or no modes) the records say nothing: that is the band's *supported* top.
"""
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

#: Poles with more damping than this are not structural modes (filters, drift).
ZETA_MAX = 0.15
#: Floor of a record's spectrum relative to its peak (100 dB, about what a lab's
#: 24-bit acquisition delivers): without it a noise-free record's residual is
#: round-off, and poles fitted to round-off would stand "above the noise".
DYNAMIC_RANGE = 1e-5
#: Half-width (relative) of the residual's spectrum read as a mode amplitude's sigma.
AMPLITUDE_SIGMA_REL = 0.02


@dataclass(frozen=True)
class RecordIn:
    """One response record.

    Attributes
    ----------
    name : str
    t : ndarray, shape (n,)
        Uniform sample times [s]; the strike at 0 when ``t0_known``.
    x : ndarray, shape (n,)
        Values (acceleration, SI).
    t0_known : bool
        The strike time (t = 0) was given; else it is detected.
    f_cap : float or None
        Highest frequency this channel is trusted to (its CFC's -3 dB) [Hz].
    f_cap_why : str or None
    """

    name: str
    t: np.ndarray
    x: np.ndarray
    t0_known: bool = True
    f_cap: object = None
    f_cap_why: object = None


@dataclass(frozen=True)
class Strike:
    """Hits seen in a force (excitation) record: times [s] of each hit's start
    and of the last hit's end."""

    starts: tuple
    end: float


@dataclass
class ChannelIdent:
    """Identification detail of one channel.

    Attributes
    ----------
    name : str
    t_strike : float
        Strike time in the record's time axis [s].
    t_start : float
        Start of the analysed free decay, after the strike [s].
    dt : float
    n_samples : int
        Samples of the analysed decay.
    noise_floor : float
        Rms of the noise's spectrum per bin (sum-convention DFT) [m/s^2 s^0].
    f_supported : float
        Highest frequency where the spectrum stands out of the noise [Hz].
    poles : list of (order, f_hz, zeta, stable)
        Stabilisation-diagram poles in the band.
    candidates : list of dict
        Poles stable across orders (f_hz, zeta, f_scatter, z_scatter, snr,
        n_stable).
    usable : bool
    notes : list of str
    decay : ndarray
        The analysed (mean-removed, possibly decimated) decay.
    decay_dt : float
    orders : ndarray or None
        Model orders of its stabilisation diagram.
    nuisance : list of complex
        Decaying poles of the top order outside the band or too damped for a
        mode, and a clean record's poles without modal coherence [rad/s]
        (fitted with the modes, never reported).
    """

    name: str
    t_strike: float = 0.0
    t_start: float = 0.0
    dt: float = 0.0
    n_samples: int = 0
    noise_floor: float = math.nan
    f_supported: float = 0.0
    poles: list = field(default_factory=list)
    candidates: list = field(default_factory=list)
    usable: bool = True
    notes: list = field(default_factory=list)
    decay: object = None
    decay_dt: float = 0.0
    orders: object = None
    nuisance: list = field(default_factory=list)


@dataclass(frozen=True)
class IdentifiedMode:
    """One mode the records support.

    Attributes
    ----------
    f_hz : float
        Median over the channels that saw it [Hz].
    zeta : float
        Damping ratio (median).
    channels : tuple of str
    f_scatter_hz : float
        Scatter: the root sum of squares of the spread across channels and
        the median spread across model orders [Hz] (1.4826 MAD, a standard
        deviation for Gaussian scatter).
    zeta_scatter : float
    snr : float
        Largest signal-to-noise ratio over its channels.
    per_channel : dict
        channel -> (f_hz, zeta, snr).
    amplitude : dict
        Every usable channel -> the spectral peak (sum-convention DFT, from the
        decay's start) of this mode's part, fitted by least squares with the
        identified poles of all modes: the mode's "shape" as the sensors saw
        it, also where it is below the noise.
    amplitude_sigma : dict
        Every usable channel -> how well that amplitude is known: the larger
        of the channel's noise floor and the fit residual's spectral peak
        within ``AMPLITUDE_SIGMA_REL`` of the mode's frequency (what
        unidentified neighbours and noise leave there).
    """

    f_hz: float
    zeta: float
    channels: tuple
    f_scatter_hz: float
    zeta_scatter: float
    snr: float
    per_channel: dict
    amplitude: dict = field(default_factory=dict)
    amplitude_sigma: dict = field(default_factory=dict)

    def to_json(self):
        return {"f_hz": self.f_hz, "damping": self.zeta, "channels": list(self.channels),
                "f_scatter_hz": self.f_scatter_hz, "damping_scatter": self.zeta_scatter,
                "snr": self.snr, "amplitude": dict(self.amplitude),
                "amplitude_sigma": dict(self.amplitude_sigma),
                "per_channel": {k: {"f_hz": v[0], "damping": v[1], "snr": v[2]}
                                for k, v in self.per_channel.items()}}


@dataclass
class Identification:
    """Result of :func:`identify`.

    Attributes
    ----------
    modes : list of IdentifiedMode
        Sorted by frequency.
    band : (float, float)
        Where modes were sought [Hz].
    band_why : list of str
        Why each edge is where it is.
    f_supported : float
        Top of the band the records support (<= band[1]) [Hz].
    channels : list of ChannelIdent
    orders : ndarray
        Model orders of the stabilisation diagram.
    settings : dict
    notes : list of str
    """

    modes: list
    band: tuple
    band_why: list
    f_supported: float
    channels: list
    orders: np.ndarray
    settings: dict
    notes: list

    def channel(self, name):
        for c in self.channels:
            if c.name == name:
                return c
        raise KeyError(name)

    def to_json(self):
        return {"method": "ERA (Hankel SVD per channel), stable across orders and channels",
                "band_hz": list(self.band), "band_why": list(self.band_why),
                "supported_to_hz": self.f_supported,
                "modes": [m.to_json() for m in self.modes],
                "channels": {c.name: {"t_strike_s": c.t_strike, "t_start_s": c.t_start,
                                      "samples": c.n_samples, "noise_floor": c.noise_floor,
                                      "supported_to_hz": c.f_supported, "usable": c.usable,
                                      "stable_poles": len(c.candidates),
                                      "notes": list(c.notes)} for c in self.channels},
                "orders": [int(o) for o in self.orders],
                "settings": dict(self.settings), "notes": list(self.notes)}


# --------------------------------------------------------------------------
# strike, clipping, double hit
# --------------------------------------------------------------------------

def strike_from_force(t, force, level=0.05):
    """The hits of a force (hammer) record: :class:`Strike`.

    A hit is a run of samples above ``level`` times the peak; its start is
    the first sample of the run.
    """
    force = np.asarray(force, dtype=np.float64)
    base = np.median(force[: max(5, force.size // 50)])
    mag = np.abs(force - base)
    peak = mag.max()
    if peak == 0.0:
        raise ValueError("the force record is flat")
    above = mag > level * peak
    edges = np.flatnonzero(np.diff(above.astype(np.int8)))
    starts = [int(k) + 1 for k in edges if not above[k]]
    if above[0]:
        starts.insert(0, 0)
    ends = [int(k) for k in edges if above[k]]
    end = t[ends[-1]] if ends and ends[-1] >= starts[-1] else t[-1]
    return Strike(starts=tuple(float(t[k]) for k in starts), end=float(end))


def _detect_strike(t, x):
    """Index of the strike's onset in a response record with no known t0."""
    n0 = max(5, x.size // 100)
    base = np.median(x[:n0])
    mag = np.abs(x - base)
    k = int(np.argmax(mag > 0.3 * mag.max()))
    # back to where the rise began (5 % of the peak), or the record's start
    while k > 0 and mag[k - 1] > 0.05 * mag.max():
        k -= 1
    return k


def _clipped_until(x, k_from):
    """Last index of a clipped run (>= 2 samples at the record's extreme), or None."""
    span = float(np.ptp(x))
    if span == 0.0:
        return None
    last = None
    for extreme in (x.max(), x.min()):
        at = np.flatnonzero(np.abs(x - extreme) <= 1e-9 * span)
        at = at[at >= k_from]
        if at.size >= 2 and np.any(np.diff(at) == 1):
            last = int(at.max()) if last is None else max(last, int(at.max()))
    return last


def _later_hits(x, k_strike, dt, window=0.15, rise=4.0, level=0.5):
    """Indices of later hits within ``window`` s after the strike: where the rms
    of the sample-to-sample change over the next ``w`` samples rises to ``rise``
    times that over the previous ``w`` and to ``level`` times its value at the
    strike. A hit puts in broadband content at once; a free decay's envelope
    only beats, over many periods (``w`` = 16 samples or 5 ms)."""
    d = np.diff(x) ** 2
    w = max(16, int(round(0.005 / dt)))
    if d.size < k_strike + 3 * w:
        return []
    c = np.concatenate([[0.0], np.cumsum(d)])
    def rms(k):
        return np.sqrt((c[k + w] - c[k]) / w)
    ref = rms(k_strike)
    hits = []
    hi = min(d.size - w, k_strike + int(round(window / dt)))
    k = k_strike + 2 * w
    while k < hi:
        after, before = rms(k), rms(k - w)
        if after >= level * ref and after >= rise * before:
            hits.append(k)
            k += 2 * w
        else:
            k += 1
    return hits


# --------------------------------------------------------------------------
# ERA per channel
# --------------------------------------------------------------------------

def era_poles(y, dt, orders, rows=None, basis=None):
    """Poles of a free decay at every model order (ERA, one SVD).

    Parameters
    ----------
    y : ndarray, shape (n,)
        Free decay.
    dt : float
        [s]
    orders : sequence of int
        Model orders (state dimensions), each < ``rows``.
    rows : int, optional
        Hankel rows (default ``min(n // 3, 200)``).
    basis : (ndarray, ndarray), optional
        :func:`hankel_basis` of ``y`` with these rows (not computed again).

    Returns
    -------
    list of ndarray (complex)
        Continuous-time poles ``s = ln(z) / dt`` [rad/s] per order.
    """
    y = np.asarray(y, dtype=np.float64)
    rows = min(y.size // 3, 200) if rows is None else rows
    _, u = hankel_basis(y, rows) if basis is None else basis
    n_max = int(max(orders))
    g = u[:-1, :n_max].T @ u[1:, :n_max]
    last = u[-1, :n_max]
    out = []
    for order in orders:
        z = np.linalg.eigvals(_state_matrix(g, last, order))
        z = z[np.abs(z) > 0]
        out.append(np.log(z.astype(np.complex128)) / dt)
    return out


def _state_matrix(g, last, order):
    """ERA's state matrix of ``order`` from ``g = U_up^T U_down`` and the last row
    ``last`` of the left singular vectors U (at least ``order`` columns each).

    Shift invariance U_up A = U_down for the leading columns: U_up^T U_up =
    I - l l^T (l the last row), so A_n = (I + l l^T / (1 - |l|^2)) G_n; the
    S^(1/2) balancing of the observability matrix is a similarity and leaves
    the eigenvalues alone."""
    l_n = last[:order]
    g_n = g[:order, :order]
    return g_n + np.outer(l_n, l_n @ g_n) / max(1.0 - float(l_n @ l_n), 1e-12)


def hankel_basis(y, rows):
    """(singular values in decreasing order, left singular vectors) of the
    ``rows``-row Hankel matrix of ``y``, from its small Gram matrix."""
    cols = y.size - rows + 1
    hankel = y[np.arange(rows)[:, None] + np.arange(cols)[None, :]]
    lam, u = np.linalg.eigh(hankel @ hankel.T)
    return np.sqrt(np.clip(lam[::-1], 0.0, None)), u[:, ::-1]


def modal_coherence(y, rows, basis, order, dt):
    """(poles [rad/s], modal amplitude coherence) of the order-``order`` ERA
    realization of ``y`` (Juang & Pappa 1985): the state sequence of the
    Hankel matrix's columns in modal coordinates, ``q_i(k)``, against the
    geometric sequence ``z_i^k`` a free decay's mode follows; 1 for a mode,
    lower for poles that fit a non-modal part of the record."""
    _, u = basis
    cols = y.size - rows + 1
    u_n = u[:, :order]
    z, psi = np.linalg.eig(_state_matrix(u_n[:-1].T @ u_n[1:], u_n[-1], order))
    hankel = y[np.arange(rows)[:, None] + np.arange(cols)[None, :]]
    q = np.linalg.solve(psi, u_n.T @ hankel)
    ideal = z[:, None] ** np.arange(cols)[None, :]
    num = np.abs(np.sum(q * np.conj(ideal), axis=1))
    den = np.linalg.norm(q, axis=1) * np.linalg.norm(ideal, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.where(den > 0, num / den, 0.0)
    return np.log(z.astype(np.complex128)) / dt, coh


#: Modal amplitude coherence a clean record's mode needs (a mode of a noise-free
#: decay has 1 to round-off; the poles fitting a hit inside the window 0.25-0.98).
COHERENCE_MIN = 0.99
#: Rows and top order of ERA for a record whose Hankel singular values do not
#: reach a noise plateau within the default orders (a very clean record).
CLEAN_ROWS, CLEAN_TOP_ORDER = 400, 300


def signal_rank(sv):
    """Singular values above 10x the noise plateau (the median of the lower
    half): the state dimension the record supports."""
    plateau = float(np.median(sv[sv.size // 2:]))
    return int(np.count_nonzero(sv > 10.0 * plateau))


def _pole(f_hz, zeta):
    """Continuous-time pole [rad/s] of an undamped frequency and damping ratio."""
    w = 2 * np.pi * f_hz
    return complex(-zeta * w, w * math.sqrt(1 - zeta * zeta))


def _freq_damp(s):
    wn = np.abs(s)
    return wn / (2 * np.pi), np.where(wn > 0, -s.real / np.where(wn > 0, wn, 1.0), 0.0)


def _robust_scatter(v):
    v = np.asarray(v, dtype=np.float64)
    if v.size < 2:
        return 0.0
    return float(1.4826 * np.median(np.abs(v - np.median(v))))


def _cluster(values, rel):
    """Groups of sorted indices whose neighbours are within ``rel`` (relative)."""
    order = np.argsort(values)
    groups, cur = [], []
    for k in order:
        if cur and values[k] > values[cur[-1]] * (1 + rel):
            groups.append(cur)
            cur = []
        cur.append(int(k))
    if cur:
        groups.append(cur)
    return groups


def _split_by_label(values, labels, group, min_repeat=1, resolved_only=False):
    """Split a chained group (indices into ``values``) that holds several modes.

    Chaining neighbours within a tolerance joins two close modes (0.7 % apart,
    say) whenever poles lie between them: a low model order's single pole for
    the pair, a channel that saw a mix. Poles of one label (one model order,
    one channel) are distinct poles, so the group holds at least ``k`` modes,
    the largest count of one label's members that at least ``min_repeat``
    labels reach (a sporadic extra pole does not split a mode). The ``i``-th
    centre is the median of the ``i``-th smallest member over the labels with
    exactly ``k`` members; each member joins its nearest centre, and of one
    label only the member nearest a centre stays with it (a centre must not
    hold two poles of one order or channel). ``resolved_only``: members of
    labels with fewer than ``k`` members are left out (a model order that
    did not resolve the group gives one pole between its modes, which would
    pull the median of the mode it joins).

    Returns
    -------
    list of list of int
    """
    group = list(group)
    by_label = {}
    for k in group:
        by_label.setdefault(labels[k], []).append(k)
    counts = np.array(sorted((len(v) for v in by_label.values()), reverse=True))
    if counts.size < min_repeat:
        return [group]
    k_modes = int(counts[min_repeat - 1])
    if k_modes <= 1:
        return [group]
    full = [sorted(v, key=lambda i: values[i]) for v in by_label.values() if len(v) == k_modes]
    centres = np.median(np.array([[values[i] for i in v] for v in full]), axis=0)
    best = {}                                    # (centre, label) -> (distance, index)
    for k in group:
        if resolved_only and len(by_label[labels[k]]) < k_modes:
            continue
        c = int(np.argmin(np.abs(centres - values[k])))
        d = abs(centres[c] - values[k])
        key = (c, labels[k])
        if key not in best or d < best[key][0]:
            best[key] = (d, k)
    out = [[] for _ in range(k_modes)]
    for (c, _), (_, k) in best.items():
        out[c].append(k)
    return [sorted(g, key=lambda i: values[i]) for g in out if g]


def _fit_amplitudes(y, dt, poles, nuisance=(), rel=0.005):
    """Least-squares fit of a decay with given poles plus offset, a linear and
    quadratic drift and ``nuisance`` poles (those within ``rel`` of a fitted
    pole's frequency left out: two near-equal columns would share its
    amplitude); returns (per-pole contributions (n_pole, n), residual)."""
    n = y.size
    poles = list(poles)
    f_p = np.abs(np.array(poles, dtype=np.complex128))
    nuisance = [z for z in nuisance
                if not np.any(np.abs(abs(z) - f_p) <= rel * np.maximum(f_p, abs(z)))]
    tt = np.arange(n) * dt
    cols = [np.ones(n), tt / tt[-1], (tt / tt[-1]) ** 2]
    for s in poles + nuisance:
        env = np.exp(s.real * tt)
        cols += [env * np.cos(s.imag * tt), env * np.sin(s.imag * tt)]
    basis = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    parts = np.array([basis[:, 3 + 2 * j: 5 + 2 * j] @ coef[3 + 2 * j: 5 + 2 * j]
                      for j in range(len(poles))]).reshape(len(poles), n)
    return parts, y - basis @ coef


def dft_amplitude(x, dt, pad=8):
    """(f, |sum_k x_k exp(-i 2 pi f k dt)|): the sum-convention DFT used for
    the noise floor and the modes' spectral peaks (noise of standard deviation
    sigma reads sigma sqrt(n) rms)."""
    nfft = pad * x.size
    return np.fft.rfftfreq(nfft, dt), np.abs(np.fft.rfft(x, n=nfft))


def peak_amplitude(x, dt, f0, rel=0.01, n_f=41):
    """Largest sum-convention DFT amplitude of ``x`` within ``rel f0`` plus one
    bin (``1 / (n dt)``) of ``f0``, evaluated on ``n_f`` frequencies there.

    The ``n_f`` frequencies are equally spaced, so their phasors are powers of
    one step phasor: two complex exponentials per sample instead of ``n_f``
    (the identification calls this thousands of times; equal to the direct
    sum to ~1e-13, `tests/test_compare_ident.py`)."""
    x = np.asarray(x, dtype=np.float64)
    half = rel * f0 + 1.0 / (x.size * dt)
    k = np.arange(x.size) * dt
    step = 2.0 * half / (n_f - 1) if n_f > 1 else 0.0
    y = x * np.exp(-2j * np.pi * (f0 - half) * k)
    turn = np.exp(-2j * np.pi * step * k)
    best = 0.0
    for _ in range(n_f):
        best = max(best, abs(y.sum()))
        y *= turn
    return float(best)


def _channel(rec, strike, band, orders, settings):
    """Identification of one channel: ChannelIdent (with band-limited poles)."""
    t = np.asarray(rec.t, dtype=np.float64)
    x = np.asarray(rec.x, dtype=np.float64)
    ci = ChannelIdent(name=rec.name)
    if x.size < 32 or np.ptp(x) == 0.0 or not np.all(np.isfinite(x)):
        ci.usable = False
        ci.notes.append(f"channel {rec.name!r}: the record is flat or too short "
                        f"({x.size} samples): a dead channel, not used")
        return ci
    dt = (t[-1] - t[0]) / (t.size - 1)
    ci.dt = dt
    # the strike
    if strike is not None:
        k_strike = int(np.searchsorted(t, strike.starts[0] - 0.5 * dt))
        k_after = int(np.searchsorted(t, strike.end + settings["skip_s"]))
        if len(strike.starts) > 1:
            ci.notes.append(f"channel {rec.name!r}: {len(strike.starts)} hits in the force "
                            f"record; the decay is taken after the last")
    else:
        if rec.t0_known:
            k_strike = int(np.searchsorted(t, -0.5 * dt))
        else:
            k_strike = _detect_strike(t, x)
            ci.notes.append(f"channel {rec.name!r}: no t0, strike detected at "
                            f"t = {t[k_strike]:.4f} s")
        k_peak = k_strike + int(np.argmax(np.abs(x[k_strike:k_strike + max(
            3, int(round(settings["strike_s"] / dt)) + 1)] - x[k_strike])))
        k_after = k_peak + max(3, int(round((settings["skip_s"]) / dt)))
        hits = _later_hits(x, k_strike, dt)
        if hits:
            k_after = max(k_after, hits[-1] + max(3, int(round(settings["skip_s"] / dt))))
            ci.notes.append(f"channel {rec.name!r}: a second hit near t = {t[hits[0]]:.3f} s; "
                            f"the decay is taken from t = {t[min(k_after, t.size - 1)]:.3f} s")
    clip = _clipped_until(x, k_strike)
    if clip is not None:
        k_after = max(k_after, clip + 2)
        ci.notes.append(f"channel {rec.name!r}: clipped until t = {t[clip]:.4f} s; the decay "
                        f"is taken after the last clipped sample")
    ci.t_strike = float(t[min(k_strike, t.size - 1)])
    y = x[k_after:]
    if y.size < 64:
        ci.usable = False
        ci.notes.append(f"channel {rec.name!r}: fewer than 64 samples after the strike")
        return ci
    # long or fast records: low-pass and decimate so the Hankel matrix stays small
    q = int(math.floor(0.4 / (dt * 1.25 * band[1]))) if band[1] > 0 else 1
    q = max(1, min(q, int(math.ceil(y.size / settings["max_samples"]))))
    if y.size > settings["max_samples"] and q > 1:
        y = signal.decimate(x[max(0, k_after - 30 * q):], q, ftype="fir",
                            zero_phase=True)[30:]
        dt = dt * q
    elif y.size > settings["max_samples"]:
        y = y[: settings["max_samples"]]
    ci.t_start = float(t[k_after] - t[k_strike])
    ci.n_samples = int(y.size)
    y = y - y.mean()
    ci.decay, ci.decay_dt = y, dt
    f_lo, f_hi = band
    rows = min(y.size // 3, 200)
    basis = hankel_basis(y, rows)
    clean = False
    if settings["auto_orders"] and y.size // 3 >= CLEAN_ROWS \
            and 2 * signal_rank(basis[0]) > orders[-1]:
        # a clean record holds more poles than the default orders resolve: close
        # modes would come out as one pole between them
        rows, clean = CLEAN_ROWS, True
        basis = hankel_basis(y, rows)
        orders = np.arange(CLEAN_TOP_ORDER, 7, -8)[::-1]      # 4, 12, ..., 300
        ci.notes.append(f"channel {rec.name!r}: a clean record (Hankel rank "
                        f"{signal_rank(basis[0])}): ERA to order {CLEAN_TOP_ORDER}")
    poles = era_poles(y, dt, orders, rows=rows, basis=basis)
    ci.orders = orders
    per_order = []
    for order, s in zip(orders, poles):
        s = s[s.imag > 0]
        f, z = _freq_damp(s)
        keep = (f >= f_lo) & (f <= f_hi) & (z > 0) & (z < ZETA_MAX)
        per_order.append((order, f[keep], z[keep], s[keep]))
    # the top order's decaying poles outside the band or too damped for a mode
    # (the sensor's and the anti-alias filter's transients, modes above the band)
    # are part of the record: the amplitude fits take them as nuisance terms, else
    # they leak into the amplitudes of weak modes (a clean record's pairing failed
    # on them; on noisy records the lab frame's numbers are unchanged and the
    # CalculiX bracket case's pairing, and so its diagnosis, improved)
    s_top = poles[-1]
    f_top, z_top = _freq_damp(s_top)
    ci.nuisance = list(s_top[(s_top.imag > 0) & (s_top.real < 0) & ~(
        (f_top >= f_lo) & (f_top <= f_hi) & (z_top < ZETA_MAX))])
    stable_rows = []                                   # (order, f, z, s)
    for i, (order, f, z, s) in enumerate(per_order):
        stable = np.zeros(f.size, dtype=bool)
        if i > 0:
            fp, zp = per_order[i - 1][1], per_order[i - 1][2]
            for k in range(f.size):
                if fp.size:
                    m = int(np.argmin(np.abs(fp - f[k])))
                    stable[k] = (abs(fp[m] - f[k]) <= settings["df_rel"] * f[k]
                                 and abs(zp[m] - z[k]) <= settings["dz_rel"] * z[k] + 1e-3)
        for k in range(f.size):
            ci.poles.append((int(order), float(f[k]), float(z[k]), bool(stable[k])))
            if stable[k]:
                stable_rows.append((order, f[k], z[k], s[k]))
    # poles stable in enough orders
    min_stable = max(settings["min_stable"], int(math.ceil(0.25 * len(orders))))
    cands = []
    if stable_rows:
        fs_ = np.array([r[1] for r in stable_rows])
        order_of = [r[0] for r in stable_rows]
        groups = [sub for g in _cluster(fs_, settings["df_rel"])
                  for sub in _split_by_label(fs_, order_of, g, min_stable, resolved_only=True)]
        for g in groups:
            rows_g = [stable_rows[k] for k in g]
            if len({r[0] for r in rows_g}) < min_stable:
                continue
            f_med = float(np.median([r[1] for r in rows_g]))
            z_med = float(np.median([r[2] for r in rows_g]))
            cands.append(dict(f_hz=f_med, zeta=z_med,
                              f_scatter=_robust_scatter([r[1] for r in rows_g]),
                              z_scatter=_robust_scatter([r[2] for r in rows_g]),
                              n_stable=len({r[0] for r in rows_g}),
                              s=_pole(f_med, z_med)))
    # noise floor and each candidate's SNR from a least-squares fit of the decay
    parts, resid = _fit_amplitudes(y, dt, [c["s"] for c in cands], ci.nuisance)
    fr, amp_r = dft_amplitude(resid, dt)
    in_band = (fr >= f_lo) & (fr <= f_hi)
    noise = float(np.median(amp_r[in_band]) / math.sqrt(math.log(2.0))) if in_band.any() \
        else float(np.std(resid) * math.sqrt(y.size))
    # a record without noise (a simulation's) still has a floor: its dynamic range
    _, amp_y = dft_amplitude(y, dt)
    noise = max(noise, DYNAMIC_RANGE * float(amp_y[in_band].max() if in_band.any()
                                             else amp_y.max()))
    ci.noise_floor = noise
    for c, part in zip(cands, parts):
        c["snr"] = peak_amplitude(part, dt, c["f_hz"]) / noise if noise > 0 else math.inf
        del c["s"]
    if clean and cands:
        # at the high orders a clean record affords, ERA also fits what is not a free
        # decay (a second hit inside the window, a filter's transient); a mode's
        # modal state sequence is geometric, theirs is not
        s_c, coh = modal_coherence(y, rows, basis, int(orders[-1]), dt)
        for c in cands:
            d = np.abs(s_c - _pole(c["f_hz"], c["zeta"]))
            c["coherence"] = float(coh[int(np.argmin(d))])
        ci.nuisance += [_pole(c["f_hz"], c["zeta"]) for c in cands
                        if c["coherence"] < COHERENCE_MIN]
        cands = [c for c in cands if c["coherence"] >= COHERENCE_MIN]
    ci.candidates = [c for c in cands if c["snr"] >= settings["snr_min"]]
    # how far up the record stands out of its noise (smoothed over ~11 bins)
    f_y, a_y = dft_amplitude(y, dt, pad=1)
    width = 11
    if a_y.size > width and noise > 0:
        smooth = signal.medfilt(a_y, width)
        above = np.flatnonzero((smooth > 2.0 * noise) & (f_y >= f_lo))
        ci.f_supported = float(f_y[above[-1]]) if above.size else 0.0
    if not ci.candidates:
        ci.notes.append(f"channel {rec.name!r}: no mode above its noise floor between "
                        f"{f_lo:.1f} and {f_hi:.1f} Hz (a dead sensor, or at a node of every "
                        f"mode in the band)")
    return ci


# --------------------------------------------------------------------------
# entry point
# --------------------------------------------------------------------------

def analysis_band(records, strike=None):
    """(band (lo, hi) [Hz], list of why-strings) the records support before
    their spectra are looked at (length, sample rate, CFC)."""
    usable = [r for r in records if np.asarray(r.x).size >= 32]
    if not usable:
        return (0.0, 0.0), ["no usable record"]
    lengths = {r.name: float(np.asarray(r.t)[-1] - max(0.0, (strike.end if strike else 0.0)))
               for r in usable}
    name_t, t_min = min(lengths.items(), key=lambda kv: kv[1])
    lo = max(0.5, 5.0 / max(t_min, 1e-9))
    why = [f"lower edge {lo:.2f} Hz: five cycles of the shortest decay ({name_t!r}, "
           f"{t_min:.3f} s)" if lo > 0.5 else "lower edge 0.5 Hz"]
    rates = {r.name: (np.asarray(r.t).size - 1) / (np.asarray(r.t)[-1] - np.asarray(r.t)[0])
             for r in usable}
    name_f, fs = min(rates.items(), key=lambda kv: kv[1])
    hi = 0.4 * fs
    hi_why = (f"upper edge {hi:.1f} Hz: 0.4 x the lowest sample rate ({name_f!r}, "
              f"{fs:.0f} Hz; above it the acquisition's anti-alias filter acts)")
    for r in usable:
        if r.f_cap is not None and r.f_cap < hi:
            hi = float(r.f_cap)
            hi_why = f"upper edge {hi:.1f} Hz: {r.f_cap_why}"
    return (lo, hi), why + [hi_why]


def identify(records, strike=None, *, orders=None, strike_s=0.005, skip_s=0.010,
             df_rel=0.005, dz_rel=0.3, min_stable=5, snr_min=5.0, min_channels=None,
             max_samples=4096, band=None):
    """Identify the modes of an impact test's records.

    Parameters
    ----------
    records : sequence of RecordIn
    strike : Strike, optional
        Hits of a measured force record (overrides detection).
    orders : sequence of int, optional
        Model orders (default 4, 8, ..., 120, limited by the record length; a
        clean record's channel then goes to 300, see the module docstring).
    strike_s : float
        Longest strike expected [s] (the response peak is sought within it).
    skip_s : float
        Time skipped after the strike's peak (or a force record's end) before
        the decay is analysed [s].
    df_rel, dz_rel : float
        Stability of a pole between consecutive orders (relative frequency,
        relative damping), and the frequency tolerance across channels.
    min_stable : int
        Orders a pole must be stable in (at least a quarter of the orders).
    snr_min : float
        Signal-to-noise ratio a mode needs in a channel.
    min_channels : int, optional
        Channels that must see a mode (default 2, or 1 with one usable channel).
    max_samples : int
        Longer decays are decimated (after a low-pass) to about this length.
    band : (float, float), optional
        Override of the analysis band [Hz].

    Returns
    -------
    Identification
    """
    settings = dict(strike_s=strike_s, skip_s=skip_s, df_rel=df_rel, dz_rel=dz_rel,
                    min_stable=min_stable, snr_min=snr_min, max_samples=max_samples)
    if band is None:
        band, band_why = analysis_band(records, strike)
    else:
        band, band_why = tuple(band), [f"band {band[0]:.2f}-{band[1]:.1f} Hz given"]
    shortest = min((np.asarray(r.t).size for r in records), default=0)
    settings["auto_orders"] = orders is None
    if orders is None:
        top = max(8, min(120, min(shortest, max_samples) // 3 - 4))
        orders = np.arange(4, top + 1, 4)
    orders = np.asarray(orders, dtype=np.int64)
    chans = [_channel(r, strike, band, orders, settings) for r in records]
    usable = [c for c in chans if c.usable]
    need = min_channels if min_channels is not None else (2 if len(usable) >= 2 else 1)
    pool = [(c.name, cand) for c in usable for cand in c.candidates]
    modes = []
    if pool:
        freqs = np.array([p[1]["f_hz"] for p in pool])
        names = [p[0] for p in pool]
        for g in (sub for g in _cluster(freqs, df_rel)
                  for sub in _split_by_label(freqs, names, g)):
            per = {}
            for k in g:
                name, cand = pool[k]
                if name not in per or cand["snr"] > per[name]["snr"]:
                    per[name] = cand
            if len(per) < need:
                continue
            f_ch = np.array([c["f_hz"] for c in per.values()])
            z_ch = np.array([c["zeta"] for c in per.values()])
            f_med = float(np.median(f_ch))
            f_sc = math.hypot(_robust_scatter(f_ch),
                              float(np.median([c["f_scatter"] for c in per.values()])))
            z_sc = math.hypot(_robust_scatter(z_ch),
                              float(np.median([c["z_scatter"] for c in per.values()])))
            modes.append(IdentifiedMode(
                f_hz=f_med, zeta=float(np.median(z_ch)),
                channels=tuple(n for n in (c.name for c in chans) if n in per),
                f_scatter_hz=f_sc, zeta_scatter=z_sc,
                snr=float(max(c["snr"] for c in per.values())),
                per_channel={n: (per[n]["f_hz"], per[n]["zeta"], per[n]["snr"]) for n in per}))
    modes.sort(key=lambda m: m.f_hz)
    if modes:
        for c in usable:
            # each channel's own estimate of a pole it saw (a strong mode's median pole
            # off by 0.05 % leaves a residual above the noise that a neighbour's
            # amplitude would absorb), and its stable poles that no other channel
            # confirmed (real signal there, else it leaks into the modes' amplitudes)
            own = [m.per_channel.get(c.name, (m.f_hz, m.zeta))[:2] for m in modes]
            extra = [(cd["f_hz"], cd["zeta"]) for cd in c.candidates
                     if not any(abs(cd["f_hz"] - m.f_hz) <= df_rel * m.f_hz for m in modes)]
            poles = [_pole(f, z) for f, z in own + extra]
            parts, resid = _fit_amplitudes(c.decay, c.decay_dt, poles, c.nuisance)
            for m, part in zip(modes, parts):
                m.amplitude[c.name] = peak_amplitude(part, c.decay_dt, m.f_hz)
                # what the fit leaves near the mode (unidentified neighbours, noise)
                # bounds how well this amplitude is known
                m.amplitude_sigma[c.name] = max(c.noise_floor, peak_amplitude(
                    resid, c.decay_dt, m.f_hz, rel=AMPLITUDE_SIGMA_REL))
    notes = [n for c in chans for n in c.notes]
    supported = max((c.f_supported for c in usable), default=0.0)
    f_supported = min(band[1], max(supported, max((m.f_hz for m in modes), default=0.0)))
    if f_supported < band[1]:
        band_why.append(f"supported to {f_supported:.1f} Hz: above it no channel's spectrum "
                        f"stands out of its noise floor (a sensor's roll-off, or no modes)")
    return Identification(modes=modes, band=tuple(float(b) for b in band), band_why=band_why,
                          f_supported=float(f_supported), channels=chans,
                          orders=np.unique(np.concatenate(
                              [orders] + [c.orders for c in usable if c.orders is not None])),
                          settings=dict(settings, min_channels=need), notes=notes)
