"""Every numba kernel of bajadyn.explicit against its plain-NumPy twin, on
random (but valid) inputs, plus invariants (rigid motions give no force)."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bajadyn.explicit import kernels as K
import explicit_twins as T

RNG = np.random.default_rng(7)


def _rots(n, scale=0.3):
    return Rotation.from_rotvec(RNG.normal(scale=scale, size=(n, 3))).as_matrix()


def test_rotations():
    for _ in range(20):
        p = RNG.normal(size=3) * RNG.choice([1e-8, 1e-3, 0.5, 2.5])
        r0 = _rots(1)[0]
        r = r0.copy()
        K.rot_update(r, *p)
        np.testing.assert_allclose(r, T.rot_update(r0, p), atol=1e-13)
        np.testing.assert_allclose(K.rot_log(r), T.rot_log(r), atol=1e-10)
    out = np.empty((3, 3))
    rr = _rots(5)
    K.rotation_vectors(rr, np.array([0, 2, 4]), out)
    np.testing.assert_allclose(out, [T.rot_log(rr[i]) for i in (0, 2, 4)], atol=1e-12)


def _tables():
    ptr = np.array([0, 3, 7, 8])
    tx = np.array([0.0, 0.1, 0.3, 0.0, 0.01, 0.02, 0.2, 5.0])
    ty = np.array([0.0, 10.0, 15.0, 0.0, 20.0, 40.0, 400.0, 2.0])
    return ptr, tx, ty


@pytest.mark.parametrize("extrap", [0, 1])
def test_table_eval(extrap):
    ptr, tx, ty = _tables()
    ex = np.full(3, extrap)
    for k in range(3):
        for xv in np.linspace(-0.2, 0.6, 41):
            assert K.table_eval(ptr, tx, ty, ex, k, xv) == pytest.approx(
                T.table_eval(ptr, tx, ty, ex, k, xv), abs=1e-12)
    assert K.table_inverse(ptr, tx, ty, 1, 30.0) == pytest.approx(0.015)


def test_apply_loads():
    ptr, tx, ty = _tables()
    ex = np.zeros(3, np.int64)
    node = np.array([0, 1, 1, 3])
    comp = np.array([0, 4, 2, 5])
    val = np.array([1.0, -2.0, 3.0, 4.0])
    table = np.array([0, 1, -1, 0])
    delay = np.array([0.0, 0.05, 0.0, 0.2])
    for t in (0.0, 0.07, 0.25):
        f = np.zeros((4, 3))
        m = np.zeros((4, 3))
        K.apply_loads(t, node, comp, val, table, delay, ptr, tx, ty, ex, f, m)
        ft, mt = T.apply_loads(t, node, comp, val, table, delay, ptr, tx, ty, ex, 4)
        np.testing.assert_allclose(f, ft, atol=1e-14)
        np.testing.assert_allclose(m, mt, atol=1e-14)


def _beam_case(n_el=12):
    n = n_el + 1
    x0 = np.c_[np.linspace(0, 1, n), 0.1 * np.sin(np.linspace(0, 3, n)), np.zeros(n)]
    conn = np.c_[np.arange(n_el), np.arange(1, n)]
    off = RNG.normal(scale=0.01, size=(n_el, 2, 3))
    d = x0[conn[:, 1]] + off[:, 1] - x0[conn[:, 0]] - off[:, 0]
    l0 = np.linalg.norm(d, axis=1)
    ex = d / l0[:, None]
    vy = np.array([0.0, 0.0, 1.0]) - ex[:, 2:3] * ex
    ey = vy / np.linalg.norm(vy, axis=1)[:, None]
    e0 = np.stack([ex, ey, np.cross(ex, ey)], 1)
    ea, gj, eiz, eiy = [RNG.uniform(1, 2, n_el) * s for s in (4e7, 3e3, 2e3, 2.5e3)]
    # end-rotation stiffness per plane (k0, k1, k2): unsymmetric ends as after pin condensation
    kz = np.c_[4.0, 2.0, 4.0] * (eiz / l0)[:, None] * RNG.uniform(0.3, 1.0, (n_el, 3))
    ky = np.c_[4.0, 2.0, 4.0] * (eiy / l0)[:, None] * RNG.uniform(0.3, 1.0, (n_el, 3))
    kz[0] = [0.0, 0.0, 3 * eiz[0] / l0[0]]          # pinned end A (plane 1)
    return x0, conn, off, e0, l0, [ea / l0, gj / l0, kz, ky]


def test_beam_forces_twin():
    x0, conn, off, e0, l0, (ka, kt, kz, ky) = _beam_case()
    rot = _rots(len(x0), 0.4)
    x = x0 + RNG.normal(scale=0.02, size=x0.shape)
    f = np.zeros_like(x)
    m = np.zeros_like(x)
    res = np.zeros((len(conn), 8))
    K.beam_forces(x, rot, conn, off, e0, l0, ka, kt, kz, ky, f, m, res)
    ft, mt, rt = T.beam_forces(x, rot, conn, off, e0, l0, ka, kt, kz, ky)
    scale = np.abs(ft).max()
    np.testing.assert_allclose(f, ft, atol=1e-10 * scale)
    np.testing.assert_allclose(m, mt, atol=1e-10 * np.abs(mt).max())
    np.testing.assert_allclose(res, rt, atol=1e-10 * np.abs(rt).max())
    # equilibrium of every element: sum of forces and of moments about the origin vanish
    assert np.abs(f.sum(0)).max() < 1e-9 * scale
    mom = m.sum(0) + np.cross(x, f).sum(0)
    assert np.abs(mom).max() < 1e-8 * scale


def test_beam_rigid_motion_is_force_free():
    x0, conn, off, e0, l0, (ka, kt, kz, ky) = _beam_case()
    q = _rots(1, 1.5)[0]
    x = x0 @ q.T + np.array([0.3, -2.0, 1.0])
    rot = np.tile(q, (len(x0), 1, 1))
    f = np.zeros_like(x)
    m = np.zeros_like(x)
    K.beam_forces(x, rot, conn, off, e0, l0, ka, kt, kz, ky, f, m, np.zeros((len(conn), 8)))
    assert np.abs(f).max() < 1e-6 and np.abs(m).max() < 1e-6


def test_rod_and_belt_twins():
    n = 9
    x = np.c_[np.linspace(0, 1, n), RNG.normal(scale=0.01, size=n), np.zeros(n)]
    conn = np.c_[np.arange(n - 1), np.arange(1, n)]
    ln = np.linalg.norm(x[conn[:, 1]] - x[conn[:, 0]], axis=1)
    l0 = ln * RNG.uniform(0.9, 1.1, n - 1)
    ea = RNG.uniform(1e5, 2e5, n - 1)
    f = np.zeros_like(x)
    res = np.zeros(n - 1)
    K.rod_forces(x, conn, l0, ea, f, res)
    ft, rt = T.rod_forces(x, conn, l0, ea)
    np.testing.assert_allclose(f, ft, atol=1e-9)
    np.testing.assert_allclose(res, rt, atol=1e-9)
    # belts: loading table 0 (force vs strain), unloading 1
    ptr = np.array([0, 4, 8])
    tx = np.array([0.0, 0.02, 0.05, 0.1, 0.0, 0.01, 0.02, 0.1])
    ty = np.array([0.0, 1e3, 4e3, 1.2e4, 0.0, 2e3, 6e3, 4.6e4])
    ex = np.zeros(2, np.int64)
    v = RNG.normal(size=x.shape)
    lu = ln / RNG.uniform(0.97, 1.06, n - 1)
    lmin = np.where(np.arange(n - 1) % 3 == 0, 0.2, 0.0)
    load = np.zeros(n - 1, np.int64)
    unload = np.where(np.arange(n - 1) % 2 == 0, 1, -1)
    damp = np.where(np.arange(n - 1) % 4 == 1, 5.0, 0.0)
    eps_max = np.where(np.arange(n - 1) % 2 == 0, 0.08, 0.0)
    shift = np.full(n - 1, np.nan)
    em_k, sh_k = eps_max.copy(), shift.copy()
    f = np.zeros_like(x)
    res = np.zeros(n - 1)
    res_damp = np.full(n - 1, np.nan)
    p = K.belt_forces(x, v, conn, lu, lmin, load, unload, damp, ptr, tx, ty, ex, em_k, sh_k, f, res,
                      res_damp)
    ft, rt, emt, sht, pt, rdt = T.belt_forces(x, v, conn, lu, lmin, load, unload, damp, ptr, tx, ty, ex,
                                         eps_max, shift)
    np.testing.assert_allclose(res, rt, atol=1e-8)
    np.testing.assert_allclose(f, ft, atol=1e-8)
    np.testing.assert_allclose(em_k, emt)
    np.testing.assert_allclose(sh_k, sht, equal_nan=True)
    assert p == pytest.approx(pt, rel=1e-12, abs=1e-12)
    np.testing.assert_allclose(res_damp, rdt, atol=1e-10)
    assert np.any(res_damp != 0.0) and np.all(res >= 0)


def test_spring_twin():
    n = 4
    x0 = RNG.normal(size=(n, 3))
    x = x0 + RNG.normal(scale=0.01, size=(n, 3))
    rot = _rots(n, 0.1)
    frame = _rots(n, 1.0)
    dof = np.array([[0, 7], [3 * 6 + 4, -1], [-1, 2 * 6 + 2], [6 + 5, 5]])
    k = np.array([1e3, 2e2, 5e4, 3e1])
    f = np.zeros((n, 3))
    m = np.zeros((n, 3))
    res = np.zeros(4)
    K.spring_forces(x, x0, rot, frame, dof, k, f, m, res)
    ft, mt, rt = T.spring_forces(x, x0, rot, frame, dof, k)
    np.testing.assert_allclose(res, rt, atol=1e-12)
    np.testing.assert_allclose(f, ft, atol=1e-12)
    np.testing.assert_allclose(m, mt, atol=1e-12)


def test_velocity_and_position_update_twins():
    n = 30
    mass = RNG.uniform(0.1, 2, n)
    jrot = RNG.uniform(1e-4, 1e-3, n)
    tfree = (RNG.uniform(size=n) > 0.2).astype(np.uint8)
    rfree = (RNG.uniform(size=n) > 0.3).astype(np.uint8)
    fix = RNG.integers(0, 64, n) * (RNG.uniform(size=n) > 0.5)
    frame = _rots(n, 1.0)
    v, w = RNG.normal(size=(n, 3)), RNG.normal(size=(n, 3))
    fe, me, fi, mi = (RNG.normal(size=(n, 3)) for _ in range(4))
    grav = np.array([0.0, 0.0, -9.81])
    vk, wk = v.copy(), w.copy()
    en = np.zeros(8)
    bad = K.velocity_update(1e-3, 1.1e-3, mass, jrot, tfree, rfree, fix.astype(np.int64), frame, vk, wk,
                            fe, me, fi, mi, grav, 0.5, en)
    vt, wt, et = T.velocity_update(1e-3, 1.1e-3, mass, jrot, tfree, rfree, fix, frame, v, w, fe, me,
                                   fi, mi, grav, 0.5)
    assert bad == -1
    np.testing.assert_allclose(vk, vt, atol=1e-12)
    np.testing.assert_allclose(wk, wt, atol=1e-12)
    np.testing.assert_allclose(en[:7], et, atol=1e-12)
    x = RNG.normal(size=(n, 3))
    rot = _rots(n)
    xk, rk = x.copy(), rot.copy()
    K.position_update(1e-3, tfree, rfree, xk, vk, wk, rk)
    xt, rt = T.position_update(1e-3, tfree, rfree, x, vt, wt, rot)
    np.testing.assert_allclose(xk, xt, atol=1e-14)
    np.testing.assert_allclose(rk, rt, atol=1e-13)
    fi[3, 1] = np.nan
    tfree[3] = 1
    assert K.velocity_update(1e-3, 1e-3, mass, jrot, tfree, rfree, fix.astype(np.int64), frame, vk, wk,
                             fe, me, fi, mi, grav, 0.0, en) == 3


def _rigid_arrays():
    from types import SimpleNamespace
    r0 = RNG.normal(scale=0.2, size=(5, 3))
    r0 -= r0.mean(0)
    i0 = np.diag([0.3, 0.5, 0.7]) + 0.05
    return SimpleNamespace(
        rb_ptr=np.array([0, 3, 5]), rb_node=np.array([0, 1, 2, 3, 4]), rb_r0=r0,
        rb_tie=np.array([1, 0, 1, 1, 1], np.uint8), rb_mass=np.array([3.0, 1.5]),
        rb_i0=np.stack([i0, 2 * i0]), rb_cons_ptr=np.array([0, 0, 2]),
        rb_cons_r0=r0[[3, 4]], rb_cons_dir=np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
        rb_cons_kind=np.array([0, 1]))


def test_rigid_projection_with_redundant_constraints_is_exact():
    """One body held in y at six member points (rank 3: v_y, omega_x,
    omega_z), in z at one of them and about x: the mass-metric projection
    is singular and coupled.  The kernel against the twin's least-squares
    projection to 1e-12, and every constraint satisfied to 1e-12 of the
    velocity (the 40 Gauss-Seidel sweeps used before left 3-15 % of a
    random start on such sets)."""
    from types import SimpleNamespace
    n = 6
    r0 = RNG.normal(scale=0.3, size=(n, 3))
    r0 -= r0.mean(0)
    i0 = np.array([[0.4, 0.02, 0.01], [0.02, 0.9, 0.03], [0.01, 0.03, 1.1]])
    sa = SimpleNamespace(
        rb_ptr=np.array([0, n]), rb_node=np.arange(n), rb_r0=r0,
        rb_tie=np.ones(n, np.uint8), rb_mass=np.array([20.0]), rb_i0=i0[None],
        rb_cons_ptr=np.array([0, n + 2]), rb_cons_r0=np.r_[r0, r0[[2, 2]]],
        rb_cons_dir=np.r_[np.tile([0.0, 1.0, 0.0], (n, 1)), [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]],
        rb_cons_kind=np.r_[np.zeros(n + 1, np.int64), [1]])
    rb_x = np.zeros((1, 3))
    rb_v, rb_w = RNG.normal(size=(1, 3)), RNG.normal(size=(1, 3))
    rb_rot = _rots(1)
    v, w = np.zeros((n, 3)), np.zeros((n, 3))
    fe, me, fi, mi = (RNG.normal(size=(n, 3)) for _ in range(4))
    args = (fe, me, fi, mi, np.array([0.0, 0.0, -9.81]), 0.0)
    rvk, rwk, vk, wk = rb_v.copy(), rb_w.copy(), v.copy(), w.copy()
    K.rigid_velocity_update(1e-4, 1e-4, sa.rb_ptr, sa.rb_node, sa.rb_r0, sa.rb_tie, sa.rb_mass, sa.rb_i0,
                            sa.rb_cons_ptr, sa.rb_cons_r0, sa.rb_cons_dir, sa.rb_cons_kind, rb_x, rvk,
                            rwk, rb_rot, vk, wk, *args, np.zeros(8))
    rvt, rwt, vt, wt = T.rigid_velocity_update(1e-4, 1e-4, sa, rb_v, rb_w, rb_rot, v, w, *args)
    np.testing.assert_allclose(rvk, rvt, atol=1e-12)
    np.testing.assert_allclose(rwk, rwt, atol=1e-12)
    scale = np.abs(np.r_[rb_v.ravel(), rb_w.ravel()]).max()
    assert np.abs(vk[:, 1]).max() < 1e-12 * scale and abs(vk[2, 2]) < 1e-12 * scale
    assert abs(rwk[0, 0]) < 1e-12 * scale

def test_rigid_twin():
    sa = _rigid_arrays()
    n = 5
    rb_x = RNG.normal(size=(2, 3))
    rb_v, rb_w = RNG.normal(size=(2, 3)), RNG.normal(size=(2, 3))
    rb_rot = _rots(2)
    v, w = np.zeros((n, 3)), np.zeros((n, 3))
    fe, me, fi, mi = (RNG.normal(size=(n, 3)) for _ in range(4))
    grav = np.array([0.0, -9.81, 0.0])
    args = (fe, me, fi, mi, grav, 0.2)
    vk, wk, rvk, rwk = v.copy(), w.copy(), rb_v.copy(), rb_w.copy()
    en = np.zeros(8)
    K.rigid_velocity_update(1e-4, 1e-4, sa.rb_ptr, sa.rb_node, sa.rb_r0, sa.rb_tie, sa.rb_mass, sa.rb_i0,
                            sa.rb_cons_ptr, sa.rb_cons_r0, sa.rb_cons_dir, sa.rb_cons_kind, rb_x, rvk,
                            rwk, rb_rot, vk, wk, *args, en)
    rvt, rwt, vt, wt = T.rigid_velocity_update(1e-4, 1e-4, sa, rb_v, rb_w, rb_rot, v, w, *args)
    # body 0 unconstrained: exact; body 1: Gauss-Seidel vs exact projection (orthogonal rows here)
    np.testing.assert_allclose(rvk, rvt, atol=1e-9)
    np.testing.assert_allclose(rwk, rwt, atol=1e-9)
    np.testing.assert_allclose(vk, vt, atol=1e-9)
    np.testing.assert_allclose(wk[[0, 2, 3, 4]], wt[[0, 2, 3, 4]], atol=1e-9)
    # positions: members follow the body
    x = np.zeros((n, 3))
    rot = np.tile(np.eye(3), (n, 1, 1))
    K.rigid_position_update(1e-3, sa.rb_ptr, sa.rb_node, sa.rb_r0, sa.rb_tie, rb_x, rvk, rwk, rb_rot, x, rot)
    np.testing.assert_allclose(x[3], rb_x[1] + rb_rot[1] @ sa.rb_r0[3], atol=1e-14)
    np.testing.assert_allclose(rot[0], rb_rot[0], atol=1e-14)


def _shell_case(tri=False, warp=0.0):
    nx, ny = 3, 2
    xs, ys = np.meshgrid(np.linspace(0, 0.3, nx + 1), np.linspace(0, 0.2, ny + 1))
    x0 = np.c_[xs.ravel(), ys.ravel(), warp * RNG.normal(size=xs.size)]
    x0[:, :2] += RNG.normal(scale=0.01, size=(xs.size, 2))
    nid = lambda i, j: j * (nx + 1) + i
    conn = np.array([[nid(i, j), nid(i + 1, j), nid(i + 1, j + 1), nid(i, j + 1)]
                     for j in range(ny) for i in range(nx)])
    if tri:
        conn[::2, 3] = conn[::2, 2]
    ne = len(conn)
    props = (np.full(ne, 0.003), np.full(ne, 2e11), np.full(ne, 0.3), np.full(ne, 7850.0),
             np.where(np.arange(ne) % 3 == 2, 0.0, 1.0), np.full(ne, 0.1))
    return x0, conn, props


@pytest.mark.parametrize("tri,warp", [(False, 0.0), (True, 0.0), (False, 0.005)])
def test_shell_twin(tri, warp):
    x0, conn, (t, e, nu, rho, bend, hg) = _shell_case(tri, warp)
    n = len(x0)
    x = x0 + RNG.normal(scale=1e-3, size=x0.shape)
    v, w = RNG.normal(size=(n, 3)), RNG.normal(scale=10, size=(n, 3))
    sres = RNG.normal(scale=1e3, size=(len(conn), 8))
    sk = sres.copy()
    f = np.zeros((n, 3))
    m = np.zeros((n, 3))
    fh, mh = np.zeros((n, 3)), np.zeros((n, 3))
    dtk, ik, pk = K.shell_forces(x, v, w, conn, t, e, nu, rho, bend, hg, 1e-6, sk, f, m, fh, mh)
    ft, mt, st, dtt, pt, fht, mht = T.shell_forces(x, v, w, conn, t, e, nu, rho, bend, hg, 1e-6, sres)
    np.testing.assert_allclose(sk, st, rtol=1e-10, atol=1e-9 * np.abs(st).max())
    np.testing.assert_allclose(f, ft, atol=1e-9 * np.abs(ft).max())
    np.testing.assert_allclose(m, mt, atol=1e-9 * np.abs(mt).max())
    assert dtk == pytest.approx(dtt, rel=1e-12)
    assert pk == pytest.approx(pt, rel=1e-9)
    np.testing.assert_allclose(fh, fht, atol=1e-9 * np.abs(fht).max())
    np.testing.assert_allclose(mh, mht, atol=1e-9 * np.abs(mht).max())
    # the hourglass power is the hourglass force's power at v^{n-1/2}
    assert pk == pytest.approx(np.vdot(fh, v) + np.vdot(mh, w), rel=1e-9)
    assert np.abs(f.sum(0)).max() < 1e-9 * np.abs(f).max()


def test_shell_rigid_rotation_rate_is_strain_free():
    x0, conn, (t, e, nu, rho, bend, hg) = _shell_case()
    om = np.array([0.3, -0.7, 1.1])
    v = np.cross(om, x0) + np.array([1.0, 2.0, 3.0])
    w = np.tile(om, (len(x0), 1))
    s = np.zeros((len(conn), 8))
    f = np.zeros_like(x0)
    m = np.zeros_like(x0)
    K.shell_forces(x0, v, w, conn, t, e, nu, rho, bend, np.zeros(len(conn)), 1e-6, s, f, m,
                   np.zeros_like(x0), np.zeros_like(x0))
    assert np.abs(s).max() < 1e-6


@pytest.mark.parametrize("scale,kshear,length", [(1.0, 0.0, 0.02), (3.9, 0.0, 0.0333), (25.0, 0.0, 0.01),
                                                 (1.0, 0.5, 0.005), (2.0, 0.5, 0.05), (1.0, 0.0, 0.1)])
def test_beam_dt_is_the_element_critical_step(scale, kshear, length):
    """`beam_dt` (closed form with the scaled rotary inertia and Timoshenko
    phi) equals 2 / omega_max of the free 12-dof element with lumped masses
    m/2 and rotary inertias s (m/2)(L²/12 + I/A)."""
    from bajadyn.explicit.prepare import beam_dt, beam_section_stiffness
    from bajadyn.modal.elements import beam_local_stiffness
    e, g, rho = 2.05e11, 7.95e10, 7850.0
    ro, ri = 0.0127, 0.0127 - 0.00305
    a = np.pi * (ro**2 - ri**2)
    i = np.pi / 4 * (ro**4 - ri**4)
    one = lambda v: np.array([float(v)])
    args = [one(length), one(e), one(g), one(a), one(i), one(i), one(2 * i), one(kshear), one(kshear)]
    ka, kt, kz, ky, _, _ = beam_section_stiffness(*args, np.zeros((1, 2), np.int64))
    m = rho * a * length
    jn = scale * 0.5 * m * (length**2 / 12 + i / a)
    dt = beam_dt(one(m), one(jn), one(length), ka, kt, ((kz[:, 0], kz[:, 1]), (ky[:, 0], ky[:, 1])))[0]
    k = beam_local_stiffness(*args)[0]
    md = np.tile(np.r_[np.full(3, m / 2), np.full(3, jn)], 2)
    w2 = np.linalg.eigvalsh(k / np.sqrt(np.outer(md, md)))
    assert dt == pytest.approx(2 / np.sqrt(w2.max()), rel=1e-9)
    if scale == 1.0 and kshear == 0.0:          # the LS-DYNA bending formula of solver.md §1.2
        from bajadyn.model.massprops import beam_time_step
        assert dt == pytest.approx(beam_time_step(length, a, i, e, rho), rel=1e-9)


def test_pinned_section_stiffness_matches_condensation():
    """Pin flags: the kernel coefficients are the rotation rows of modal's
    condensed local matrix (pinned end moment 0, the other 3 EI/L)."""
    from bajadyn.explicit.prepare import beam_section_stiffness
    one = lambda v: np.array([float(v)])
    L, e, i = 0.1, 2e11, 1e-8
    ka, kt, kz, ky, _, _ = beam_section_stiffness(one(L), one(e), one(8e10), one(2e-4), one(i), one(i),
                                                  one(2e-8), one(0), one(0), np.array([[48, 0]]))  # PA = 56
    np.testing.assert_allclose(kz[0], [0, 0, 3 * e * i / L], atol=1e-9 * e * i / L)
    np.testing.assert_allclose(ky[0], [0, 0, 3 * e * i / L], atol=1e-9 * e * i / L)
    assert ka[0] == pytest.approx(e * 2e-4 / L) and kt[0] == pytest.approx(8e10 * 2e-8 / L)
    ka, kt, kz, ky, _, _ = beam_section_stiffness(one(L), one(e), one(8e10), one(2e-4), one(i), one(i),
                                                  one(2e-8), one(0), one(0), np.array([[1 | 8, 0]]))
    assert ka[0] == 0 and kt[0] == 0                 # axial and torsion released at A
    np.testing.assert_allclose(kz[0], np.array([4, 2, 4]) * e * i / L)
