"""diagnose: the effect library, apply round trips, registry, significance rule.

Fast: each test solves the reference frame a few times at most.
"""
import math
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest

from bajadyn.diagnose import PLANNED, register_effect, select_effects
from bajadyn.diagnose import registry
from bajadyn.diagnose.apply import apply_effect
from bajadyn.diagnose.effects import AddedMass, DensityScale, Effect, ModulusScale, Parameter, Subject
from bajadyn.diagnose.effects.support_stiffness import SupportStiffness, boundary_dofs
from bajadyn.diagnose.evaluate import evaluate, fast_modes
from bajadyn.diagnose.fit import FitTask, run_fit_task
from bajadyn.diagnose.rank import Ranked, critical, judge
from bajadyn.diagnose.target import make_target
from bajadyn.deck.numbers import parse_real
from bajadyn.errors import InputError
from bajadyn.modal import solve_modes
from bajadyn.model import build_model

FRAME = Path(__file__).resolve().parents[1] / "decks" / "baja-frame" / "frame.dat"


@pytest.fixture(scope="module")
def frame():
    return build_model(str(FRAME))


CASES = [
    (SupportStiffness(), {"kt": 3.0e5, "kr": 2.0e4}, None),
    (SupportStiffness(), {"kt": 4.0e7, "kr": 9.0e5}, None),
    (AddedMass(), {"mass": 0.7}, 1306),
    (AddedMass(), {"mass": 2.5}, 3402),
    (DensityScale(), {"factor": 1.07}, None),
    (ModulusScale(), {"factor": 0.93}, None),
]


@pytest.mark.parametrize("effect, values, location", CASES,
                         ids=[f"{c[0].name}-{i}" for i, c in enumerate(CASES)])
def test_cards_reproduce_the_modified_model(frame, tmp_path, effect, values, location):
    """--apply writes cards that every command reads back to the same modes as `modify`."""
    out = tmp_path / "fixed.dat"
    apply_effect(str(FRAME), effect, values, location, str(out))
    text = out.read_text()
    assert text.startswith("$ written by bajadyn")
    assert f"bajadyn diagnose --apply: {effect.name}" in text
    written = build_model(str(out))
    expected = fast_modes(effect.modify(Subject(frame), values, location).model, 10).freq_hz
    got = solve_modes(written, n_modes=10).freq_hz
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    base = solve_modes(frame, n_modes=10).freq_hz
    assert np.max(np.abs(got / base - 1)) > 1e-3  # the effect changed the modes


def test_support_stiffness_replaces_the_spc1(frame, tmp_path):
    out = tmp_path / "fixed.dat"
    apply_effect(str(FRAME), SupportStiffness(), {"kt": 1e6, "kr": 1e5}, None, str(out))
    written = build_model(str(out))
    assert len(written.spc_dof) == 0
    assert len(written.spring_k) == 24 and np.all(written.spring_dof[:, 1] == -1)
    np.testing.assert_array_equal(np.sort(written.spring_dof[:, 0]), boundary_dofs(frame))
    assert set(written.spring_k) == {1e6, 1e5}
    assert "SPC1" not in [c.split()[0] for c in out.read_text().splitlines() if c and c[0] != "$"]


def test_added_mass_card_in_deck_units(tmp_path):
    """A deck in MM-T-S gets its CONM2 in tonnes; the model mass grows by the SI value."""
    model = build_model(str(FRAME), units="MM-T-S")
    e = AddedMass()
    cards = e.cards(None, Subject(model), {"mass": 0.5}, 1306)
    assert cards.add[0].name == "CONM2"
    assert parse_real(cards.add[0].fields[4])[0] == pytest.approx(0.5 / 1000.0)


def test_density_and_modulus_are_exactly_dual(frame):
    """From frequencies alone only E/rho counts: factor f on rho == 1/f on E."""
    a = fast_modes(DensityScale().modify(Subject(frame), {"factor": 1.2}).model, 8).freq_hz
    b = fast_modes(ModulusScale().modify(Subject(frame), {"factor": 1 / 1.2}).model, 8).freq_hz
    np.testing.assert_allclose(a, b, rtol=1e-8)


def test_fast_modes_match_solve_modes(frame):
    a = fast_modes(frame, 12)
    b = solve_modes(frame, n_modes=12)
    np.testing.assert_allclose(a.freq_hz, b.freq_hz, rtol=1e-9)
    for i in range(12):
        x, y = a.shapes[i].ravel(), b.shapes[i].ravel()
        assert abs(x @ y) / (np.linalg.norm(x) * np.linalg.norm(y)) == pytest.approx(1.0, abs=1e-9)


def test_parameters_declare_units_bounds_start():
    for cls in (SupportStiffness, AddedMass, DensityScale, ModulusScale):
        e = cls()
        assert e.kinds == ("impact", "frequencies")
        for p in e.parameters:
            assert p.unit and p.lower < p.start < p.upper or p.lower <= p.start <= p.upper
    assert [p.name for p in SupportStiffness.parameters] == ["kt", "kr"]
    assert [p.name for p in AddedMass.parameters] == ["mass"]


# -- registry ---------------------------------------------------------------

class ToyEffect(Effect):
    """A user effect: every beam's non-structural mass raised by ``nsm`` [kg/m]."""

    name = "toy-nsm"
    kinds = ("impact", "frequencies")
    summary = "non-structural mass on every tube"
    parameters = (Parameter("nsm", "kg/m", 0.0, 2.0, 0.2, log=False, null=0.0),)

    def modify(self, subject, values, location=None):
        from dataclasses import replace
        m = subject.model
        return subject.with_model(replace(m, beam_nsm=m.beam_nsm + float(values["nsm"])))

    def cards(self, deck, subject, values, location=None):  # pragma: no cover - not applied here
        raise NotImplementedError


def test_transient_effects_are_registered_for_transient_tests_only():
    names = {e.name for e in select_effects(None, "transient")}
    assert names == {"belt-slack", "belt-pretension", "belt-friction", "seat-friction",
                     "belt-stiffness", "seat-stiffness", "joint-damping", "pulse-shift"}
    assert not PLANNED
    with pytest.raises(InputError, match="explains transient"):
        select_effects(["belt-slack"], "impact")
    with pytest.raises(InputError, match="unknown effect"):
        select_effects(["table-mass"], "impact")
    names = [e.name for e in select_effects(None, "impact")]
    assert names == ["support-stiffness", "added-mass", "density-scale", "modulus-scale"]


def test_register_effect_and_entry_point(monkeypatch, frame):
    monkeypatch.setattr(registry, "_registered", {})
    monkeypatch.setattr(registry, "_loaded_entry_points", False)
    ep = EntryPoint(name="toy-nsm", value=f"{__name__}:ToyEffect", group=registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry, "entry_points", lambda group: [ep] if group == ep.group else [])
    names = [e.name for e in select_effects(None, "impact")]
    assert "toy-nsm" in names
    with pytest.raises(ValueError, match="already registered"):
        register_effect(ToyEffect)
    with pytest.raises(ValueError, match="already registered"):
        register_effect(DensityScale())
    # a user effect fits like a built-in one (identical twin, frequencies only)
    truth = ToyEffect().modify(Subject(frame), {"nsm": 0.5}).model
    f = fast_modes(truth, 10).freq_hz
    target = make_target(f)
    out = run_fit_task(FitTask(frame, ToyEffect(), target, {"nsm": 0.2}))
    assert out.values["nsm"] == pytest.approx(0.5, rel=1e-3)


# -- significance -----------------------------------------------------------

def _entry(name, chi2, k, n_loc=1):
    eff = Effect()
    eff.name = name
    return Ranked(rank=0, effect=eff, values={}, location=None, location_json={}, chi2=chi2,
                  error=0.0, explained=0.0, k=k, n_locations=n_loc)


def test_likelihood_ratio_rule():
    # baseline chi2 60 over 100 residuals: a 1-parameter fall of 7 is significant, 6 is not
    e = judge([_entry("a", 53.0, 1), _entry("b", 54.0, 1)], 60.0, 100)[0]
    assert critical(1) == pytest.approx(6.635, abs=1e-3)
    assert [x.significant for x in e] == [True, False]
    # the same fall for a searched location over 500 grids is not significant
    e = judge([_entry("m", 53.0, 1, 500)], 60.0, 100)[0]
    assert not e[0].significant
    assert critical(1, 500) == pytest.approx(18.19, abs=0.01)  # chi2_1 quantile at 0.01/500
    # two parameters need more
    e = judge([_entry("s", 53.0, 2)], 60.0, 100)[0]
    assert not e[0].significant
    # a misfit far above the scatter (c = 400/38) scales the statistic down: "a" is
    # better than the baseline, "b" is not -- but chi2 400 over 38 degrees of freedom
    # does not explain the test, so neither is significant (adequacy)
    e, c = judge([_entry("a", 400.0, 2), _entry("b", 770.0, 1)], 800.0, 40)
    assert c == pytest.approx(400.0 / 38.0)
    assert e[0].name == "a" and e[0].better and not e[1].better
    assert not e[0].adequate and not e[0].significant and e[0].dof == 38
    assert e[0].verdict == "better than nothing, but does not explain the test"
    # adequacy: chi2 against n - k' degrees of freedom at alpha = 0.01 (chi2_38 0.99
    # quantile = 61.16); a searched location counts as one more parameter
    e = judge([_entry("a", 61.0, 2), _entry("b", 61.4, 2)], 800.0, 40)[0]
    assert [x.adequate for x in e] == [True, False] and e[0].significant
    e = judge([_entry("m", 60.5, 1, 500)], 800.0, 40)[0]
    assert e[0].dof == 38 and e[0].adequate and e[0].verdict == "explains the test"
    # ties: AIC within 2
    e = judge([_entry("d", 10.0, 1), _entry("e", 10.5, 1), _entry("f", 30.0, 1)], 100.0, 40)[0]
    assert e[0].ties == ["e"] and e[1].ties == ["d"] and e[2].ties == []


def test_far_bound_is_not_adequate():
    """A parameter stopped at the end of its range (not the unchanged model's end) makes
    the effect inadequate even with a small chi2; the null-side bound does not."""
    from bajadyn.diagnose.rank import far_bounds
    mod = ModulusScale()
    assert far_bounds(mod, {"factor": 0.5}, ("factor",)) == ("factor",)
    sup = SupportStiffness()
    assert far_bounds(sup, {"kt": 1e11, "kr": 1e9}, ("kt", "kr")) == ()     # rigid: the null
    assert far_bounds(sup, {"kt": 1e4, "kr": 1e5}, ("kt",)) == ("kt",)     # softest allowed
    assert far_bounds(sup, {"kt": 1e6, "kr": 1.0}, ("kr",)) == ()          # pinned: an answer
    am = AddedMass()
    bounds = ({"mass": 0.0}, {"mass": 10.3})
    assert far_bounds(am, {"mass": 0.0}, ("mass",), bounds) == ()
    assert far_bounds(am, {"mass": 10.3}, ("mass",), bounds) == ("mass",)
    e = _entry("m", 1.0, 1)
    e.effect, e.values, e.at_bound = mod, {"factor": 0.5}, ("factor",)
    (r,), _ = judge([e], 100.0, 10)
    assert r.better and not r.adequate and not r.significant and r.far_bound == ("factor",)


def test_evaluate_dead_zone_and_unpaired(frame):
    f = fast_modes(frame, 12).freq_hz
    rng = np.column_stack([f[:6] * 0.99, f[:6] * 1.01])
    t = make_target(f[:6], rng)
    ev = evaluate(frame, t)
    assert ev.error == 0.0 and ev.chi2 == 0.0
    t = make_target(np.append(f[:6], 3.0))  # a 3 Hz fixture mode the model does not have
    ev = evaluate(frame, t)
    assert math.isclose(ev.per_mode[-1], 1.0) and ev.error == pytest.approx(1.0 / 7.0, abs=1e-6)


class ZoneEffect(ToyEffect):
    """A user effect searched over named zones (its locations are not GRIDs)."""

    name = "zone-nsm"
    summary = "non-structural mass on the front or the rear half of the tubes"

    def locations(self, subject):
        return ["front", "rear"]

    def modify(self, subject, values, location=None):
        from dataclasses import replace
        m = subject.model
        nsm = np.array(m.beam_nsm, float)
        half = len(nsm) // 2
        nsm[slice(0, half) if location == "front" else slice(half, None)] += float(values["nsm"])
        return subject.with_model(replace(m, beam_nsm=nsm))


def test_user_effect_with_named_locations_is_polished_per_location(frame):
    """The exact-polish stage treats only GRID locations (added-mass) by region; a user
    effect's own locations (here zone names) keep the best distinct ones (found by a
    review in session 11: a zone name went into node_index and raised)."""
    from bajadyn.diagnose.core import diagnose_modal
    from bajadyn.diagnose.effects import Subject
    from bajadyn.diagnose.target import make_target
    truth = ZoneEffect().modify(Subject(frame), {"nsm": 0.3}, "rear").model
    f = np.asarray(solve_modes(truth, n_modes=16).freq_hz)
    f = f[f > 1.0][:8]
    d = diagnose_modal(frame, make_target(f, name="zones"), [ZoneEffect()], progress=False)
    top = d.entries[0]
    assert top.name == "zone-nsm" and top.location == "rear"
    assert top.values["nsm"] == pytest.approx(0.3, rel=0.05)


def test_mirror_images_of_a_symmetric_frame(frame):
    """baja-frame is symmetric about y = 0 except for a few members: the image of a GRID at
    +y is the GRID at -y (same x, z); a frame with no such plane gets none."""
    from bajadyn.diagnose.fit import mirror_images
    grids = frame.node_id[np.abs(frame.node_xyz[:, 1]) > 0.05]
    xyz = frame.node_xyz[frame.node_index(grids)]
    picks = [int(np.argmax(xyz[:, 1])), int(np.argmin(xyz[:, 0]))]
    images = mirror_images(frame, grids, picks, 2)
    assert images, "no image found"
    for i, j in zip(picks, images):
        np.testing.assert_allclose(xyz[j], xyz[i] * [1, -1, 1], atol=0.005)
    rng = np.random.default_rng(0)
    from types import SimpleNamespace
    cloud = rng.uniform(0.0, 1.0, (50, 3))
    fake = SimpleNamespace(node_xyz=cloud, node_index=lambda ids: np.asarray(ids) - 1,
                           spc_dof=np.zeros(0, np.int64))
    assert mirror_images(fake, np.arange(1, 51), [0, 1, 2], 3) == []
    # a line of GRIDs is symmetric about its middle, but not once one end is clamped
    line = np.c_[np.linspace(0.0, 1.0, 11), np.zeros(11), np.zeros(11)]
    free = SimpleNamespace(node_xyz=line, node_index=lambda ids: np.asarray(ids) - 1,
                           spc_dof=np.zeros(0, np.int64))
    assert mirror_images(free, np.arange(2, 12), [0], 1) == [9]       # GRID 2 -> GRID 11
    clamped = SimpleNamespace(**{**vars(free), "spc_dof": np.arange(6)})  # GRID 1 clamped
    assert mirror_images(clamped, np.arange(2, 12), [0], 1) == []
