"""diagnose: hidden-effect (identical-twin and other-code) tests, validation.md §7.3.

Each case makes "measured" modes from the reference frame with a change the
baseline deck lacks (`bajadyn.diagnose.synthetic`: frequency scatter over
the sensors reported as ranges, per-sensor roll-off, mode-shape noise, modes
the sensors do not see dropped), writes them as a manifest, and runs the
diagnosis on the unchanged deck.  Magnitudes, positions and noise seeds
vary; the default run keeps one compliant-table case (through the CLI with
--apply and compare) and one null case, the rest is marked slow.
"""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from bajadyn.diagnose.command import diagnose, run_diagnosis
from bajadyn.diagnose.effects import AddedMass, DensityScale, ModulusScale, Subject, SupportStiffness
from bajadyn.diagnose.synthetic import synthetic_test, write_manifest
from bajadyn.modal import solve_modes
from bajadyn.model import build_model

FRAME = Path(__file__).resolve().parents[1] / "decks" / "baja-frame" / "frame.dat"


@pytest.fixture(scope="module")
def frame():
    return build_model(str(FRAME))


def _manifest(tmp_path, truth, sensors, seed, **kw):
    test = synthetic_test(truth, sensors, np.random.default_rng(seed), **kw)
    return str(write_manifest(test, tmp_path / "test.toml", name=f"twin-{seed}"))


def _compare_error(deck, manifest):
    from bajadyn.compare.run import compare_model
    return compare_model(deck, manifest).error


def test_compliant_table_cli_apply_and_error_falls(frame, tmp_path):
    rng = np.random.default_rng(11)
    kt, kr = 10 ** rng.uniform(5.5, 6.5), 10 ** rng.uniform(4.3, 5.3)
    truth = SupportStiffness().modify(Subject(frame), {"kt": kt, "kr": kr}).model
    manifest = _manifest(tmp_path, truth, frame.sets[9000], seed=11)
    out_json, fixed = tmp_path / "d.json", tmp_path / "fixed.dat"
    r = CliRunner().invoke(diagnose, [str(FRAME), manifest, "--json", str(out_json),
                                      "--apply", "1", "-o", str(fixed)])
    assert r.exit_code == 0, r.output
    assert "Most likely missing effect: support-stiffness" in r.output
    d = json.loads(out_json.read_text())
    assert set(d) == {"test", "model", "baseline", "effects"} and "error" in d["baseline"]
    first = d["effects"][0]
    assert {"rank", "name", "parameters", "location", "error", "explained", "significant",
            "why"} <= set(first)
    assert first["name"] == "support-stiffness" and first["significant"] and first["rank"] == 1
    assert first["location"]["grids"] == [1, 2, 13, 14]
    assert first["parameters"]["kt"] == pytest.approx(kt, rel=0.3)
    assert "likelihood ratio" in first["why"]
    # the written deck is an ordinary deck, and the error falls by >= 80 % (as compare computes it)
    solve_modes(build_model(str(fixed)))
    before, after = _compare_error(str(FRAME), manifest), _compare_error(str(fixed), manifest)
    assert before > 0.02
    assert after <= 0.2 * before, (before, after)


def test_null_case_nothing_significant(frame, tmp_path):
    manifest = _manifest(tmp_path, frame, frame.sets[9000], seed=5)
    d = run_diagnosis(str(FRAME), manifest)
    assert d.winner is None and not d.significant
    assert all(not e["significant"] for e in d.to_json()["effects"])
    from bajadyn.diagnose.report import format_text
    assert any(line.startswith("No effect is significant") for line in format_text(d))


# -- slow variants ----------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("kt, kr, seed", [(3e5, 3e4, 1), (2e6, 2e5, 2), (1e7, 5e4, 3), (6e5, 8e5, 4)])
def test_compliant_table_varied(frame, tmp_path, kt, kr, seed):
    truth = SupportStiffness().modify(Subject(frame), {"kt": kt, "kr": kr}).model
    manifest = _manifest(tmp_path, truth, frame.sets[9000], seed, scatter=0.004)
    d = run_diagnosis(str(FRAME), manifest)
    assert d.entries[0].name == "support-stiffness" and d.entries[0].significant
    assert d.entries[0].error <= 0.2 * d.baseline_error


def _detectable_grids(frame, sensors, rng, n):
    """Non-sensor GRIDs where 0.5 kg moves some of the lowest 12 modes by > 1.5 %."""
    res = solve_modes(frame, n_modes=12)
    q = (res.shapes[:, :, :3] ** 2).sum(axis=2)             # (n_mode, n_node) 1/kg
    shift = 1 - 1 / np.sqrt(1 + 0.5 * q)
    ok = (shift.max(axis=0) > 0.015) & ~np.isin(frame.node_id, sensors)
    return rng.choice(frame.node_id[ok], size=n, replace=False)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [21, 22, 23])
def test_added_mass_found_and_located(frame, tmp_path, seed):
    rng = np.random.default_rng(seed)
    grid = int(_detectable_grids(frame, frame.sets[9000], rng, 1)[0])
    mass = float(rng.uniform(0.5, 1.0))
    truth = AddedMass().modify(Subject(frame), {"mass": mass}, grid).model
    manifest = _manifest(tmp_path, truth, frame.sets[9000], seed)
    d = run_diagnosis(str(FRAME), manifest)
    top = d.entries[0]
    assert top.name == "added-mass" and top.significant, [(e.name, e.chi2) for e in d.entries]
    dist = np.linalg.norm(frame.node_xyz[frame.node_index(int(top.location))]
                          - frame.node_xyz[frame.node_index(grid)])
    assert dist <= 0.3, (grid, top.location, dist)
    assert top.values["mass"] == pytest.approx(mass, rel=0.5)
    assert top.error <= 0.2 * d.baseline_error or top.error < 1e-3


@pytest.mark.slow
@pytest.mark.parametrize("effect, factor, seed", [(DensityScale(), 1.12, 31), (ModulusScale(), 0.9, 32)])
def test_material_change_reported_indistinguishable(frame, tmp_path, effect, factor, seed):
    truth = effect.modify(Subject(frame), {"factor": factor}).model
    manifest = _manifest(tmp_path, truth, frame.sets[9000], seed)
    d = run_diagnosis(str(FRAME), manifest)
    top = d.entries[0]
    assert top.name in ("density-scale", "modulus-scale") and top.significant
    other = "modulus-scale" if top.name == "density-scale" else "density-scale"
    assert other in top.ties and "indistinguishable" in top.why
    assert top.error <= 0.2 * d.baseline_error or top.error < 1e-3


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) is not installed")
@pytest.mark.parametrize("kt, seed", [(1e6, 41), (4e6, 42)])
def test_truth_from_calculix(frame, tmp_path, kt, seed):
    """Frequencies from CalculiX (B32R beams, translational springs at the clamps -- ccx
    SPRING1 has no rotational form, so the clamp rotations are free there): the baseline is
    itself ~1 % stiff against ccx, and support-stiffness must still rank first."""
    from dataclasses import replace
    from bajadyn.diagnose.target import make_target
    from bajadyn.diagnose.core import diagnose_modal
    from bajadyn.export.calculix import run_ccx
    truth = SupportStiffness().modify(Subject(frame), {"kt": kt, "kr": 1.0}).model
    tr = truth.spring_dof[:, 0] % 6 < 3
    truth = replace(truth, spring_id=truth.spring_id[tr], spring_dof=truth.spring_dof[tr],
                    spring_k=truth.spring_k[tr], spring_ge=truth.spring_ge[tr])
    f = run_ccx(truth, 12, str(tmp_path / "ccx"), beam_subdivide=2)
    rng = np.random.default_rng(seed)
    f_meas = f * (1 + 0.003 * rng.standard_normal(len(f)))
    d = diagnose_modal(str(FRAME), make_target(f_meas, name="ccx"))
    assert d.entries[0].name == "support-stiffness" and d.entries[0].significant
    assert d.entries[0].error <= 0.2 * d.baseline_error


# -- lab records of CalculiX truths (issue 11 / 13) ---------------------------
# The truth of each case is CalculiX's (tests/_ccxlab.py: ccx B32R beams, shapes read
# from its .frd; the CI case reads the stored ccx output, a slow test checks that a
# fresh ccx run still gives it), the records are tests/labgen.py's (9 driving points,
# 1000 Hz, 2 s, 2 % noise, offset, 100 Hz roll-off, no pre-trigger, no t0), and the
# manifest has records only: diagnose fits what compare identifies. ccx's beams are
# 0.2-0.9 % stiffer than bajadyn's CBEAMs on this frame (test_calculix_tube_cantilever:
# why), so the model is never exact.

def _lab_records(tmp_path, f, phi, seed=7):
    import _lab
    import labgen
    keep = f < 400.0
    chs = labgen.lab_channels(_lab.buggy_frame()["sensors"], phi[:, keep], noise=0.02,
                              offset=0.01, rolloff_hz=100.0)
    rng = np.random.default_rng(seed)
    recs = [labgen.record(f[keep], 0.012, c, rng=rng) for c in chs]
    base = tmp_path / "buggy.dat"
    base.write_text(_lab.buggy_frame_text())
    return base, labgen.write_set(tmp_path / "lab", chs, recs, model=base)


def _applied_error(d, base, manifest, tmp_path):
    from bajadyn.compare.run import compare_model
    from bajadyn.diagnose.apply import apply_ranked
    fixed = tmp_path / "fixed.dat"
    apply_ranked(str(base), d, 1, str(fixed))
    return compare_model(str(fixed), str(manifest)).error


def test_calculix_density_lab_records(tmp_path):
    """CI: steel 12 % denser in the truth (stored ccx modes). Measured: density-scale
    first (factor 1.10: the density less ccx's stiffness excess), significant and
    adequate, tied with modulus-scale (frequencies see only E/rho; not fitted here to
    keep the test short), support-stiffness not significant; error 0.049 -> 0.002.
    Also: the baseline error diagnose reports is compare's (its fit pairs by
    `likelihood_pairing`, the errors are compare's)."""
    import _ccxlab
    from bajadyn.compare.run import compare_model
    f, phi = _ccxlab.read_stored("density")
    base, manifest = _lab_records(tmp_path, f, phi)
    result = compare_model(str(base), str(manifest))
    d = run_diagnosis(str(base), str(manifest), effects=["density-scale", "support-stiffness"])
    assert d.baseline_error == pytest.approx(result.error, rel=1e-9)
    top = d.entries[0]
    assert top.name == "density-scale" and top.significant, [(e.name, e.chi2) for e in d.entries]
    assert top.values["factor"] == pytest.approx(1.12 / 1.018, rel=0.02)
    assert not d.entries[1].significant
    assert _applied_error(d, base, manifest, tmp_path) <= 0.2 * d.baseline_error


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) is not installed")
def test_stored_calculix_truth_is_current(tmp_path):
    import _ccxlab
    f, phi = _ccxlab.truth_of("density", str(tmp_path))
    f0, phi0 = _ccxlab.read_stored("density")
    np.testing.assert_allclose(f, f0, rtol=1e-6)
    np.testing.assert_allclose(np.abs(phi), np.abs(phi0), rtol=1e-4, atol=1e-6)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) is not installed")
@pytest.mark.parametrize("case", [
    # measured (session 9, since the identification fits the top order's out-of-band
    # poles with the modes): added-mass first, 0.46 kg at GRID 1303, 0.12 m from the
    # truth's 0.8 kg at GRID 1305, adequate (chi2 7.0, p 0.42) and significant; error
    # 0.336 -> 0.0035 after --apply 1 (-99 %); the mass is low (ccx's stiffer frame, a
    # neighbouring grid). It was a strict xfail: 0.19 kg at GRID 2010, not adequate.
    "bracket",
    # measured (session 11, the fit pairing by likelihood): support-stiffness first,
    # kt = 5.09e5 N/m, kr = 1 N m/rad (truth 5e5 and free rotations), chi2 12.8 over 15,
    # adequate and significant; compare's error 0.678 -> 0.031 (-95 %: compare still pairs
    # the 94.2 Hz mode, seen in two channels, with a 133 Hz model mode). It was a strict
    # xfail: with compare's pairing inside the fit, kt 3.9e5, chi2 1585, not adequate.
    "support"])
def test_calculix_hidden_lab_records(tmp_path, case):
    """All four effects on records of a fresh ccx truth: the right effect first and
    significant, a bracket within 0.3 m, the error falls >= 80 % after --apply 1."""
    import _ccxlab
    f, phi = _ccxlab.truth_of(case, str(tmp_path))
    base, manifest = _lab_records(tmp_path, f, phi)
    d = run_diagnosis(str(base), str(manifest))
    top = d.entries[0]
    want = {"bracket": "added-mass", "support": "support-stiffness"}[case]
    assert top.name == want and top.significant, [(e.name, e.chi2, e.error) for e in d.entries]
    if case == "bracket":
        model = build_model(str(base))
        dist = np.linalg.norm(model.node_xyz[model.node_index(int(top.location))]
                              - model.node_xyz[model.node_index(1305)])
        assert dist <= 0.3
    else:
        assert top.values["kt"] == pytest.approx(5e5, rel=0.1)    # truth 5e5 N/m
    assert _applied_error(d, base, manifest, tmp_path) <= 0.2 * d.baseline_error


def _cantilever_text(length, n, nu, coupled):
    import _lab
    ro = 0.5 * _lab.TUBES[1][0] * _lab.INCH
    ri = ro - _lab.TUBES[1][1] * _lab.INCH
    lines = ["SOL 103", "CEND", "SPC = 1", "METHOD = 1", "BEGIN BULK",
             f"MAT1,1,{_lab.E_STEEL!r},,{nu!r},{_lab.RHO_STEEL!r}", "PBEAML,1,1,,TUBE",
             f",{ro!r},{ri!r}", "EIGRL,1,,,6"] + (["PARAM,COUPMASS,1"] if coupled else [])
    lines += [f"GRID,{i + 1},,{length * i / n!r},0.,0." for i in range(n + 1)]
    lines += [f"CBEAM,{i + 1},1,{i + 1},{i + 2},0.,1.,0." for i in range(n)]
    return "\n".join(lines + ["SPC1,1,123456,1", "ENDDATA"]) + "\n", ro, ri


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("ccx") is None, reason="CalculiX (ccx) is not installed")
def test_calculix_tube_cantilever(tmp_path):
    """Why ccx's frames are stiffer than bajadyn's (issue 11, the "support" case): one
    cantilever of the buggy frame's main tube (1 in x 0.095 in, 0.4 m).

    * bajadyn, 32 CBEAMs with coupled mass (converged), is the Timoshenko beam with
      Cowper's shear factor: 0.3-0.6 % below the Euler-Bernoulli closed form
      1.8751^2 / (2 pi) sqrt(E I / (rho A L^4)) (measured 0.46 %; first-order
      Timoshenko with shear and rotary inertia: 0.44 %);
    * ccx B32R PIPE, 2 per CBEAM of a 6-CBEAM model, steel's nu = 0.29: first bending
      +0.73 %, second +1.29 % (and +0.45 / +1.01 % at 4 per CBEAM: it converges from
      above, slowly);
    * the same ccx deck with nu = 0 and the same G (`_ccxlab.without_lateral_poisson`):
      +0.09 % / +0.64 %, and no longer mesh dependent: the excess is mostly the
      expanded bricks' constrained lateral contraction; the rest of the second mode's
      is shear (ccx's expanded tube is stiffer in shear than Cowper's factor).
    Tolerances: the measured numbers +- 0.15 % (ccx's mesh and the closed form's
    own approximations)."""
    import math

    import _ccxlab
    text, ro, ri = _cantilever_text(0.4, 32, 0.29, True)
    (tmp_path / "fine.dat").write_text(text)
    fine = np.asarray(solve_modes(build_model(str(tmp_path / "fine.dat")), n_modes=6).freq_hz)
    import _lab
    area, inertia = math.pi * (ro ** 2 - ri ** 2), math.pi / 4 * (ro ** 4 - ri ** 4)
    f_eb = 1.875104069 ** 2 / (2 * math.pi) * math.sqrt(
        _lab.E_STEEL * inertia / (_lab.RHO_STEEL * area * 0.4 ** 4))
    assert 0.003 <= 1 - fine[0] / f_eb <= 0.006, (fine[0], f_eb)
    text, *_ = _cantilever_text(0.4, 6, 0.29, False)
    (tmp_path / "coarse.dat").write_text(text)
    coarse = build_model(str(tmp_path / "coarse.dat"))
    bend = [0, 2]                                # first and second bending (pairs)
    with_nu = _ccxlab.ccx_frequencies(coarse, 6, str(tmp_path / "nu"))[bend] / fine[bend] - 1
    no_nu = _ccxlab.ccx_frequencies(coarse, 6, str(tmp_path / "nonu"), poisson=False)[bend] \
        / fine[bend] - 1
    np.testing.assert_allclose(with_nu, [0.0073, 0.0129], atol=0.0015)
    np.testing.assert_allclose(no_nu, [0.0009, 0.0064], atol=0.0015)
