"""Coupled structure + occupant runs (bajadyn.coupled): the FE nodes of
PARAM,ATBVEH carry the Example 1 occupant's vehicle.

The structure is a free square frame (4 GRIDs on the vehicle floor, steel
tube sides and a diagonal, a point mass on each corner) written by
`frame_deck`; the occupant is the ATB Example 1 deck read from the peers."""
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from bajadyn.ain import read_ain
from bajadyn.cli import main
from bajadyn.coupled.mount import Mount
from bajadyn.coupled.run import CoupledRun
from bajadyn.explicit.command import controls_from_model
from bajadyn.model.build import build_model
from bajadyn.occupant.model import build_occupant_model
from bajadyn.occupant.run import simulate
from bajadyn.occupant.tree import kernel_arrays

REPO = Path(__file__).resolve().parents[1]
SLED = REPO.parent / "shared" / "peers" / "atb" / "sled.ain"
needs_sled = pytest.mark.peer("atb/sled.ain")


def frame_deck(path, *, mass=100.0, vx=0.0, e=2.05e11, endtime=0.02, atbveh="PARAM,ATBVEH,7",
               set1="SET1,7,1,2,3,4", spc=False):
    """The square frame 1 m x 0.8 m in the plane z = 0 of the vehicle axes,
    a CONM2 of ``mass`` [kg] on each corner, TIC velocity ``vx`` [m/s]."""
    xy = [(-0.2, -0.4), (0.8, -0.4), (0.8, 0.4), (-0.2, 0.4)]
    lines = ["CEND", f"ENDTIME = {endtime}", "TIC = 1"] + (["SPC = 1"] if spc else []) + [
        "BEGIN BULK", "PARAM,UNITS,SI"]
    if atbveh:
        lines.append(atbveh)
    for i, (x, y) in enumerate(xy, 1):
        lines.append(f"GRID,{i},,{x},{y},0.0")
    for eid, (a, b) in enumerate(((1, 2), (2, 3), (3, 4), (4, 1), (1, 3)), 1):
        lines.append(f"CBAR,{eid},1,{a},{b},0.0,0.0,1.0")
    lines += ["PBARL,1,1,,TUBE", "+,0.03,0.025", f"MAT1,1,{e:.6e},,0.29,7850.0"]
    for i in range(1, 5):
        lines.append(f"CONM2,{100 + i},{i},,{mass}")
        if vx:
            lines.append(f"TIC,1,{i},1,0.0,{vx}")
    if set1:
        lines.append(set1)
    if spc:
        lines.append("SPC1,1,123456,1,2,3,4")
    lines.append("ENDDATA")
    path.write_text("\n".join(lines) + "\n")
    return path


def coupled(tmp_path, end, *, gravity=True, belts=True, occupant_dt=5e-5, **deck):
    model = build_model(frame_deck(tmp_path / "frame.dat", **deck))
    om = build_occupant_model(read_ain(SLED))
    ka = kernel_arrays(om)
    if not gravity:
        ka = ka._replace(gravity=np.zeros(3))
    if not belts:
        ka = ka._replace(belt_point_num=np.zeros_like(ka.belt_point_num))
    return CoupledRun(model, om, controls_from_model(model, end), ka=ka, occupant_dt=occupant_dt)


def record(cr, fn):
    """Call fn(cr, dt) after every cycle; returns the list of results."""
    rows, inner = [], cr.cycle

    def cyc(dt, on_velocity=None, **kw):
        inner(dt, on_velocity, **kw)
        rows.append(fn(cr, dt))
    cr.cycle = cyc
    return rows


# ---------------------------------------------------------------- the mount --
def test_mount_fit_and_distribution_are_exact_for_a_rigid_motion():
    """Random 6 nodes moved rigidly: the fit returns the rotation, origin and
    velocity field; the distributed forces reproduce F and M (1e-12)."""
    rng = np.random.default_rng(3)
    x0 = rng.normal(size=(6, 3))
    origin0 = np.array([0.3, -0.2, 0.5])
    m = Mount(np.arange(6), x0, origin0, np.eye(3))
    a = rng.normal(size=3)
    ang = np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]) / ang
    r = np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * k @ k
    t = rng.normal(size=3)
    x = x0 @ r.T + t
    c, rf, o, q = m.pose(x)
    assert np.allclose(rf, r, atol=1e-12) and np.allclose(o, r @ origin0 + t, atol=1e-12)
    w, vc = rng.normal(size=3), rng.normal(size=3)
    v = vc + np.cross(w, q)
    vc2, w2 = m.velocity(q, v)
    assert np.allclose(vc2, vc, atol=1e-12) and np.allclose(w2, w, atol=1e-12)
    f, mom = rng.normal(size=3), rng.normal(size=3)
    fi = m.distribute(f, mom, q)
    assert np.allclose(fi.sum(0), f, atol=1e-12)
    assert np.allclose(np.cross(q, fi).sum(0), mom, atol=1e-12)


# ------------------------------------------------------- action = reaction --
@needs_sled
def test_nodal_forces_are_the_occupants_load_on_the_vehicle_every_cycle(tmp_path):
    """Example 1 with belts on the flexible free frame, vehicle at -8 m/s
    under the resting occupant (a forward impact into the belts): each
    cycle sum f_i = f_total[vehicle], sum (x_i - o) x f_i = m_total[vehicle]
    (moment about the vehicle origin), and the FE external load at the mount
    nodes is f_i (relative 1e-12); the FE momentum changes by exactly the
    impulse of those forces (leapfrog: (dt_prev + dt)/2 per cycle)."""
    cr = coupled(tmp_path, 0.03, gravity=False, e=2.05e10)
    cr.fst.v[:, 0] = -8.0
    n = cr.om.n_seg

    def check(c, dt):
        s, m = c.ost, c.mount
        x = c.fst.x - dt * c.fst.v          # positions of the cycle (x^n)
        f = c.f_nodes
        o = s.body_pos[n]
        scale = max(1.0, np.abs(s.f_total[n]).max())
        err_f = np.abs(f.sum(0) - s.f_total[n]).max() / scale
        err_m = np.abs(np.cross(x[m.idx] - o, f).sum(0) - s.m_total[n]).max() / scale
        err_fe = np.abs(c.fst.f_ext[m.idx] - f).max() / scale
        return err_f, err_m, err_fe, np.abs(s.f_total[n]).max(), \
            (c.sa.node_mass[:, None] * c.fst.v).sum(0), f.sum(0), dt
    rows = record(cr, check)
    cr.run()
    errs = np.array([r[:3] for r in rows])
    assert np.max(errs) < 1e-12, np.max(errs, axis=0)
    assert max(r[3] for r in rows) > 1e3          # the belts and contacts really load it
    p = np.array([r[4] for r in rows])
    imp = np.array([r[5] * r[6] for r in rows])
    # v^{n+1/2} - v^{n-1/2} = dt f / m for n >= 1 at a constant step
    assert np.allclose(p[1:] - p[:-1], imp[1:], rtol=0, atol=1e-9 * np.abs(p).max())


# ---------------------------------------------------------------- momentum --
@needs_sled
def test_total_momentum_is_conserved_but_for_the_occupant_integrator(tmp_path):
    """Free frame (400 kg) + Example 1 with its belts, no gravity; the frame
    moves at -8 m/s under the resting occupant, which is stopped by the
    belts, dash and seat.  P_FE(v^{n-1/2}) + p_occ(v^n) changes only by the
    occupant integrator's own momentum defect sum(p^{n+1} - p^n - dt F_occ^n)
    (equal to 1e-9 of the total): the coupling exchanges equal and opposite
    impulses, and the belts carry no net force (harness.py transmits the
    full vector sum of the tensions at wrapped points; before, the friction
    cap discarded force and the total drifted by 16 N s).  That defect is
    first order in dt (halving dt halves it, ratio 0.4-0.6; measured 0.95 N s
    of 683 N s exchanged at 50 us, 0.49 N s at 25 us; without belts 0.093 N s
    of 215 N s) and below 2e-3 of the momentum the occupant exchanges."""
    drift = []
    for dt in (5e-5, 2.5e-5):
        cr = coupled(tmp_path, 0.05, gravity=False, belts=True, occupant_dt=dt)
        cr.fst.v[:, 0] = -8.0
        cr.track_momentum = True          # p_total every cycle, not only at outputs
        n = cr.om.n_seg
        rows = record(cr, lambda c, h: (c.p_total.copy(),
                                        (c.ka.seg_mass[:n, None] * c.ost.body_vel[:n]).sum(0),
                                        c.ost.f_total[:n].sum(0) * h,
                                        c.ost.body_pos[0] - c.ost.body_pos[n]))
        cr.run()
        p_tot = np.array([r[0] for r in rows])
        p_occ = np.array([r[1] for r in rows])
        imp = np.array([r[2] for r in rows])
        defect = (p_occ[2:] - p_occ[1:-1] - imp[1:-1]).sum(0)     # cycles 1 .. K-2
        change = p_tot[-1] - p_tot[1]
        assert np.allclose(change, defect, rtol=0, atol=1e-9 * np.abs(p_tot[1]).max())
        exchanged = np.abs(p_occ[-1] - p_occ[0]).max()
        assert exchanged > 50.0                   # the occupant is stopped by the vehicle
        assert np.abs(change).max() < 2e-3 * exchanged
        rel = rows[-1][3] - rows[0][3]
        assert np.linalg.norm(rel) > 0.05         # it moved relative to the vehicle
        drift.append(np.linalg.norm(change))
    assert 0.4 < drift[1] / drift[0] < 0.6, drift


# ------------------------------------------------------------- equivalence --
@needs_sled
@pytest.mark.parametrize("vx", [0.0, 5.0])
def test_a_stiff_heavy_mount_reproduces_the_occupant_only_run(tmp_path, vx):
    """Example 1 (belts, gravity) on a clamped frame (vx = 0) or on a free
    4000 t steel frame moving at 5 m/s: the occupant's CG
    positions relative to the vehicle origin equal those of the occupant-only
    run with the vehicle at rest (no pulse) to 1e-9 m (clamped: the vehicle
    pose is fitted from unmoved nodes) and 2e-5 m (moving: the frame's
    velocity changes by F t / M ~ 1e-5 m/s)."""
    om = build_occupant_model(read_ain(SLED))
    ref = []
    simulate(om, end_time=0.04, dt=5e-5, dt_output=0.002, pulse=False,
             on_frame=lambda t, st: ref.append(st.body_pos[:om.n_seg] - st.body_pos[om.n_seg]))
    spc = vx == 0.0
    cr = coupled(tmp_path, 0.04, mass=1e6, vx=vx, spc=spc)
    n = cr.om.n_seg
    got = []
    cr.ctl.output_dt = 0.002
    cr.run(output=lambda c, e: got.append(c.ost.body_pos[:n] - c.ost.body_pos[n]))
    ref, got = np.array(ref), np.array(got)
    assert got.shape == ref.shape
    assert np.abs(ref[-1] - ref[0]).max() > 1e-3     # the occupant does move (settles in the seat)
    tol = 1e-9 if spc else 2e-5
    assert np.abs(got - ref).max() < tol, np.abs(got - ref).max()


# ---------------------------------------------------------------- the CLI --
def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@needs_sled
def test_cli_coupled_run_writes_both_parts(tmp_path):
    deck = frame_deck(tmp_path / "frame.dat", endtime=0.01)
    out = tmp_path / "c.h5"
    res = invoke("run", deck, SLED, "-o", out, "--no-progress")
    assert res.exit_code == 0, res.output
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete"
        assert "NOT applied" in f.attrs["vehicle_pulse"]
        assert f["node/displacement"].shape[1:] == (4, 3)
        assert f["occupant/position"].shape[1:] == (15, 3)
        nt = f["time"].shape[0]
        assert f["time"][-1] == pytest.approx(0.01, abs=1e-4) and nt > 5
        for name in ("coupled/vehicle_force", "coupled/momentum", "energy/occupant_kinetic",
                     "energy/interface_work", "energy/kinetic"):
            assert f[name].shape[0] == nt and np.all(np.isfinite(f[name][:])), name
        # the vehicle position written by the occupant series follows the mount
        assert np.allclose(f["occupant/vehicle/position"][0, 0], 0.0, atol=1e-12)


@needs_sled
@pytest.mark.parametrize("atbveh,set1,message", [
    ("PARAM,ATBVEH,9", "SET1,7,1,2,3,4", "SET1 9 is not in the deck"),
    ("PARAM,ATBVEH,7", "SET1,7,1,2,3,99", "GRID 99 is not in the model"),
    ("PARAM,ATBVEH,7", "SET1,7", "is empty"),
    ("PARAM,ATBVEH,7", "SET1,7,1,2", "at least 3 GRIDs"),
    ("PARAM,ATBVEH,7", "SET1,7,1,3", "at least 3 GRIDs"),
    ("PARAM,ATBVEH,ABC", "SET1,7,1,2,3,4", "expected the id of a SET1"),
    (None, "SET1,7,1,2,3,4", "not available"),
])
def test_cli_bad_mount_input(tmp_path, atbveh, set1, message):
    deck = frame_deck(tmp_path / "bad.dat", atbveh=atbveh, set1=set1)
    res = invoke("run", deck, SLED, "--no-progress")
    assert res.exit_code == 3, res.output
    assert message in res.output and "Traceback" not in res.output
    if atbveh:
        assert "bad.dat:" in res.output              # file:line of the PARAM card


def test_sub_cycled_vehicle_velocity_is_low_passed():
    """Sub-cycled runs give the occupant the vehicle's velocity low-passed over two
    blocks (CoupledRun._filter_vehicle_velocity, docs/coupled.md session 9): a
    steady velocity passes unchanged, one alternating from block to block (the mount
    nodes' vibration near the block rate, which the delayed plane damping pumped)
    comes out below a quarter of its amplitude."""
    from types import SimpleNamespace
    fake = SimpleNamespace(ost=SimpleNamespace(body_vel=np.zeros((2, 3)),
                                               body_omega=np.zeros((2, 3))),
                           nv=1, fst=SimpleNamespace(t=0.0), _veh_filter=None)
    out = []
    for k in range(40):
        fake.fst.t = 2.1e-5 * k
        fake.ost.body_vel[1] = [1.0, 0.0, (-1.0) ** k]
        fake.ost.body_omega[1] = [0.0, 0.5, 0.0]
        CoupledRun._filter_vehicle_velocity(fake)
        out.append(fake.ost.body_vel[1].copy())
    out = np.array(out)
    assert np.allclose(out[20:, 0], 1.0) and np.allclose(fake.ost.body_omega[1], [0, 0.5, 0])
    assert np.abs(out[20:, 2]).max() < 0.25
