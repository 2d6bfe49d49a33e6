"""Peer check of the FE-node / occupant-ellipsoid contact against MuJoCo
(issue 14: "the same drop/slide/wrap cases on MuJoCo").

The cases of tests/test_fe_contact.py, built once more in MuJoCo (its own
contact solver and integrator, no bajadyn code):

* **drop**: a 10 kg, r = 0.1 m sphere falls 50 mm onto a 3 x 3 bed of
  0.05 kg nodes (20 mm apart) on 50 kN/m springs that move along the
  vertical only.  MuJoCo: each node a body on a slide joint with the spring
  (gravity compensated: bajadyn's FE nodes carry no gravity) holding a
  1 mm sphere; the ball a free body of radius r - 1 mm (so the two touch at
  the same centre distance r).  Both contacts stiff against the bed
  (bajadyn penalty 2e7 N/m, zeta 0; MuJoCo's direct solref with the same
  stiffness on the contact's effective mass, impedance 0.9999, no damping),
  so the bed springs set the response.  Compared: the deepest point of the
  ball and when it is reached, the largest bed force (sum of the spring
  forces), the contact duration.
* **slide**: the same sphere, rotation suppressed, sliding at 1 m/s with
  Coulomb friction mu = 0.3 (Dytran's law with mu_s = mu_k) on a clamped
  node bed (bajadyn, 5 mm spacing) and on a plane (MuJoCo, elliptic
  cone): the velocity history against each other and against
  v0 - mu g t.

The wrap (capstan) case has no MuJoCo counterpart: MuJoCo's tendons wrap
without friction, so it stays with its closed form (test_fe_contact.py).
Measured and tolerances: in each test's docstring.
"""
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

import test_fe_contact as fe  # noqa: E402  (the bajadyn side's deck and ball helpers)

G = 9.80665
R, MASS = 0.1, 10.0


def _mujoco_drop(height, ks, node_mass, spacing, k_contact, dt, end):
    """(t, ball centre height, total bed spring force) from MuJoCo (z up)."""
    rho = 1e-3
    nodes = [(i * spacing, j * spacing) for i in (-1, 0, 1) for j in (-1, 0, 1)]
    m_eff = 1.0 / (1.0 / node_mass + 1.0 / MASS)
    bodies = "".join(
        f'<body pos="{x} {y} 0" gravcomp="1"><joint type="slide" axis="0 0 1" '
        f'stiffness="{ks}"/><geom type="sphere" size="{rho}" mass="{node_mass}" '
        f'contype="0" conaffinity="1"/></body>' for x, y in nodes)
    xml = f"""<mujoco><option timestep="{dt}" gravity="0 0 {-G}" integrator="Euler"/>
      <default><geom condim="1" solref="{-k_contact / m_eff} 0"
        solimp="0.9999 0.9999 0.001 0.5 2"/></default>
      <worldbody><body pos="0.001 0.002 {R + height}"><freejoint/>
        <geom type="sphere" size="{R - rho}" mass="{MASS}" contype="1" conaffinity="0"/></body>
      {bodies}</worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    n = int(round(end / dt))
    t, z, f_bed, ncon = (np.empty(n) for _ in range(4))
    for i in range(n):
        mujoco.mj_step(model, data)
        t[i], z[i] = data.time, data.qpos[2]
        f_bed[i] = -ks * data.qpos[7:7 + len(nodes)].sum()
        ncon[i] = data.ncon
    return t, z, f_bed, ncon


def _bajadyn_drop(tmp_path, height, ks, node_mass, spacing, k_contact, end):
    nodes = [(i * spacing, j * spacing, 0.0) for i in (-1, 0, 1) for j in (-1, 0, 1)]
    deck = fe.write_deck(tmp_path / "drop.dat", nodes, k=k_contact, zeta=0.0, mass=node_mass,
                         spring=ks, spc="12456")
    cr = fe.coupled(deck, (0.001, 0.002, -R - height), end, radius=R, mass=MASS)
    # z down on bajadyn's side: height = -z, bed force = ks * the nodes' downward travel
    rows = fe.record(cr, lambda c, dt: (c.fst.t, -c.ost.body_pos[0, 2],
                                        ks * (c.fst.x[:, 2] - c.model.node_xyz[:, 2]).sum(),
                                        c.fe.n_touch))
    cr.run()
    return tuple(np.array(col) for col in zip(*rows))


def test_drop_on_a_spring_bed_agrees_with_mujoco(tmp_path):
    """Measured (bajadyn / MuJoCo at 5 us; MuJoCo at 10 us the same to 0.1 %): bed
    travel at the deepest point 7.163 / 7.159 mm, reached at 111.35 / 111.09 ms;
    largest bed force 2131 / 2118 N; contact 101.05-120.65 / 101.01-120.34 ms.
    Tolerances: the travel within 1 % (the contacts' own compliance is ~1 % of
    the bed's: at 2e6 N/m both codes give 7.39 / 7.32 mm), the times within
    0.5 ms (2.5 % of the contact; the deepest point is flat, and bajadyn's
    occupant steps at 50 us), the bed force within 2 %."""
    height, ks, mn, sp, k = 0.05, 5e4, 0.05, 0.02, 2e7
    tm, zm, fm, cm = _mujoco_drop(height, ks, mn, sp, k, 5e-6, 0.13)
    tb, zb, fb, cb = _bajadyn_drop(tmp_path, height, ks, mn, sp, k, 0.13)
    travel_m, travel_b = R - zm.min(), R - zb.min()
    assert travel_b == pytest.approx(travel_m, rel=0.01), (travel_b, travel_m)
    assert abs(tb[np.argmin(zb)] - tm[np.argmin(zm)]) < 5e-4
    assert fb.max() == pytest.approx(fm.max(), rel=0.02), (fb.max(), fm.max())
    on_m, on_b = np.flatnonzero(cm > 0), np.flatnonzero(cb > 0)
    assert abs(tb[on_b[0]] - tm[on_m[0]]) < 5e-4
    assert abs(tb[on_b[-1]] - tm[on_m[-1]]) < 5e-4


def _mujoco_slide(mu, v0, dt, end):
    """(t, vx) of MuJoCo's sliding sphere: slide joints in x and z only (no rolling),
    at rest on the plane first; pyramidal cone, contact time constant 1 ms (at
    MuJoCo's default 20 ms the soft contact throws the sphere off the plane when
    the sliding starts: |vz| 0.1 m/s, a 20 ms hop without friction)."""
    xml = f"""<mujoco><option timestep="{dt}" gravity="0 0 {-G}" integrator="Euler"
        cone="pyramidal"/>
      <default><geom solref="0.001 1"/></default>
      <worldbody><geom type="plane" size="5 5 0.1" friction="{mu} 0 0"/>
        <body pos="0 0 {R}"><joint type="slide" axis="1 0 0"/><joint type="slide" axis="0 0 1"/>
          <geom type="sphere" size="{R}" mass="{MASS}" friction="{mu} 0 0" condim="3"/></body>
      </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    for _ in range(int(0.1 / dt)):             # come to rest on the plane first
        mujoco.mj_step(model, data)
    data.qvel[0] = v0
    t0 = data.time
    n = int(round(end / dt))
    t, vx = np.empty(n), np.empty(n)
    for i in range(n):
        mujoco.mj_step(model, data)
        t[i], vx[i] = data.time - t0, data.qvel[0]
    return t, vx


def _deceleration(t, v, t0, t1):
    keep = (t >= t0) & (t <= t1)
    return -np.polyfit(t[keep], v[keep], 1)[0]


def test_slide_with_coulomb_friction_agrees_with_mujoco(tmp_path):
    """Measured: mean deceleration over 0.05-0.25 s (a line fitted to v(t))
    bajadyn 2.952, MuJoCo 2.942, mu g = 2.942 m/s^2 (+0.33 % / 0.00 %); v(0.25 s)
    bajadyn 0.2626, MuJoCo 0.2644, v0 - mu g t = 0.2645 m/s.  Tolerances: the decelerations within
    0.5 % of mu g and of each other (the node bed's normal force ripples as the
    sphere passes nodes 5 mm apart; MuJoCo's soft contact lets the sphere hop by
    |vz| ~ 0.016 m/s as the sliding starts, hence the window from 0.05 s); the
    end velocities within 1 % of the velocity change (as the closed-form test)."""
    mu, v0, end = 0.3, 1.0, 0.25
    h, k = 0.005, 2e3
    nodes = [(i * h, j * h, 0.0) for i in range(-10, 80) for j in range(-6, 7)]
    deck = fe.write_deck(tmp_path / "slide.dat", nodes, k=k, zeta=0.0, mass=0.01,
                         mu=(mu, mu, 1.0))
    z0 = fe.rest_height(nodes, k, R, MASS * G)
    cr = fe.coupled(deck, (0.0, 0.0, z0), end, radius=R, mass=MASS, vel=(v0, 0, 0),
                    inertia=[1e6] * 3)
    rows = fe.record(cr, fe.state_row)
    cr.run()
    tb = np.array([row[0] for row in rows])
    vb = np.array([row[2][0] for row in rows])
    tm, vm = _mujoco_slide(mu, v0, 1e-5, end)
    dec_b, dec_m = _deceleration(tb, vb, 0.05, end), _deceleration(tm, vm, 0.05, end)
    print(f"deceleration bajadyn {dec_b:.5g}, MuJoCo {dec_m:.5g}, mu g {mu * G:.5g}; "
          f"v(end) {vb[-1]:.5g} / {vm[-1]:.5g} / {v0 - mu * G * end:.5g}")
    assert dec_b == pytest.approx(mu * G, rel=0.005)
    assert dec_m == pytest.approx(mu * G, rel=0.005)
    assert dec_b == pytest.approx(dec_m, rel=0.005)
    dv = mu * G * end
    assert abs(vb[-1] - vm[-1]) < 0.01 * dv
