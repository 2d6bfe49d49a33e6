"""diagnose: the fit's pairing of identified modes (`evaluate.likelihood_pairing`).

Hand-made costs whose answers follow from the rule's definition, cost =
r_f^2 + info (1 - MAC_w) per pair and (f / sigma)^2 per unpaired mode.  The
CalculiX support case (test_diagnose_hidden, slow) is where the rule was
needed: with compare's gate and weak frequency term inside the fit, a mode
seen in two channels jumped between partners 1 % and 40 % away.
"""
import numpy as np
import pytest

from bajadyn.diagnose.evaluate import (UNPAIRED_ERROR, amplitude_information,
                                       frequency_residuals, likelihood_pairing)
from bajadyn.diagnose.target import make_target


def _cost(target, f_model, sim, info, pairing):
    r = frequency_residuals(target, f_model)
    pairs = sum(r[i, j] ** 2 + info[i] * (1 - sim[i, j])
                for i, j in zip(pairing.test_index, pairing.model_index))
    alone = sum((UNPAIRED_ERROR * target.f_test[i] / target.sigma_f[i]) ** 2
                for i in pairing.unpaired_test)
    return pairs + alone


def test_weak_amplitudes_do_not_buy_a_far_partner():
    # a mode seen in two channels: MAC 0.71 with a model mode 41 % away, 0.55 with one
    # 1 % away; compare's rule (gate 0.6, 1 - MAC + 0.5 |ln ratio|) takes the far one
    target = make_target(np.array([50.0, 94.2]))
    f_model = np.array([50.1, 93.3, 133.0])
    sim = np.array([[0.99, 0.10, 0.10], [0.10, 0.55, 0.71]])
    info = np.array([100.0, 50.0])
    p = likelihood_pairing(target, f_model, sim, info)
    assert p.test_index.tolist() == [0, 1] and p.model_index.tolist() == [0, 1]
    assert p.unpaired_model.tolist() == [2]
    np.testing.assert_allclose(p.similarity, [0.99, 0.55])


def test_strong_amplitudes_still_decide_between_close_partners():
    # a well-seen mode (info 400): the partner 0.6 sigma farther but with MAC 0.99
    # beats the nearer one with MAC 0.5 (cost 0.7 + 4 against 0.2 + 200)
    target = make_target(np.array([94.2]))
    f_model = np.array([94.0, 94.6])
    p = likelihood_pairing(target, f_model, np.array([[0.5, 0.99]]), np.array([400.0]))
    assert p.model_index.tolist() == [1]


def test_the_pairing_minimises_its_cost_and_is_continuous_in_the_mac():
    rng = np.random.default_rng(3)
    f_test = np.sort(rng.uniform(10.0, 100.0, 6))
    target = make_target(f_test)
    f_model = np.sort(f_test * rng.uniform(0.97, 1.03, 6))
    sim = rng.uniform(0.3, 1.0, (6, 6))
    info = rng.uniform(5.0, 200.0, 6)
    best = _cost(target, f_model, sim, info, likelihood_pairing(target, f_model, sim, info))
    from itertools import permutations
    brute = min(sum(frequency_residuals(target, f_model)[i, j] ** 2 + info[i] * (1 - sim[i, j])
                    for i, j in enumerate(perm)) for perm in permutations(range(6)))
    assert best == pytest.approx(brute, rel=1e-12)
    # the minimum cost moves by at most the change of one MAC times its information
    costs = []
    for s in np.linspace(0.3, 1.0, 141):
        sim2 = sim.copy()
        sim2[2, :] = s
        costs.append(_cost(target, f_model, sim2, info,
                           likelihood_pairing(target, f_model, sim2, info)))
    assert np.max(np.abs(np.diff(costs))) <= info[2] * 0.7 / 140 * (1 + 1e-9)


def test_no_partner_inside_the_ratio_window_leaves_the_mode_unpaired():
    target = make_target(np.array([10.0, 50.0]))
    f_model = np.array([10.05, 120.0])
    p = likelihood_pairing(target, f_model, np.ones((2, 2)), np.array([10.0, 10.0]))
    assert p.test_index.tolist() == [0] and p.unpaired_test.tolist() == [1]


def test_amplitude_information_is_the_whitened_norm():
    amp = np.array([[1.0, np.nan], [2.0, 3.0]])
    w = np.array([[2.0, 0.0], [0.5, 1.0]])
    np.testing.assert_allclose(amplitude_information(amp, w), [4.0 + 1.0, 9.0])
