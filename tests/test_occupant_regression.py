"""The occupant kernels give the numbers they gave before the compile-time
restructuring of issue 16 (struct references instead of wide named tuples,
bajadyn/occupant/refs.py): a short coupled run of the README's demo and the
ATB Example 1 sled run, fingerprinted per result array.

The reference numbers below were produced by the code before that change
(main at 59d5263) with

    PYTHONPATH=<checkout of 59d5263> python tests/test_occupant_regression.py

which prints the REFERENCE dict.  The change only passes the same arrays to
the same arithmetic (no fastmath, no reordering), so the numbers agree to
round-off (in practice bit for bit); 1e-12 relative is the tolerance the
task set, far below any physical effect and far above a changed formula.

Fingerprint of an array x (flattened): its 2-norm and the weighted sum
sum_i x_i cos(i) (signs and positions matter) and its size; the weighted sum
is compared to 1e-12 of the norm times sqrt(size) (it may cancel to near
zero; |sum_i e_i cos(i)| <= |e| sqrt(size) for an error e).
"""
import math
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DECK = REPO / "decks" / "baja-car" / "coupled.dat"
AIN = REPO / "decks" / "baja-car" / "driver.ain"
SLED = REPO.parent / "shared" / "peers" / "atb" / "sled.ain"
RTOL = 1e-12
# The coupled run also went through the compiled exchange and time loop of issue 16
# (session 6: the mount fit, the occupant's load and work sums in compiled code, other
# summation orders): its numbers moved by round-off, 1.3e-11 to 5e-11 relative after
# the 330 cycles (plane contact forces, accelerations); issue 16's bound for that change
# is 1e-9.  The occupant-only ATB runs did not change: they keep 1e-12.  The coupled
# numbers were stored again in session 10 (by the code then on main, printed with this
# file's __main__), after the car's rigid-body constraints became an exact projection
# instead of 40 unconverged Gauss-Seidel sweeps: a change of the physics, which moved
# them by up to 3e-6 relative.
RTOL_COUPLED = 1e-9

COUPLED_END = 1e-3        # s: ~330 coupled cycles (seat planes and segment contacts loaded)
ATB_END = 0.03            # s of the ATB Example 1 sled pulse (euler, dt 5e-5 s)
RK4_END = 0.005           # s with method="rk4" (step_rk4)

COUPLED_DATASETS = [
    "occupant/position", "occupant/orientation", "occupant/velocity",
    "occupant/acceleration", "occupant/angular_velocity", "occupant/angular_acceleration",
    "occupant/joint/angle", "occupant/joint/torque", "occupant/contact/plane/force",
    "occupant/contact/segment/force", "occupant/belt/tension", "occupant/belt/point_force",
]
STATE_FIELDS = ["qpos", "qvel", "qacc", "body_acc", "body_alpha", "joint_torque", "pc_force",
                "sc_force", "sec_T", "bp_force", "bp_local"]


def fingerprint(x):
    x = np.asarray(x, dtype=float).ravel()
    return [float(np.linalg.norm(x)), float(np.sum(x * np.cos(np.arange(x.size)))), x.size]


def coupled_fingerprints(tmp):
    from bajadyn.coupled.run import run_coupled

    out = run_coupled(DECK, AIN, out_path=Path(tmp) / "coupled.h5", end_time=COUPLED_END,
                      output_dt=COUPLED_END, overwrite=True)
    with h5py.File(out, "r") as f:
        return {name: fingerprint(f[name][-1]) for name in COUPLED_DATASETS}


def atb_fingerprints(end_time, method):
    from bajadyn.ain import read_ain
    from bajadyn.occupant.model import build_occupant_model
    from bajadyn.occupant.run import simulate

    om = build_occupant_model(read_ain(SLED))
    last = {}
    simulate(om, end_time=end_time, dt=5e-5, dt_output=end_time, method=method,
             on_frame=lambda t, st: last.update(st=st.copy()))
    return {name: fingerprint(getattr(last["st"], name)) for name in STATE_FIELDS}


def _compare(got, want, rtol=RTOL):
    bad = []
    for name, (norm, wsum, size) in want.items():
        g_norm, g_wsum, g_size = got[name]
        if g_size != size or abs(g_norm - norm) > rtol * norm or \
                abs(g_wsum - wsum) > rtol * norm * math.sqrt(size):
            bad.append(f"{name}: norm {g_norm!r} vs {norm!r}, wsum {g_wsum!r} vs {wsum!r}")
    assert not bad, "\n".join(bad)


# printed by this file's __main__ on main at 59d5263 (see the module docstring)
REFERENCE = {'atb_euler': {'body_acc': [197.62392538685376, -84.01005108701064, 51],
               'body_alpha': [999.0957626536931, -339.71705453195545, 51],
               'bp_force': [272.3925488906707, -84.78324564433552, 81],
               'bp_local': [1.4319311373651167, 0.380209860852258, 81],
               'joint_torque': [9.641479274640107, -4.123999422624926, 42],
               'pc_force': [1503.1902895193914, -253.4777182905864, 33],
               'qacc': [1388.9476048727136, 722.7130151080598, 40],
               'qpos': [3.3861258529421727, -0.8987092587473506, 51],
               'qvel': [16.322035878705517, 16.337823776467953, 40],
               'sc_force': [0.0, 0.0, 18],
               'sec_T': [298.812551141826, -129.26445440287705, 27]},
 'atb_rk4': {'body_acc': [33.591021564533136, -2.8539690502499324, 51],
             'body_alpha': [163.73831418985966, -140.6326318987738, 51],
             'bp_force': [2.0952363923733192e-11, 1.66027841412835e-11, 81],
             'bp_local': [1.4302258489844337, 0.38245231562232274, 81],
             'joint_torque': [0.49481102794497434, -0.40359575378440515, 42],
             'pc_force': [693.1137575855817, -35.13759912731087, 33],
             'qacc': [299.0674017075723, 347.4999469897242, 40],
             'qpos': [3.385510797255647, -0.7943878772604989, 51],
             'qvel': [0.833768463216186, 1.072417705517557, 40],
             'sc_force': [0.0, 0.0, 18],
             'sec_T': [1.481555861236012e-11, -1.4667291859180624e-11, 27]},
 'coupled': {'occupant/acceleration': [32.822895902563914, -2.04004600880734, 45],
             'occupant/angular_acceleration': [41.951780310220165, 9.085502968600926, 45],
             'occupant/angular_velocity': [0.067486091412133, 0.019738269204046456, 45],
             'occupant/belt/point_force': [1.3193370914290567e-06, -1.2471997299267882e-06, 66],
             'occupant/belt/tension': [7.926203596177925e-07, 1.0627364900520491e-06, 22],
             'occupant/contact/plane/force': [93.35237219535323, -90.68433966505695, 36],
             'occupant/contact/segment/force': [11.514101631180692, 6.153107290565996, 6],
             'occupant/joint/angle': [5.68791703891731, 3.3623308681649164, 42],
             'occupant/joint/torque': [0.05132225240212489, 0.012732508683345247, 42],
             'occupant/orientation': [3.872983346207417, 2.0109624600260663, 60],
             'occupant/position': [2.7392424320570767, -0.2436049974071593, 45],
             'occupant/velocity': [0.031165347785252467, -0.005690370534427438, 45]}}


def test_short_coupled_demo_run_matches_the_pre_change_numbers(tmp_path):
    _compare(coupled_fingerprints(tmp_path), REFERENCE["coupled"], RTOL_COUPLED)


@pytest.mark.peer("atb/sled.ain")
def test_atb_example_run_matches_the_pre_change_numbers():
    _compare(atb_fingerprints(ATB_END, "euler"), REFERENCE["atb_euler"])
    _compare(atb_fingerprints(RK4_END, "rk4"), REFERENCE["atb_rk4"])


if __name__ == "__main__":
    import pprint
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        ref = {"coupled": coupled_fingerprints(tmp),
               "atb_euler": atb_fingerprints(ATB_END, "euler"),
               "atb_rk4": atb_fingerprints(RK4_END, "rk4")}
    sys.stdout.write("REFERENCE = " + pprint.pformat(ref, width=100) + "\n")
