"""decks/baja-car/thesis-sled: the thesis' sled numbers as manifests.

Each stated number must be in the thesis text (read from ../shared/seed when
it is there), and each manifest must compare against a results file of the
coupled layout (belt load-cell elements, occupant segments, the frame grid).
"""
import re
from pathlib import Path

import numpy as np
import pytest

from bajadyn.compare.run import compare_model
from bajadyn.measure.manifest import load_manifest

ROOT = Path(__file__).resolve().parents[1]
CASES = sorted((ROOT / "decks" / "baja-car" / "thesis-sled").glob("*.toml"))
SEED = ROOT.parent / "shared" / "seed"
G0 = 9.80665


def test_four_cases_each_with_sources():
    assert [c.stem for c in CASES] == ["high-tension", "loose", "low-friction", "self-tight"]
    for path in CASES:
        m = load_manifest(path)
        assert m.test.kind == "transient" and m.peaks and not m.channels
        assert m.test.model.name == "sled.dat" and m.test.occupant.name == f"{path.stem}.ain"
        assert m.test.model.is_file() and m.test.occupant.is_file()
        for pk in m.peaks:
            assert pk.source and pk.source.startswith("thesis"), (path.name, pk.name)


def test_case_decks_match_their_generator():
    """scripts/make_thesis_sled.py writes the decks; they must not be edited by hand.
    (Cheap parts only: the generator's text edits, not its preload bisection.)"""
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location(
        "make_thesis_sled", ROOT / "scripts" / "make_thesis_sled.py")
    gen = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        spec.loader.exec_module(gen)
    finally:
        sys.path.remove(str(ROOT / "scripts"))
    folder = ROOT / "decks" / "baja-car" / "thesis-sled"
    base = (ROOT / "decks" / "baja-car" / "driver.ain").read_text()
    for case, c in gen.CASES.items():
        text = (folder / f"{case}.ain").read_text()
        seat = gen._set_function_d2(base, "SEAT FRICTION", c["seat_mu"])
        assert gen._set_function_d2(seat, "BELT FRICTION", c["belt_mu"]).split("\n")[140:152] \
            == text.split("\n")[140:152], case
    deck = (folder / "sled.dat").read_text()
    assert f"ENDTIME = {gen.END_TIME!r}" in deck and deck.count("MOMENT         2") == 2


def test_preloads_are_what_the_cases_say():
    """The initial belt tensions of each case deck, from bajadyn's initial state."""
    from bajadyn.ain import read_ain
    from bajadyn.occupant.model import build_occupant_model
    from bajadyn.occupant.state import init_state
    from bajadyn.occupant.tree import kernel_arrays

    want = {"low-friction": (0, 0, 25, 25), "loose": (0, 0, 0, 0),
            "self-tight": (40, 40, 40, 40), "high-tension": (75, 75, 75, 75)}
    for case, target in want.items():
        om = build_occupant_model(read_ain(ROOT / "decks" / "baja-car" / "thesis-sled"
                                           / f"{case}.ain"))
        st = init_state(om, kernel_arrays(om))
        got = [float(np.max(st.sec_T[a:a + n]))
               for a, n in zip(om.belt_point_adr, om.belt_point_num)]
        # the slack is written with 6 decimals of an inch: 1e-6 in of 1 m of belt ~ 0.01 N
        np.testing.assert_allclose(got, target, atol=0.5, err_msg=case)


def _seed_text():
    files = sorted(SEED.glob("*.txt")) if SEED.is_dir() else []
    if not files:
        pytest.skip(f"the thesis text is not at {SEED} (../shared/seed beside the repository)")
    return " ".join(f.read_text(encoding="utf-8", errors="replace") for f in files)


def test_every_stated_number_is_in_the_thesis():
    text = _seed_text()
    for path in CASES:
        for pk in load_manifest(path).peaks:
            if pk.value_range is not None:
                continue                      # bounds, checked by the next test
            v = abs(pk.value)
            if pk.unit == "N":
                pattern = rf"\b{v:g} ?(N|Newtons)\b"
            else:
                assert pk.unit == "g"
                pattern = rf"\b{v:g} ?G\b"
            assert re.search(pattern, text), f"{path.name} {pk.name}: {v:g} {pk.unit} not found"


def test_bounds_are_the_thesis_bounds():
    text = _seed_text()
    assert re.search(r"under 10 ?g", text, re.IGNORECASE) or "10 g" in text.lower() or \
        re.search(r"10 ?G", text)
    for path in CASES:
        ranges = {pk.name: pk.value_range for pk in load_manifest(path).peaks if pk.value_range}
        assert ranges["head-under-10g"] == (0.0, 10.0)
        # a signed channel: "within +-1.5 g" (a [0, 1.5] range counted a -2.2 g extreme
        # by its distance to 0, unscaled: 221 %, and +2.2 g as 47 %)
        assert ranges["frame-z-within-1.5g"] == (-1.5, 1.5)


def _coupled_like_results(path, lap_n, shoulder_n, head_g):
    """A results file in the layout of `bajadyn run deck.dat occ.ain`."""
    from bajadyn.results.writer import ResultsWriter

    t = np.arange(0.0, 1.0, 1e-3)
    pulse = np.sin(np.pi * np.clip((t - 0.1) / 0.3, 0.0, 1.0))
    with ResultsWriter(path, {"solver": "test"}) as w:
        w.write_static("mesh/node_id", np.array([13, 706]), units="1", scale=True)
        w.write_static("mesh/coordinates", np.zeros((2, 3)), units="m")
        w.write_static("mesh/belt/element_id", np.array([42001, 43084]), units="1")
        w.write_static("occupant/segment_id", np.arange(1, 4), units="1", scale=True)
        w.write_static("occupant/segment_name", np.array([b"LT", b"UT", b"H"]), units="1")
        w.series("node/acceleration", (2, 3), units="m/s^2", entity_scale="mesh/node_id")
        w.series("element/belt/force", (2,), units="N")
        for name in ("occupant/acceleration", "occupant/acceleration_local"):
            w.series(name, (3, 3), units="m/s^2", dtype="f8",
                     entity_scale="occupant/segment_id")
        for k, p in enumerate(pulse):
            body = np.zeros((3, 3))
            body[:, 0] = -head_g * G0 * p
            node = np.zeros((2, 3))
            node[1, 2] = 0.5 * G0 * p
            w.append_step(t[k], k, {"node/acceleration": node,
                                    "element/belt/force": np.array([lap_n, shoulder_n]) * p,
                                    "occupant/acceleration": body,
                                    "occupant/acceleration_local": body})
    return path


def test_a_model_that_matches_the_thesis_scores_zero(tmp_path):
    match = {"high-tension": (450.0, 325.0), "loose": (480.0, 500.0),
             "low-friction": (600.0, 400.0), "self-tight": (500.0, 500.0)}
    for path in CASES:
        lap, shoulder = match[path.stem]
        good = compare_model(_coupled_like_results(tmp_path / f"{path.stem}.h5", lap, shoulder,
                                                   6.0), path)
        # CFC 60 on a 300 ms half sine changes its peak by < 0.1 %
        assert good.error < 2e-3, (path.name, [(p.name, p.error) for p in good.peaks])
        wild = compare_model(_coupled_like_results(tmp_path / f"w-{path.stem}.h5", 5000.0,
                                                   3000.0, 12.0), path)
        assert wild.error > 0.14          # self-tight: 3 of 4 bounds 20 % over
        errors = {p.name: p.error for p in wild.peaks}
        assert errors["head-under-10g"] == pytest.approx(0.2, rel=2e-3)   # 12 g vs <= 10 g
