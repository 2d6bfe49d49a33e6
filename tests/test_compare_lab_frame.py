"""The null case of issue 11 on a frame that is not the demo: records "written
by a lab" (tests/labgen.py: its own modal superposition of the model's own
modes, 9 driving points, 1000 Hz, 2 s, strike at t = 0 with no pre-trigger and
no t0, 1.2 % damping, a zero offset, a sensor rolling off above 100 Hz, white
noise of a fraction of the peak) compared with the model itself must give an
error <= 0.02 at every noise level (the issue's bound; ERA's frequency scatter
here is ~0.1 %, so 0.02 leaves room for a mis-paired close pair, which would
cost ~0.04 on its own). Measured: 0.0005-0.0009 at 0.5-5 % noise (seeds 1-5);
4e-5 without noise (68 modes to 400 Hz, clusters 0.2-1 % apart resolved: a clean
record is identified at ERA order 300, see bajadyn.compare.ident; was 0.079).

The frame: scripts/make_frame.py with 0.1 m elements: 437 GRIDs, 466 CBEAMs,
clamped at the rear, 9 modes below 100 Hz.
"""
import json
import sys

import numpy as np
import pytest

import labgen
from _support import REPO

DIRS = "zyyyxyxzz"


@pytest.fixture(scope="module")
def frame(tmp_path_factory):
    sys.path.insert(0, str(REPO / "scripts"))
    try:
        import make_frame
    finally:
        sys.path.pop(0)
    saved = make_frame.TARGET_ELEMENT_LENGTH
    make_frame.TARGET_ELEMENT_LENGTH = 0.1
    try:
        built = make_frame.build()
        text = make_frame.deck_text(built)
    finally:
        make_frame.TARGET_ELEMENT_LENGTH = saved
    deck = tmp_path_factory.mktemp("frame440") / "frame440.dat"
    deck.write_text(text)
    from bajadyn.compare.run import solve_range
    from bajadyn.model import build_model
    modes = solve_range(build_model(deck), 500.0)
    points = [(gid, d) for (_, gid, _, _), d in zip(built["accel"], DIRS)]
    f, phi = labgen.modes_at(deck, points, 500.0, modes=modes)
    assert len(built["grids"]) == 437 and (f < 100).sum() == 9
    return deck, modes, points, f, phi


def _lab_set(frame, out, noise, seed, cfc=None):
    deck, _, points, f, phi = frame
    chs = labgen.lab_channels(points, phi, noise=noise, offset=0.01, rolloff_hz=100.0)
    rng = np.random.default_rng(seed)
    recs = [labgen.record(f, 0.012, c, rng=rng) for c in chs]
    return labgen.write_set(out, chs, recs, model=deck, cfc=cfc)


@pytest.mark.parametrize("noise", [
    pytest.param(0.0, marks=pytest.mark.slow),
    pytest.param(0.005, marks=pytest.mark.slow),
    pytest.param(0.02, marks=pytest.mark.slow),
    0.05])
def test_null_case(frame, tmp_path, noise):
    from bajadyn.compare.run import compare_model

    manifest = _lab_set(frame, tmp_path, noise, seed=1)
    result = compare_model(frame[0], manifest, modes=frame[1])
    assert result.error <= 0.02, [(m.f_test, m.f_model) for m in result.modes]
    assert len(result.modes) >= 6
    assert all(m.model_mode is not None for m in result.modes)
    # nothing the test could see is left unexplained on records of the model itself
    assert not [d for d in result.unpaired_model_detail if d["verdict"] == "model"]


def test_null_case_cli_issue_records(frame, tmp_path):
    """The issue's records (2 % noise, cfc = 60 as a user would add) through the
    CLI: error <= 0.02, the JSON's identification block, and --png."""
    manifest = _lab_set(frame, tmp_path, 0.02, seed=2, cfc=60)
    out = tmp_path / "c.json"
    png = tmp_path / "stab.png"
    from click.testing import CliRunner

    from bajadyn.cli import main

    res = CliRunner().invoke(main, ["compare", str(frame[0]), str(manifest), "--json",
                                    str(out), "--png", str(png), "--no-history"])
    assert res.exit_code == 0, res.output
    js = json.loads(out.read_text())
    assert js["error"] <= 0.02 and js["test"] == "lab-impact" and js["model"]
    ident = js["identification"]
    assert ident["band_hz"][1] == pytest.approx(100.0)          # CFC 60's -3 dB
    assert any("CFC 60" in w for w in ident["band_why"])
    assert 6 <= len(ident["modes"]) <= 9
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize("noise", [
    pytest.param(0.0, marks=pytest.mark.slow),
    pytest.param(0.005, marks=pytest.mark.slow),
    0.02,
    pytest.param(0.05, marks=pytest.mark.slow)])
def test_null_case_diagnose_finds_nothing(frame, tmp_path, noise):
    """The issue's null case for diagnose: records of the model itself, every noise
    level, all four structural effects fitted to what compare identifies; nothing
    may be significant (none may even beat the baseline by the likelihood ratio)."""
    from bajadyn.diagnose.command import run_diagnosis

    manifest = _lab_set(frame, tmp_path, noise, seed=1)
    d = run_diagnosis(str(frame[0]), str(manifest))
    assert d.baseline_error <= 0.02
    assert d.winner is None and not any(e.significant for e in d.entries), \
        [(e.name, e.values, e.chi2, e.better, e.adequate) for e in d.entries]
