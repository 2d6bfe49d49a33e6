"""Settling, instrument channels, the whole-system energy balance and occupant
sub-cycling of coupled runs (issue 14 items 3-5; bajadyn.coupled.run,
bajadyn.coupled.instruments).

The CI case ("small seated case") is the reference car's occupant
(decks/baja-car/driver_fe.ain, 15 segments, 113.4 kg) on a seat written
here: the 911 GRIDs of seated.dat's seat/firewall CONTACT at their car.dat
positions, each a 4 g point mass on three 5 kN/m springs to ground (the
seat's compliance without its shells' 3.5 us step), in seated.dat's
CONTACT (penalty 20 kN/m, zeta 0.2, mu 0.12, PENV 50 mm), the floor plane
on the clamped mount GRIDs of PARAM,ATBVEH 9100.  The full car
(seated.dat, 1,783 GRIDs at a 3.55 us step) is the slow test."""
import os
from pathlib import Path

import numpy as np
import pytest

from bajadyn.coupled.instruments import decimate

ROOT = Path(__file__).resolve().parent.parent
DECKS = ROOT / "decks" / "baja-car"
SEATED, AIN = DECKS / "seated.dat", DECKS / "driver_fe.ain"
G0 = 9.80665


# ------------------------------------------------------------- decimation --
def test_instrument_decimation_does_not_alias():
    """A 1 kHz output of a signal sampled every 5 us with components at
    700 Hz, 1.3 kHz and 3.1 kHz (all above the 500 Hz Nyquist limit, folding
    to 300 Hz, 300 Hz and 100 Hz) plus a 60 Hz component: the decimated
    channel is the 60 Hz component alone within 0.5 % of the folded
    amplitude (plain 1 kHz sampling would carry all of them at full size),
    the 60 Hz component passes within 0.5 %."""
    h = 5e-6
    t = np.arange(0.0, 0.2 + h / 2, h)
    low = 2.0 * np.sin(2 * np.pi * 60 * t)
    high = sum(10.0 * np.sin(2 * np.pi * f * t + p) for f, p in ((700, 0.3), (1300, 1.1),
                                                                  (3100, 2.0)))
    t_out = np.arange(0.0, 0.2 + 1e-12, 1e-3)
    y = decimate(t, low + high, t_out)
    ref = 2.0 * np.sin(2 * np.pi * 60 * t_out)
    inner = (t_out > 0.02) & (t_out < 0.18)        # away from the record's ends
    assert np.abs(y - ref)[inner].max() < 0.005 * 10.0
    naive = np.interp(t_out, t, low + high)
    assert np.abs(naive - ref)[inner].max() > 5.0   # the aliasing this prevents
    # an interpolated coarse raw record (raw step > output step) passes unchanged
    tc = np.arange(0.0, 0.2 + 1e-12, 2e-3)
    assert np.allclose(decimate(tc, np.sin(tc * 30), t_out), np.interp(t_out, tc, np.sin(tc * 30)))


def test_instrument_decimation_ends_on_the_low_passed_level():
    """A record ending (and starting) at a crest of a large 12 kHz ringing
    (100 units) over a slow 60 Hz part plus a ramp: the 10 kHz channel's first
    and last samples are the slow part within 2 % of the ringing amplitude
    (measured 1.1 and 1.3 %: the line fitted through the end's 0.86 ms, about
    ten ringing periods, keeps a residue of order 1 / (2 pi 10) of it).
    Reflecting the record about its end sample (scipy's odd padding, what
    decimation did) ends it on the ringing crest (measured: the thesis sled's
    frame node channels ended on 30-290 g spikes)."""
    from scipy.signal import butter, sosfiltfilt
    h = 3e-6
    t = np.arange(0.0, 0.05 + h / 2, h)
    slow = 2.0 * np.sin(2 * np.pi * 60 * t) + 40.0 * t
    ring = 100.0 * np.cos(2 * np.pi * 12000.0 * t)          # crest at t = 0 and at t = 0.05
    t_out = np.arange(0.0, 0.05 + 1e-12, 1e-4)
    y = decimate(t, slow + ring, t_out)
    ref = np.interp(t_out, t, slow)
    assert abs(y[-1] - ref[-1]) < 2.0 and abs(y[0] - ref[0]) < 2.0, (y[[0, -1]], ref[[0, -1]])
    assert np.abs(y - ref).max() < 2.0
    sos = butter(4, 0.35 / 1e-4 * 2.0 * h, output="sos")
    old = sosfiltfilt(sos, slow + ring, padtype="odd", padlen=3 * int(np.ceil(1e-4 / (0.35 * h))))
    assert abs(old[-1] - slow[-1]) > 50.0             # the end spike this prevents


# ------------------------------------------------------- small seated case --
def _belt_cards(m):
    """seated.dat's harness verbatim (PBELT, its TABLED1, the 250 CBELTs),
    its GRIDs, the frame anchor GRIDs (clamped) and CONTACT 2 (belts against
    LT, CT, UT, RUL, LUL; penalty 20 kN/m, zeta 0.2, mu 0.12)."""
    text = SEATED.read_text().splitlines()
    out, keep = [], False
    for line in text:
        if line.startswith(("PBELT", "CBELT")):
            out.append(line)
            keep = False
        elif line.startswith("TABLED1       31"):
            out.append(line)
            keep = True
        elif keep and line.startswith("+"):
            out.append(line)
        else:
            keep = False
    nodes = sorted({int(m.node_id[i]) for i in np.asarray(m.belt_conn).ravel()})
    for g in nodes:
        x, y, z = m.node_xyz[m.node_index(g)]
        out.append(f"GRID,{g},,{x:.6f},{y:.6f},{z:.6f}")
    anchors = [g for g in nodes if g < 40000]
    belt_nodes = [g for g in nodes if g >= 40000]
    out += [f"SPC1,1,123456,{g}" for g in anchors] + [f"SPC1,1,456,{g}" for g in belt_nodes]
    out += ["SET1,9202," + ",".join(str(g) for g in belt_nodes),
            "ATBSURF,9212,LT,CT,UT,RUL,LUL", "CONTACT,2,GRID,SURF,9202,9212,0.12,0.12,1.",
            "+,V4,TOP", "+,,,DISTANCE,0.05", "+,0.0001", "CONTLAW,2,PENALTY,20000.,0.2",
            "SET1,9002,43084,42001", "PARAM,LOADCELL,9002"]
    return out, set(anchors)


def small_seat_deck(path, *, pulse=None, settle="PARAM,SETTLE,1.E-3,0.3,10.", end=0.03,
                    extra=(), belts=False, mu=0.12):
    """The small seated case (module doc).  ``pulse`` (N per pan node, s):
    a half-sine upward (-z) force on the pan's nodes after settling;
    ``belts``: with seated.dat's harness (`_belt_cards`)."""
    from bajadyn.model.build import build_model
    m = build_model(SEATED)
    belt_lines, anchors = _belt_cards(m) if belts else ([], set())
    c = list(m.contact_id).index(1)
    seat = m.contact_slave_node[m.contact_slave_ptr[c]:m.contact_slave_ptr[c + 1]]
    mount = np.asarray(m.sets[9100], np.int64)
    lines = ["CEND", f"ENDTIME = {end}", "SPC = 1", "LOAD = 90"]
    if pulse:
        lines.append("TLOAD = 1")
    lines += ["BEGIN BULK", "PARAM,UNITS,SI", "PARAM,STEPFCT,0.9",
              "GRAV,90,,9.80665,0.,0.,1."]
    seat_ids = [int(m.node_id[i]) for i in seat]
    for i in seat:
        x, y, z = m.node_xyz[i]
        lines.append(f"GRID,{int(m.node_id[i])},,{x:.6f},{y:.6f},{z:.6f}")
    for k, gid in enumerate(seat_ids):
        lines.append(f"CONM2,{500000 + k},{gid},,0.004")
        for d in (1, 2, 3):
            lines.append(f"CELAS2,{600000 + 3 * k + d},5000.,{gid},{d}")
    for gid in mount:
        if int(gid) in anchors:
            continue
        x, y, z = m.node_xyz[m.node_index(int(gid))]
        lines.append(f"GRID,{int(gid)},,{x:.6f},{y:.6f},{z:.6f}")
    lines += [f"SPC1,1,123456,{int(g)}" for g in mount if int(g) not in anchors]
    lines += belt_lines
    lines += [f"SPC1,1,456,{g}" for g in seat_ids]
    lines.append("SET1,9100," + ",".join(str(int(g)) for g in mount))
    lines.append("SET1,9201," + ",".join(str(g) for g in seat_ids))
    lines += ["PARAM,ATBVEH,9100", "ATBSURF,9211,LT,CT,UT,N,H,RUL,LUL",
              f"CONTACT,1,GRID,SURF,9201,9211,{mu},{mu},1.", "+,V4,TOP",
              "+,,,DISTANCE,0.05", "+,0.0001", "CONTLAW,1,PENALTY,20000.,0.2"]
    if pulse:
        amp, dur = pulse
        pan = [g for g, i in zip(seat_ids, seat) if m.node_xyz[i, 2] > -0.05]
        lines += [f"FORCE,2,{g},0,{amp},0.,0.,-1." for g in pan]
        pts = [(tt, np.sin(np.pi * tt / dur)) for tt in np.linspace(0.0, dur, 21)]
        lines += ["TLOAD1,1,2,,0,32", "TABLED1,32,,,1",
                  "+," + ",".join(f"{a:.6g},{b:.6g}" for a, b in pts) + f",{dur + 1.0},0.,ENDT"]
    if settle:
        lines.append(settle)
    lines += list(extra) + ["ENDDATA"]
    Path(path).write_text("\n".join(lines) + "\n")
    return path


def _cr(deck, subcycle=1, end=None):
    from bajadyn.ain import read_ain
    from bajadyn.coupled.instruments import Instruments
    from bajadyn.coupled.run import CoupledRun
    from bajadyn.explicit.command import controls_from_model
    from bajadyn.model.build import build_model
    from bajadyn.occupant.model import build_occupant_model
    model = build_model(deck)
    om = build_occupant_model(read_ain(AIN))
    ctl = controls_from_model(model, end)
    cr = CoupledRun(model, om, ctl, subcycle=subcycle)
    cr.instruments = Instruments(om, cr.ka, model, cr.sa, len(model.contact_id))
    return cr


@pytest.fixture(scope="module")
def settled_small(tmp_path_factory):
    deck = small_seat_deck(tmp_path_factory.mktemp("seat") / "seat.dat")
    cr = _cr(deck, end=0.03)
    rep = cr.settle(1e-3, max_time=0.15, damping=10.0, window=0.05)
    return cr, rep


def test_small_seated_case_support_accounts_for_the_weight(settled_small):
    """The settling stages and their report on the small seated case (damped
    0.15 s at 10 1/s, damping released over 20 ms, 50 ms undamped window):
    the mean support (FE seat contacts + floor plane) is the weight less the
    occupant's momentum change over the window / its length to 2e-3 of the
    weight (nothing else holds the occupant, no drag is left on), the FE
    seat carries most of it, no node deeper than DISTANCE (50 mm) and none
    released, and no accelerometer spike above 3x its CFC 180 peak.  The
    joints were locked while settling (all 14, torques reported) and the
    event starts with the occupant's own joints again (none locked, B.3)
    and its seat contacts on."""
    from bajadyn.occupant.tree import kernel_arrays
    cr, rep = settled_small
    assert rep["joints_locked"] and set(rep["lock_torque"]) == {
        nm.strip() for nm in cr.om.joint_name} and len(rep["lock_torque"]) == 14
    assert np.array_equal(cr.ka.joint_lockable, kernel_arrays(cr.om).joint_lockable)
    assert np.array_equal(cr.ka.joint_lock_torque, kernel_arrays(cr.om).joint_lock_torque)
    assert not cr.ost.joint_lock.any()
    # the event starts on the seat: the contacts' TSTART (0.1 ms) does not take the
    # settled occupant's support away again when the event's clock restarts at 0
    # (measured before: 0.139 W at t = 0, then a 1.116 W overshoot)
    for _ in range(3):
        cr.cycle(1e-5)
    assert cr.settle_report()["support_ratio"] == pytest.approx(rep["support_ratio"], abs=0.01)
    assert rep["weight"] == pytest.approx(113.4 * G0, rel=2e-3)
    assert abs(rep["support_momentum_residual"]) < 2e-3, rep
    assert rep["window_s"] == pytest.approx(0.05, rel=1e-3)
    # the window's kinetic energy split: the occupant's share of the total
    assert 0.0 < rep["window_occupant_kinetic_energy_max"] <= rep["window_kinetic_energy_max"]
    assert rep["contact_force_along_gravity"] > 0.5 * rep["weight"]     # the FE seat carries it
    assert rep["max_penetration_settling"] < 0.05 and rep["released_nodes"] == 0
    spikes = rep["acceleration_spikes"]
    assert set(spikes) == {"head", "chest", "pelvis"}
    for label, sp in spikes.items():
        assert sp["ratio"] < 3.0, (label, sp)


@pytest.mark.slow
def test_small_seated_case_settles_on_its_weight(tmp_path):
    """Issue 14: the settled seat reaction is the weight within 1 %.  The
    occupant settles with its joints locked (`CoupledRun.settle` default:
    driver_fe.ain's joints are free between their stops, so unlocked the
    seated body is a mechanism: after 1.2 s at DAMP 20 it still had 0.62 J),
    damped at 20 1/s until the kinetic energy stays below 1 mJ for the 50 ms
    window, then measured undamped: measured 0.9925 W, window kinetic energy
    at most 0.53 mJ (converged), 0.49 s in all, ~30 s of wall."""
    deck = small_seat_deck(tmp_path / "seat.dat")
    cr = _cr(deck, end=0.03)
    rep = cr.settle(1e-3, max_time=1.2, damping=20.0, window=0.05)
    assert rep["joints_locked"]
    assert rep["support_ratio_mean"] == pytest.approx(1.0, abs=0.01), rep
    assert rep["converged"] and rep["window_kinetic_energy_max"] < 1e-3, rep
    assert rep["max_penetration_settling"] < 0.05 and rep["released_nodes"] == 0


def test_system_energy_balance_of_the_settled_case(settled_small, tmp_path):
    """After settling, the seat pan is pushed up by a 20 ms half-sine (4 N
    per pan node): structure + occupant (kinetic, gravity, joints, its own
    contacts) + FE contacts + mount close within 1 % of the largest energy
    term over 60 ms, while the event moves several joules."""
    deck = small_seat_deck(tmp_path / "seat.dat", pulse=(4.0, 0.02), end=0.06)
    cr = _cr(deck, end=0.06)
    cr.settle(1e-3, max_time=0.1, damping=10.0, window=0.02)
    rows = []
    cr.run(output=lambda c, e: rows.append(c.system_energy(e)))
    err = np.array([r["error"] for r in rows])
    scale = rows[-1]["scale"]
    print(f"system energy: largest |error| {np.abs(err).max():.3e} of {scale:.4g} J; "
          f"contact {rows[-1]['contact']:.4g} J, occupant internal "
          f"{rows[-1]['occupant_internal']:.4g} J")
    assert scale > 1.0, scale
    assert np.abs(err).max() < 0.01, (np.abs(err).max(), scale)


# ------------------------------------------------------------- sub-cycling --
def _lockstep_cycle(cr, dt, on_velocity=None):
    """Today's (session 3) lockstep cycle, kept here as the reference: the
    vehicle and the segments at t^n, the FE contacts, one occupant step with
    dt, the mount forces, the FE step."""
    from bajadyn.explicit.solver import step
    from bajadyn.occupant import dynamics
    from bajadyn.occupant.state import check_state
    c, q, o = cr._vehicle_kinematics()
    s, ka, b, n = cr.ost, cr.ka, cr.nv, cr.om.n_seg
    fe, fst = cr.fe, cr.fst
    a = s.arrays()
    dynamics.kinematics(ka, a.qpos, a.qvel, a.body_pos, a.body_rot, a.body_vel, a.body_omega,
                        a.seg_qrel)
    s.f_ext[:n] = 0.0
    s.m_ext[:n] = 0.0
    fe.evaluate(fst.t, dt, fst.x, fst.v, s.body_pos, s.body_rot, s.body_vel, s.body_omega)
    fe.account_work(fst.dt_prev, fst.v, s.body_vel[:n], s.body_omega[:n])
    s.f_ext[:n] = fe.f_seg
    s.m_ext[:n] = fe.m_seg
    dynamics.step_euler(ka, s.arrays(), float(dt), False)
    check_state(ka, s, cr.om.seg_name, max_accel=1e5)
    cr.f_extra[:] = 0.0
    cr.force = s.f_total[b].copy()
    cr.moment_c = s.m_total[b] + np.cross(o - c, cr.force)
    cr.f_nodes = cr.mount.distribute(cr.force, cr.moment_c, q)
    cr.f_extra[cr.mount.idx] = cr.f_nodes
    fe.add_nodal(cr.f_extra)
    step(cr.sa_step, fst, dt, f_extra=cr.f_extra, on_velocity=on_velocity,
         damping=cr.ctl.damping)


def test_subcycle_ratio_1_is_bit_identical_to_lockstep(tmp_path):
    """200 cycles of the small seated case dropping onto the seat (no
    settling): the block scheme at ratio 1 and the lockstep reference give
    the same FE and occupant states bit for bit."""
    deck = small_seat_deck(tmp_path / "seat.dat", settle=None, end=0.01)
    a, b = _cr(deck, 1, 0.01), _cr(deck, 1, 0.01)
    a.ost.qvel[:] = b.ost.qvel[:] = 0.0
    for k in range(200):
        a.cycle(5e-5)
        _lockstep_cycle(b, 5e-5)
    assert b.fe.n_touch > 0
    for name in ("x", "v", "w"):
        assert np.array_equal(getattr(a.fst, name), getattr(b.fst, name)), name
    assert np.array_equal(a.ost.qpos, b.ost.qpos) and np.array_equal(a.ost.qvel, b.ost.qvel)


def _belt_event(deck, ratio, speed=4.0, end=0.15):
    """``end`` s from the placed (unsettled) posture with the whole occupant
    thrown forward at ``speed`` m/s into the harness: peak load-cell forces
    (N, CFC 60, as a sled lab filters its belt load cells) and peak chest
    acceleration (g, CFC 180) from the instrument channels."""
    from bajadyn.compare.signals import cfc_filter
    cr = _cr(deck, ratio, end)
    n = cr.om.n_seg
    s = cr.ost
    cr._set_occupant(s.body_rot[:n].copy(), s.body_pos[:n].copy(), np.zeros((n, 3)),
                     np.tile([speed, 0.0, 0.0], (n, 1)))
    summary = cr.run()
    ch = cr.instruments.channels(1e-4)
    t, a = ch["acceleration"]
    k = [lab for lab, _, _ in cr.instruments.accel].index("chest")
    chest = np.linalg.norm(cfc_filter(a[:, k], 1e-4, 180), axis=1).max() / G0
    belt = cfc_filter(ch["belt_force"][1], 1e-4, 60).max(axis=0)
    return np.r_[belt, chest], summary


@pytest.mark.slow
def test_subcycle_ratio_4_matches_ratio_1(tmp_path):
    """Small seated case with seated.dat's FE harness (belt step ~14 us),
    the occupant thrown into it at 4 m/s, 150 ms (the belts load to ~1.8 and
    ~1.6 kN at 0.1 s): occupant every FE cycle vs every 4th (poses
    extrapolated between).  Issue 14: the peak load-cell forces and the peak
    chest acceleration within 1 % of ratio 1 -- or within what lockstep
    itself does when the throw speed changes by 1e-4 (4 m/s +- 0.4 mm/s),
    where that is larger: this case is that sensitive (session 8, measured:
    the lap cell +2.5 % and +1.5 %, the chest +1.1 %, the shoulder cell
    +0.8 %), so a 1 % difference alone would not say the sub-cycling is
    wrong.  Measured at ratio 4: shoulder -0.62 %, lap +0.10 %, chest +0.14 %
    (ending the run at 0.12 s instead, which moves the blocks: -0.16 %,
    +1.45 %, +0.91 %).  The earlier 40 ms version of this test compared
    25-50 N on belts not yet loaded (the harness 1 mm off the body engages
    at ~60 ms): its +35 % was a rising edge, not a sub-cycling error.
    About 2 min: slow."""
    deck = small_seat_deck(tmp_path / "belt.dat", settle=None, end=0.15, belts=True)
    p1, s1 = _belt_event(deck, 1)
    p4, s4 = _belt_event(deck, 4)
    spread = np.max([np.abs(_belt_event(deck, 1, v)[0] / p1 - 1.0) for v in (4.0004, 3.9996)],
                    axis=0)
    print(f"ratio 1 {p1}, ratio 4 {p4} (belts N CFC 60, chest g CFC 180); "
          f"ratio 4 - 1: {100 * (p4 / p1 - 1)} %, lockstep spread {100 * spread} %; "
          f"{s1['wall_per_cycle'] * 1e3:.3f} vs {s4['wall_per_cycle'] * 1e3:.3f} ms/cycle")
    assert p1[:2].min() > 1000.0 and p1[2] > 5.0, p1      # the harness is loaded
    assert np.all(np.abs(p4 / p1 - 1.0) <= np.maximum(0.01, spread)), (p1, p4, spread)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="not converged (sessions 8-9, joints locked, DAMP 40 for "
                   "0.5 s, 50 ms window, ~4 min): support 0.9972 W (within 1 %) and no node "
                   "deeper than 5.3 mm, but the window's kinetic energy reaches 17.7 mJ "
                   "against the 1 mJ threshold: the occupant (13.9 mJ) still creeps, the "
                   "approach over-damped at DAMP 40, and the harness has not come to rest, "
                   "its nodes falling at g / DAMP. At DAMP 20 / TMAX 1.2 (with the sub-cycled "
                   "vehicle velocity low-passed: a 45 Hz frame mode grew without it) the "
                   "occupant settles (0.71 mJ, 0.9995 W) and the harness's moving strands are left "
                   "(2.65 mJ; session 11: 2.0 mJ of it the shoulder strands sliding down the upper "
                   "arms without tension): docs/coupled.md, sessions 9 and 11")
def test_seated_car_settles_on_its_weight(tmp_path):
    """The reference car (seated.dat + driver_fe.ain) settled with the deck's
    PARAM,SETTLE: converged (kinetic energy below KE through the window),
    support = weight within 1 %, no node deeper than DISTANCE, no
    accelerometer spike above 3x its CFC 180 peak."""
    from bajadyn.ain import read_ain
    from bajadyn.coupled.run import CoupledRun, _settle_options
    from bajadyn.explicit.command import controls_from_model
    from bajadyn.model.build import build_model
    from bajadyn.occupant.model import build_occupant_model
    from bajadyn.coupled.instruments import Instruments
    model = build_model(SEATED)
    om = build_occupant_model(read_ain(AIN))
    cr = CoupledRun(model, om, controls_from_model(model, 0.001),
                    subcycle=int(model.param("OCCSUB") or 1))
    cr.instruments = Instruments(om, cr.ka, model, cr.sa, len(model.contact_id))
    ke, tmax, damp, window, lock = _settle_options(model, None)
    rep = cr.settle(ke, max_time=tmax, damping=damp, window=window, lock_joints=lock)
    assert rep["converged"], rep
    assert rep["support_ratio_mean"] == pytest.approx(1.0, abs=0.01), rep
    assert rep["max_penetration_settling"] < 0.05 and rep["released_nodes"] == 0
    for label, sp in rep["acceleration_spikes"].items():
        assert sp["ratio"] < 3.0, (label, sp)


def test_run_command_settles_with_locked_joints(tmp_path):
    """`bajadyn run` on the small seated case with a short PARAM,SETTLE
    (LOCK blank = 1): the log says the joints are locked, the summary
    says so, and the results' settling attribute carries the 14 lock
    torques."""
    import json
    import h5py
    from click.testing import CliRunner
    from bajadyn.cli import main
    deck = small_seat_deck(tmp_path / "seat.dat", settle="PARAM,SETTLE,1.E-3,0.04,40.,0.01",
                           end=0.001)
    r = CliRunner().invoke(main, ["run", str(deck), str(AIN), "--out-dir", str(tmp_path)])
    assert r.exit_code == 0, r.output
    assert "joints locked while settling" in r.output, r.output
    with h5py.File(tmp_path / "seat.h5") as f:
        st = json.loads(f.attrs["settling"])
    assert st["joints_locked"] is True and len(st["lock_torque"]) == 14, st


@pytest.mark.parametrize("line, expect", [
    ("PARAM,SETTLE,1.E-3,0.5,40.,0.05", (1e-3, 0.5, 40.0, 0.05, True)),
    ("PARAM,SETTLE,1.E-3,0.5,40.,0.05,0", (1e-3, 0.5, 40.0, 0.05, False)),
    ("PARAM,SETTLE,1.E-3,,,,1", (1e-3, 1.0, 0.0, 0.05, True)),
    ("PARAM,SETTLE,1.E-3,0.5,40.,0.05,2", "field 7 \\(LOCK\\)"),
    ("PARAM,SETTLE,1.E-3,0.5,40.,0.05,YES", "field 7 \\(LOCK\\)"),
])
def test_settle_param_lock_field(tmp_path, line, expect):
    """PARAM,SETTLE's seventh field LOCK: 1 (default) locks the occupant's
    joints while settling, 0 leaves them free; anything else is an input
    error naming the field and the card's line."""
    from bajadyn.coupled.run import _settle_options
    from bajadyn.errors import InputError
    from bajadyn.model.build import build_model
    p = tmp_path / "s.dat"
    p.write_text("\n".join(["CEND", "ENDTIME = 0.01", "BEGIN BULK", "GRID,1,,0.,0.,0.",
                            "CONM2,1,1,,1.", line, "ENDDATA"]) + "\n")
    m = build_model(p)
    if isinstance(expect, tuple):
        assert _settle_options(m, None) == pytest.approx(expect)
    else:
        with pytest.raises(InputError, match=expect) as err:
            _settle_options(m, None)
        assert "s.dat:" in str(err.value)


# ------------------------------------------------------------ instruments --
def _belt_model(tmp_path, loadcell):
    from bajadyn.explicit.prepare import prepare
    from bajadyn.model.build import build_model
    p = tmp_path / "b.dat"
    p.write_text("\n".join([
        "CEND", "ENDTIME = 0.01", "BEGIN BULK", "GRID,1,,0.,0.,0.", "GRID,2,,0.1,0.,0.",
        "CBELT,7,21,1,2", "PBELT,21,31,,0.01", "TABLED1,31,,,0", "+,0.,0.,0.1,200.,ENDT",
        *loadcell, "ENDDATA"]) + "\n")
    m = build_model(p)
    return m, prepare(m)


def _ins(m, sa, names=("LT", "UT", "H")):
    from types import SimpleNamespace
    from bajadyn.coupled.instruments import Instruments
    om = SimpleNamespace(seg_name=names)
    ka = SimpleNamespace(gravity=np.array([0.0, 0.0, G0]))
    return Instruments(om, ka, m, sa, 0)


def test_accelerometers_read_gravity_in_segment_axes(tmp_path):
    """A segment at rest (a = 0) reads R^T (0 - g): -g along its own axis
    that points down; the named load cell is found."""
    m, sa = _belt_model(tmp_path, ["SET1,5,7", "PARAM,LOADCELL,5"])
    ins = _ins(m, sa)
    assert [(lab, k) for lab, k, _ in ins.accel] == [("head", 2), ("chest", 1), ("pelvis", 0)]
    assert list(ins.cell_id) == [7]
    r = np.zeros((3, 3, 3))
    r[:] = np.eye(3)
    r[1] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]          # segment y axis = world z (down)
    ins.record_occupant(0.0, r, np.zeros((3, 3)))
    a = ins.acc[0]
    assert np.allclose(a[0], [0, 0, -G0]) and np.allclose(a[1], [0, -G0, 0])


@pytest.mark.parametrize("cards, expect", [
    (["PARAM,LOADCELL,5"], "SET1 5"),
    (["SET1,5,1", "PARAM,LOADCELL,5"], "CBELT"),
    (["SET1,5,7", "PARAM,LOADCELL,X"], "LOADCELL"),
])
def test_bad_loadcell_is_an_input_error(tmp_path, cards, expect):
    from bajadyn.errors import InputError
    m, sa = _belt_model(tmp_path, cards)
    with pytest.raises(InputError, match=expect) as err:
        _ins(m, sa)
    assert "b.dat:" in str(err.value) or "b.dat" in str(err.value)


# ------------------------------------------------------- node accelerometers --
@pytest.mark.parametrize("cards, expect", [
    (["PARAM,ACCGRID,6"], "SET1 6"),
    (["SET1,6,99", "PARAM,ACCGRID,6"], "GRID"),
    (["SET1,6,1", "PARAM,ACCGRID,Y"], "ACCGRID"),
])
def test_bad_accelgrid_is_an_input_error(tmp_path, cards, expect):
    from bajadyn.errors import InputError
    m, sa = _belt_model(tmp_path, cards)
    with pytest.raises(InputError, match=expect) as err:
        _ins(m, sa)
    assert "b.dat" in str(err.value)


def test_node_accelerometer_is_the_central_difference_without_aliasing(tmp_path):
    """PARAM,ACCGRID: a node whose velocity is v(t) = A sin(w t) + B sin(W t)
    (w = 2 pi 80 Hz, W = 2 pi 12 kHz, above the 10 kHz output rate: sampled
    there it folds to 2 kHz), fed
    cycle by cycle at a 3 us step as the coupled run does (`keep_velocity`
    before the cycle, `record_fe` after it): the written channel is the
    derivative of the 80 Hz part, A w cos(w t), within 0.5 % of its amplitude;
    the 12 kHz part (its raw acceleration 15x larger) is gone; the output
    frames' way, the raw acceleration sampled every 1 ms, is off by far more."""
    m, sa = _belt_model(tmp_path, ["SET1,6,2", "PARAM,ACCGRID,6"])
    ins = _ins(m, sa)
    assert list(ins.node_id) == [2] and list(ins.node_idx) == [1]
    h, A, B = 3e-6, 0.01, 0.001
    w, W = 2 * np.pi * 80.0, 2 * np.pi * 12000.0
    # leapfrog: v^{n+1/2} at t^n + h/2
    v = np.zeros((2, 3))
    n = int(0.05 / h)
    for k in range(n):
        t = k * h
        v[1, 0] = A * np.sin(w * (t - h / 2)) + B * np.sin(W * (t - h / 2)) if k else 0.0
        ins.keep_velocity(v, h if k else 0.0)
        v[1, 0] = A * np.sin(w * (t + h / 2)) + B * np.sin(W * (t + h / 2))
        ins.record_fe(t, np.zeros(1), (), 0.0, v, h)
    ch = ins.channels(1e-4)
    t_out, a = ch["node_acceleration"]
    ref = A * w * np.cos(w * t_out)
    inner = (t_out > 0.005) & (t_out < 0.045)
    assert np.abs(a[inner, 0, 0] - ref[inner]).max() < 0.005 * A * w
    assert B * W > 14 * A * w
    raw_t = np.arange(n) * h
    raw = A * w * np.cos(w * raw_t) + B * W * np.cos(W * raw_t)
    frames = np.arange(0.005, 0.045, 1e-3)
    assert np.abs(np.interp(frames, raw_t, raw) - A * w * np.cos(w * frames)).max() > 10 * A * w


def test_coupled_run_writes_node_accelerometers_and_compare_reads_them(tmp_path):
    """sled.dat + driver.ain for 12 ms with PARAM,ACCGRID on the strap GRID 13
    (its x acceleration enforced: TLOAD1 ACCE, -47.1483 m/s^2 times a half-sine
    table) and the frame GRID 706: the run writes instrument/node_acceleration,
    GRID 13's x channel is the enforced acceleration within 0.5 % of its 4.8 g
    amplitude (away from the record's ends: the filter's edges), and compare's
    grid acceleration channel reads the instrument instead of the output
    frames' /node/acceleration."""
    from types import SimpleNamespace

    import h5py

    from bajadyn.compare.run import _model_channel
    from bajadyn.coupled.run import run_coupled
    from bajadyn.model.build import build_model
    from bajadyn.results.reader import open_results
    text = (DECKS / "sled.dat").read_text()
    grids = [13, 706]
    head, _, tail = text.rpartition("ENDDATA")
    deck = tmp_path / "acc.dat"
    deck.write_text(head + f"SET1,99706,{grids[0]},{grids[1]}\nPARAM,ACCGRID,99706\nENDDATA"
                    + tail)
    out = run_coupled(deck, DECKS / "driver.ain", out_path=tmp_path / "acc.h5", end_time=0.012,
                      output_dt=0.001, overwrite=True)
    with h5py.File(out, "r") as f:
        assert list(f["instrument/node_id"][:]) == grids
        ti = f["instrument/time"][:]
        a = f["instrument/node_acceleration"][:]
    assert a.shape == (len(ti), 2, 3)
    m = build_model(deck)
    tab = m.tables[33]
    want = -47.1483 * np.interp(ti, tab["x"], tab["y"])
    inner = (ti > 0.002) & (ti < 0.010)
    assert np.abs(a[inner, 0, 0] - want[inner]).max() < 0.005 * 47.1483, \
        np.abs(a[inner, 0, 0] - want[inner]).max()
    ch = SimpleNamespace(name="frame-z", manifest="m.toml", line=1, index=0, location="grid",
                         grid=grids[1], quantity="acceleration",
                         direction=SimpleNamespace(rotational=False, vector=(0.0, 0.0, 1.0)))
    tc, xc = _model_channel(open_results(out), ch, str(out))
    assert len(tc) == len(ti) and np.allclose(xc, a[:, 1, 2])
