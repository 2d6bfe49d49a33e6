"""Modal identification of impact records (bajadyn.compare.ident) on records
written by the test-side generator tests/labgen.py (its own modal
superposition, sensor, anti-alias filter, noise, offset, drift, double hit,
clipping), never by bajadyn's own.

Tolerances: identified frequencies within 0.5 % of the truth (the issue's
requirement; ERA's own scatter here is <= 0.2 %). A truth mode "above the
noise floor" must be found when its truth signal-to-noise ratio (the
generator's: the spectral peak of the mode's own free decay over the noise
spectrum's rms) is >= 10 in at least two channels, twice the identifier's
threshold of 5 (a mode must be seen in two channels; near the threshold it
may or may not be). No identified mode may be more than 0.5 % from a truth
mode: nothing spurious.
"""
import math

import numpy as np
import pytest
from scipy import signal

import labgen
from bajadyn.compare.ident import RecordIn, identify, strike_from_force

TRUTH_F = np.array([8.3, 14.1, 27.5, 41.0, 63.2, 88.7])
# residues phi(s) phi(strike) [1/kg] of 5 driving-point channels; channel 3 sits at
# a node of mode 2 and channel 4 at a node of modes 1 and 5
_PHI = np.array([[0.30, 0.25, 0.20, 0.15, 0.22, 0.18],
                 [0.10, 0.30, 0.12, 0.25, 0.10, 0.20],
                 [0.25, 0.00, 0.28, 0.10, 0.20, 0.12],
                 [0.00, 0.20, 0.15, 0.22, 0.00, 0.25],
                 [0.20, 0.15, 0.00, 0.18, 0.25, 0.10]])


def _channels(**common):
    return [labgen.LabChannel(name=f"c{k + 1}", grid=k + 1, direction="z",
                              residue=_PHI[k] ** 2, **common) for k in range(_PHI.shape[0])]


def _check(idn, recs, tol=0.005):
    snr = np.array([r.snr for r in recs])
    found = np.array([m.f_hz for m in idn.modes])
    for m in idn.modes:
        err = np.min(np.abs(TRUTH_F - m.f_hz) / TRUTH_F)
        assert err <= tol, f"spurious or inaccurate mode {m.f_hz:.3f} Hz ({err:.2%})"
    lo, hi = idn.band
    for j, f in enumerate(TRUTH_F):
        if not lo <= f <= hi:
            continue
        if np.sort(snr[:, j])[-2] >= 10.0:
            assert found.size and np.min(np.abs(found - f) / f) <= tol, \
                f"missed {f} Hz (truth SNR {np.round(snr[:, j], 1)}); found {found}"


def _identify(chs, zeta, t0_known=True, seed=0, strike=None, **kw):
    rng = np.random.default_rng(seed)
    recs = [labgen.record(TRUTH_F, zeta, c, rng=rng) for c in chs]
    ins = [RecordIn(c.name, r.t - (0.0 if t0_known else r.t[0]), r.a, t0_known=t0_known)
           for c, r in zip(chs, recs)]
    return identify(ins, strike, **kw), recs


def test_generator_matches_lsim():
    """The generator's closed-form convolution against scipy's lsim of the
    same oscillator (tolerance: lsim's own discretisation error)."""
    f, z, dur = 12.0, 0.02, 0.005
    t = np.arange(0.0, 0.5, 1e-5)
    w = 2 * math.pi * f
    _, y, _ = signal.lsim(signal.lti([1, 0, 0], [1, 2 * z * w, w * w]),
                          labgen.half_sine_force(t, dur), t)
    a = labgen._mode_acceleration(f, z, t, dur, 0.0, 1.0)
    assert np.max(np.abs(a - y)) <= 1e-5 * np.max(np.abs(a))


@pytest.mark.parametrize("noise,zeta", [(0.0, 0.012), (0.01, 0.005), (0.02, 0.012),
                                        (0.05, 0.012), (0.03, 0.03)])
def test_identified_within_half_percent(noise, zeta):
    """No pre-trigger, strike at the record's start, t0 unknown, offset, a sensor
    rolling off above 100 Hz: every mode above the noise floor, nothing else."""
    chs = _channels(noise=noise, offset=0.02, rolloff_hz=100.0)
    idn, recs = _identify(chs, zeta, t0_known=False, seed=int(noise * 1000))
    _check(idn, recs)
    assert len(idn.modes) >= 4
    for m in idn.modes:
        assert len(m.channels) >= 2
        assert abs(m.zeta - zeta) <= 0.35 * zeta + 0.002
        assert m.f_scatter_hz < 0.005 * m.f_hz


@pytest.mark.parametrize("case", ["pre-trigger", "drift", "double-hit", "clipped",
                                  "mixed-rates"])
def test_robust_inputs(case):
    kw = dict(noise=0.02, offset=0.01, rolloff_hz=100.0)
    if case == "pre-trigger":
        kw["pre_trigger"] = 0.1
    if case == "drift":
        kw["drift"] = 0.3
    if case == "double-hit":
        kw["double_hit"] = (0.03, 0.5)
    if case == "clipped":
        kw["clip"] = 0.6
    chs = _channels(**kw)
    if case == "mixed-rates":
        chs[1].fs, chs[1].duration = 2000.0, 1.5
        chs[3].fs, chs[3].duration = 500.0, 3.0
    idn, recs = _identify(chs, 0.012, t0_known=(case == "pre-trigger"), seed=7)
    _check(idn, recs)
    assert len(idn.modes) >= 4
    text = " ".join(idn.notes)
    if case == "double-hit":
        # from the responses alone a second hit is not always told from beating
        # modes; where it is seen, the decay starts after it
        for c in idn.channels:
            if f"'{c.name}': a second hit" in text:
                assert c.t_start >= 0.03
    if case == "clipped":
        assert "clipped" in text
    if case == "mixed-rates":
        # the band stops at 0.4 x the lowest rate (500 Hz)
        assert idn.band[1] == pytest.approx(200.0)
        assert "'c4'" in idn.band_why[1]


def test_dead_and_node_channels_are_named():
    """A flat channel and a channel of pure noise (a node of every mode) give a
    message naming the channel, and the other channels still identify."""
    chs = _channels(noise=0.02, rolloff_hz=100.0)
    rng = np.random.default_rng(3)
    recs = [labgen.record(TRUTH_F, 0.012, c, rng=rng) for c in chs]
    ins = [RecordIn(c.name, r.t, r.a) for c, r in zip(chs, recs)]
    ins.append(RecordIn("dead", recs[0].t, np.zeros_like(recs[0].a)))
    ins.append(RecordIn("noise-only", recs[0].t, 0.05 * rng.standard_normal(recs[0].a.size)))
    idn = identify(ins)
    _check(idn, recs)
    text = " ".join(idn.notes)
    assert "'dead'" in text and "flat" in text
    assert "'noise-only'" in text and "no mode above its noise floor" in text
    assert all("noise-only" not in m.channels for m in idn.modes)


def test_force_record_gives_the_strike():
    """With a hammer's force record the decay starts after its last hit, also
    when the response records do not show the double hit clearly."""
    chs = _channels(noise=0.02, double_hit=(0.04, 0.3), pre_trigger=0.05)
    rng = np.random.default_rng(5)
    recs = [labgen.record(TRUTH_F, 0.012, c, rng=rng) for c in chs]
    t = recs[0].t
    force = labgen.half_sine_force(t, 0.005) + labgen.half_sine_force(t, 0.005, 0.04, 0.3)
    strike = strike_from_force(t, 100.0 * force)
    assert len(strike.starts) == 2
    assert strike.starts[0] == pytest.approx(0.0, abs=1e-3)
    assert strike.end == pytest.approx(0.045, abs=1.5e-3)    # 5 % of the peak
    idn = identify([RecordIn(c.name, r.t, r.a) for c, r in zip(chs, recs)], strike)
    _check(idn, recs)
    assert all(c.t_start >= 0.044 for c in idn.channels)


def test_stabilisation_diagram_data():
    chs = _channels(noise=0.02, rolloff_hz=100.0)
    idn, _ = _identify(chs, 0.012)
    c = idn.channels[0]
    orders = {p[0] for p in c.poles}
    assert orders <= set(int(o) for o in idn.orders)
    assert any(p[3] for p in c.poles) and not all(p[3] for p in c.poles)
    js = idn.to_json()
    assert js["band_hz"] == list(idn.band) and js["modes"]
    assert set(js["modes"][0]) >= {"f_hz", "damping", "channels", "f_scatter_hz",
                                   "damping_scatter", "snr"}


#: The sweep of issue 11: noise 0-5 %, damping 0.5-3 %, each with and without a
#: pre-trigger, and in turn a slow drift, a double hit, clipping or none (every case
#: has an offset, the 100 Hz roll-off and the channels at nodes of modes 1, 2 and 5).
SWEEP_VARIANTS = ("drift", "double-hit", "clipped", "plain")
SWEEP = [(noise, zeta, pre, SWEEP_VARIANTS[(i + j + int(pre > 0)) % 4])
         for i, noise in enumerate((0.0, 0.01, 0.02, 0.03, 0.05))
         for j, zeta in enumerate((0.005, 0.01, 0.02, 0.03)) for pre in (0.0, 0.1)]


def sweep_case(noise, zeta, pre, variant, seed=11):
    """(identification, records) of one sweep case."""
    kw = dict(noise=noise, offset=0.01, rolloff_hz=100.0, pre_trigger=pre)
    if variant == "drift":
        kw["drift"] = 0.3
    elif variant == "double-hit":
        kw["double_hit"] = (0.03, 0.5)
    elif variant == "clipped":
        kw["clip"] = 0.6
    return _identify(_channels(**kw), zeta, t0_known=pre > 0, seed=seed)


def sweep_numbers(idn, recs, snr_found=10.0):
    """(worst relative frequency error of an identified mode against the nearest
    truth mode, spurious modes (> 0.5 % from every truth mode), truth modes above
    the noise floor (truth SNR >= snr_found in two channels) that were missed)."""
    found = np.array([m.f_hz for m in idn.modes])
    err = [float(np.min(np.abs(TRUTH_F - f) / TRUTH_F)) for f in found]
    snr = np.array([r.snr for r in recs])
    lo, hi = idn.band
    missed = [f for j, f in enumerate(TRUTH_F) if lo <= f <= hi
              and np.sort(snr[:, j])[-2] >= snr_found
              and not (found.size and np.min(np.abs(found - f) / f) <= 0.005)]
    return max(err, default=0.0), sum(e > 0.005 for e in err), missed


@pytest.mark.slow
@pytest.mark.parametrize("noise, zeta, pre, variant", SWEEP)
def test_sweep(noise, zeta, pre, variant):
    """Measured over the 40 cases (scripts/sweep_ident.py): worst frequency error
    0.39 % (5 % noise, 3 % damping, drift), no spurious mode, no mode above the
    noise floor missed."""
    idn, recs = sweep_case(noise, zeta, pre, variant)
    _check(idn, recs)
    worst, spurious, missed = sweep_numbers(idn, recs)
    assert worst <= 0.005 and spurious == 0 and not missed


def test_peer_sdypy_ema_lscf_agrees():
    """sdypy-EMA's LSCF (frequency domain, a different method family) on the
    spectra of the same decays: every mode both report agrees within 0.5 %.
    The peer is seeded with the truth frequencies (its select_closest_poles);
    in this set-up its LSCF returns no stable pole for the two lowest modes
    (0.5 Hz lines), so at least the four upper ones must be compared."""
    ema = pytest.importorskip("sdypy.EMA")
    chs = _channels(noise=0.02, offset=0.01, rolloff_hz=100.0)
    idn, recs = _identify(chs, 0.012)
    spectra = []
    for r in recs:
        y = r.a[r.t >= 0.015]
        spectra.append(np.fft.rfft(y - y.mean()) * 1e-3)
    freq = np.fft.rfftfreq(recs[0].a[recs[0].t >= 0.015].size, 1e-3)
    peer = ema.Model(frf=np.array(spectra), freq=freq, lower=3, upper=110, pol_order_high=30,
                     frf_form="accelerance")
    peer.get_poles(show_progress=False)
    peer.select_closest_poles(list(TRUTH_F))
    ours = np.array([m.f_hz for m in idn.modes])
    compared = 0
    for f_peer, f_true in zip(peer.nat_freq, TRUTH_F):
        if not f_peer or abs(f_peer - f_true) > 0.02 * f_true:
            continue
        k = int(np.argmin(np.abs(ours - f_peer)))
        assert abs(ours[k] - f_peer) <= 0.005 * f_peer, (ours, peer.nat_freq)
        compared += 1
    assert compared >= 4


def test_peak_amplitude_equals_the_direct_sum():
    """`peak_amplitude` evaluates its equally spaced frequencies with powers of one
    step phasor: equal to the direct sum over an (n_f, n) matrix of exponentials
    (rounding grows with the 41 products: measured <= 3.4e-13, tolerance 1e-11)."""
    from bajadyn.compare.ident import peak_amplitude

    def direct(x, dt, f0, rel=0.01, n_f=41):
        half = rel * f0 + 1.0 / (x.size * dt)
        f = np.linspace(f0 - half, f0 + half, n_f)
        k = np.arange(x.size) * dt
        return np.abs(np.exp(-2j * np.pi * f[:, None] * k[None, :]) @ x).max()

    rng = np.random.default_rng(3)
    for trial in range(60):
        n = int(rng.integers(40, 3000))
        dt = 1.0 / float(rng.choice([500.0, 1000.0, 5000.0]))
        f0 = rng.uniform(1.0, 0.45 / dt)
        t = np.arange(n) * dt
        x = np.exp(-rng.uniform(0, 20) * t) * np.sin(2 * np.pi * rng.uniform(0.98, 1.02) * f0 * t) \
            + 0.1 * rng.standard_normal(n)
        n_f = 41 if trial % 3 else int(rng.integers(1, 60))
        assert peak_amplitude(x, dt, f0, n_f=n_f) == pytest.approx(direct(x, dt, f0, n_f=n_f),
                                                                   rel=1e-11)


def test_split_by_label_separates_chained_modes():
    """Two modes 0.7 % apart (174.84, 176.04 Hz) resolved at the high orders and
    one pole between them at the low orders chain within 0.5 % into one group;
    the split gives the two modes, each without the low orders' pole."""
    from bajadyn.compare.ident import _cluster, _split_by_label
    low = [(o, 175.45 + 0.01 * k) for k, o in enumerate(range(4, 40, 4))]
    high = [(o, f + 1e-3 * k) for k, o in enumerate(range(40, 120, 4))
            for f in (174.84, 176.04)]
    orders = [o for o, _ in low + high]
    f = np.array([v for _, v in low + high])
    groups = _cluster(f, 0.005)
    assert len(groups) == 1
    parts = _split_by_label(f, orders, groups[0], min_repeat=5, resolved_only=True)
    medians = sorted(float(np.median(f[g])) for g in parts)
    assert medians == pytest.approx([174.85, 176.05], abs=0.02)
    # the orders that did not resolve the pair are in neither part
    assert sorted(len(g) for g in parts) == [20, 20]
    # without resolved_only their single pole joins (and pulls) one part
    mixed = _split_by_label(f, orders, groups[0], min_repeat=5)
    assert sorted(len(g) for g in mixed) == [20, 29]
    # a sporadic second pole of one order does not split a mode
    single = [(o, 100.0 + 1e-3 * o) for o in range(4, 120, 4)] + [(60, 100.3)]
    f1 = np.array([v for _, v in single])
    assert len(_split_by_label(f1, [o for o, _ in single], list(range(f1.size)), 5)) == 1


def test_modal_coherence_tells_a_hit_from_a_mode():
    """A free decay's modes have modal amplitude coherence 1; the poles ERA
    fits to a pulse in the middle of the window have less than 0.99."""
    from bajadyn.compare.ident import hankel_basis, modal_coherence, _freq_damp
    dt = 1e-3
    t = np.arange(1500) * dt
    y = sum(a * np.exp(-0.01 * 2 * np.pi * f * t) * np.sin(2 * np.pi * f * t)
            for a, f in ((1.0, 23.0), (0.5, 61.0)))
    s, coh = modal_coherence(y, 300, hankel_basis(y, 300), 4, dt)
    # sigma = 0.01 w_d: undamped f = f_d sqrt(1 + 1e-4)
    f, _ = _freq_damp(s)
    assert np.sort(f[s.imag > 0]) == pytest.approx(np.array([23.0, 61.0]) * math.sqrt(1 + 1e-4),
                                                  rel=1e-8)
    assert coh.min() > 1 - 1e-9
    y_hit = y + 0.3 * np.exp(-((t - 0.6) / 0.004) ** 2)
    s, coh = modal_coherence(y_hit, 300, hankel_basis(y_hit, 300), 40, dt)
    f, z = _freq_damp(s)
    mode = np.array([np.min(np.abs(fk - np.array([23.0, 61.0]))) < 0.05 and zk < 0.02
                     for fk, zk in zip(f, z)])
    assert mode.sum() >= 2 and np.all(coh[mode] > 0.99)
    assert np.all(coh[~mode & (s.imag > 0)] < 0.99)


def test_clean_records_resolve_close_modes():
    """Noise-free records (a simulation's) of two modes 0.7 % apart among four:
    identified to order 300 (a note says so), both within 0.05 %, nothing spurious.
    (Four modes alone the default orders resolve too: this holds the clean path to
    the same answer; the lab frame's null case is where the default orders fail.)"""
    truth = np.array([31.0, 174.84, 176.04, 240.0])
    phi = np.array([[0.3, 0.25, 0.2, 0.1], [0.1, 0.3, 0.12, 0.2], [0.25, 0.05, 0.28, 0.1]])
    chs = [labgen.LabChannel(name=f"c{k + 1}", grid=k + 1, direction="z", residue=phi[k] ** 2,
                             noise=0.0, offset=0.01, rolloff_hz=100.0) for k in range(3)]
    rng = np.random.default_rng(2)
    recs = [labgen.record(truth, 0.012, c, rng=rng) for c in chs]
    idn = identify([RecordIn(c.name, r.t, r.a) for c, r in zip(chs, recs)])
    assert any("clean record" in n for n in idn.notes)
    found = np.array([m.f_hz for m in idn.modes])
    assert found.size == truth.size, found
    assert np.max(np.abs(found / truth - 1.0)) <= 5e-4, found


def test_unpaired_model_mode_verdicts():
    """compare's verdict on an unpaired model mode predicted far above the noise
    (run._unpaired_model_detail): 'test' within the 0.5 % cross-channel tolerance
    of a paired measured mode, 'either' inside its half-power band f (1 +- zeta),
    'model' farther, and 'model' with no paired mode at all (no band to be in)."""
    from types import SimpleNamespace
    from bajadyn.compare.run import _unpaired_model_detail
    dt, n = 1e-3, 2000
    t = np.arange(n) * dt
    model_f = np.array([100.2, 101.0, 110.0])
    unit = np.array([np.exp(-0.02 * 2 * np.pi * f * t) * np.sin(2 * np.pi * f * t)
                     for f in model_f])
    recs = [(SimpleNamespace(channel=SimpleNamespace(name=f"c{k}"), dt=dt), unit,
             np.ones(3), 1.0) for k in range(2)]
    ch = SimpleNamespace(usable=True, noise_floor=1e-3, t_start=0.0)
    ident = SimpleNamespace(settings=dict(min_channels=2, snr_min=5.0, df_rel=0.005),
                            channel=lambda name: ch)
    paired = [(100.0, 0.012, 7)]
    got = _unpaired_model_detail([0, 1, 2], model_f, np.arange(3), recs, ident, paired)
    assert [d["verdict"] for d in got] == ["test", "either", "model"], got
    alone = _unpaired_model_detail([0, 1, 2], model_f, np.arange(3), recs, ident, ())
    assert [d["verdict"] for d in alone] == ["model"] * 3, alone
