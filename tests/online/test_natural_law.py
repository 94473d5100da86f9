"""The natural adaptive law (issue 23, item 2): drakeft.online.natural and
drakeft.payload.systems.NaturalAdaptiveController.

Oracles: point-mass bodies (P = sum m [r; 1][r; 1]^T), Drake's SpatialInertia
(IsPhysicallyValid, ReExpress, Shift), numpy's eigendecomposition for the
matrix exponential and square root, closed forms of the step, and
MultibodyPlant.CalcMassMatrix for the Lyapunov function of a closed loop.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from drakeft.online import natural as nt

ROOT = Path(__file__).resolve().parents[2]


def _random_spd(rng, n, cond=1e3):
    out = np.empty((n, 4, 4))
    for i in range(n):
        Q, _ = np.linalg.qr(rng.standard_normal((4, 4)))
        w = np.exp(rng.uniform(0.0, np.log(cond), 4)) * 10.0 ** rng.uniform(-3, 1)
        out[i] = Q @ np.diag(w) @ Q.T
    return out


def _random_sym(rng, n, scale=1.0):
    A = rng.standard_normal((n, 4, 4)) * scale
    return A + np.swapaxes(A, -1, -2)


def _point_masses(rng, k=6):
    m = rng.uniform(0.1, 2.0, k)
    r = rng.normal(0.0, 0.2, (k, 3)) + rng.normal(0.0, 0.3, 3)
    return m, r


def _phi_of_points(m, r):
    """[m, m c, I_o (xx, xy, xz, yy, yz, zz)] by the definitions."""
    I_o = sum(
        mi * (ri @ ri * np.eye(3) - np.outer(ri, ri))
        for mi, ri in zip(m, r, strict=True)
    )
    h = (m[:, None] * r).sum(axis=0)
    return np.array([m.sum(), *h, *I_o[np.triu_indices(3)]])


def _sqrtm(P):
    w, V = np.linalg.eigh(P)
    return V @ np.diag(np.sqrt(w)) @ V.T


def _expm_sym(A):
    w, V = np.linalg.eigh(A)
    return V @ np.diag(np.exp(w)) @ V.T


def _reference_step(P, B, c):
    R = _sqrtm(P)
    return R @ _expm_sym(-c * R @ B @ R) @ R


# ---- the 10 parameters <-> P ------------------------------------------------------


def test_pseudo_inertia_is_the_second_moment_of_point_masses():
    rng = np.random.default_rng(0)
    for _ in range(20):
        m, r = _point_masses(rng)
        phi = _phi_of_points(m, r)
        hom = np.hstack([r, np.ones((len(m), 1))])
        P_ref = np.einsum("k,ki,kj->ij", m, hom, hom)
        np.testing.assert_allclose(
            nt.pseudo_inertia(phi), P_ref, rtol=1e-13, atol=1e-14
        )


def test_round_trip_phi_p_phi_and_p_phi_p():
    rng = np.random.default_rng(1)
    phi = rng.standard_normal((50, 10))
    np.testing.assert_allclose(
        nt.phi_from_pseudo_inertia(nt.pseudo_inertia(phi)), phi, atol=1e-14
    )
    P = _random_sym(rng, 50)
    np.testing.assert_allclose(
        nt.pseudo_inertia(nt.phi_from_pseudo_inertia(P)), P, atol=1e-14
    )


def test_closed_form_consistency_matches_positive_definiteness_and_drake():
    """m > 0 and strict triangle inequalities of the central principal moments
    <=> P positive definite <=> Drake's SpatialInertia.IsPhysicallyValid (away
    from the boundary, where Drake's check has a tolerance)."""
    from pydrake.multibody.tree import SpatialInertia

    rng = np.random.default_rng(2)
    kinds = []
    for _ in range(400):
        m, r = _point_masses(rng, 4)
        phi = _phi_of_points(m, r)
        phi = phi + rng.normal(0.0, 10 ** rng.uniform(-4, -1), 10) * np.abs(phi).max()
        lam = np.linalg.eigvalsh(nt.pseudo_inertia(phi))[0]
        if abs(lam) < 1e-6:
            continue
        closed = bool(nt.is_physically_consistent(phi))
        kinds.append(closed)
        assert closed == (lam > 0), phi
        if phi[0] > 1e-3:
            M = SpatialInertia(
                phi[0], phi[1:4] / phi[0], _unit_from_phi(phi),
                skip_validity_check=True,
            )  # fmt: skip
            assert closed == M.IsPhysicallyValid(), phi
    assert 50 < sum(kinds) < len(kinds) - 50  # both kinds, many of each


def test_regressor_dual_is_the_adjoint():
    rng = np.random.default_rng(3)
    y = rng.standard_normal((30, 10))
    phi = rng.standard_normal((30, 10))
    B = nt.regressor_dual(y)
    P = nt.pseudo_inertia(phi)
    np.testing.assert_allclose(
        np.einsum("kij,kij->k", B, P), np.einsum("ki,ki->k", y, phi), rtol=1e-12
    )
    np.testing.assert_array_equal(B, np.swapaxes(B, -1, -2))


# ---- the steps ------------------------------------------------------------------


def test_exponential_step_matches_eigendecomposition_oracle():
    rng = np.random.default_rng(4)
    P = _random_spd(rng, 7)
    B = _random_sym(rng, 7, 1e-2)
    gamma = rng.uniform(0.5, 2.0, 7)
    h = 0.01
    dut = nt.NaturalAdaptiveLaw(7, gamma)
    P1 = P.copy()
    assert dut.step_duals(P1, B, h) == 0
    assert dut.status.tolist() == [0, 0, 0]  # no cap, no halving
    for i in range(7):
        ref = _reference_step(P[i], B[i], h / gamma[i])
        np.testing.assert_allclose(
            P1[i], ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max()
        )


def test_step_length_cap_shortens_along_the_same_geodesic():
    """A step with c max|eig(L^T B L)| > max_log_step is the step with
    c = max_log_step / max|eig|."""
    rng = np.random.default_rng(12)
    P = _random_spd(rng, 1, cond=10.0)
    B = _random_sym(rng, 1)
    dut = nt.NaturalAdaptiveLaw(1, 1.0, max_log_step=2.0)
    P1 = P.copy()
    dut.step_duals(P1, B, 1e6)
    assert dut.status[0] == 1
    R = _sqrtm(P[0])
    big = np.abs(np.linalg.eigvalsh(R @ B[0] @ R)).max()
    np.testing.assert_allclose(P1[0], _reference_step(P[0], B[0], 2.0 / big), rtol=1e-9)


def test_exponential_step_closed_forms():
    rng = np.random.default_rng(5)
    P = _random_spd(rng, 3)
    dut = nt.NaturalAdaptiveLaw(3, 1.0)
    # B = beta P^-1: P^1/2 B P^1/2 = beta 1, so P+ = e^(-c beta) P
    beta = np.array([0.7, -1.3, 2.0])
    B = beta[:, None, None] * np.linalg.inv(P)
    P1 = P.copy()
    dut.step_duals(P1, B, 0.3)
    np.testing.assert_allclose(P1, np.exp(-0.3 * beta)[:, None, None] * P, rtol=1e-12)
    # diagonal P and B commute: P+ = P exp(-c P B), entrywise
    d = rng.uniform(0.1, 2.0, (3, 4))
    b = rng.normal(0.0, 1.0, (3, 4))
    P = np.zeros((3, 4, 4))
    B = np.zeros((3, 4, 4))
    for i in range(3):
        P[i] = np.diag(d[i])
        B[i] = np.diag(b[i])
    dut.step_duals(P, B, 0.2)
    for i in range(3):
        np.testing.assert_allclose(
            np.diag(P[i]), d[i] * np.exp(-0.2 * d[i] * b[i]), rtol=1e-13
        )


def test_mirror_step_is_the_inverse_update_and_agrees_to_second_order():
    rng = np.random.default_rng(6)
    P = _random_spd(rng, 4, cond=10.0)
    B = _random_sym(rng, 4, 0.1)
    mirror = nt.NaturalAdaptiveLaw(4, 1.0, step="mirror")
    expo = nt.NaturalAdaptiveLaw(4, 1.0)
    for h in (1e-2, 1e-3):
        Pm, Pe = P.copy(), P.copy()
        mirror.step_duals(Pm, B, h)
        expo.step_duals(Pe, B, h)
        np.testing.assert_allclose(
            Pm, np.linalg.inv(np.linalg.inv(P) + h * B), rtol=1e-11
        )
        # both are P - h P B P + O(h^2)
        first = P + h * nt.natural_rate(P, B, 1.0)
        err_m = np.abs(Pm - first).max()
        err_e = np.abs(Pe - first).max()
        if h == 1e-2:
            big = (err_m, err_e)
        else:
            assert err_m < big[0] / 50 and err_e < big[1] / 50  # O(h^2)
    assert mirror.status[1] == 0  # no fallback on small steps


@pytest.mark.parametrize("step", nt.STEPS)
def test_positive_definite_for_any_step_size(step):
    """Random huge steps (c up to 1e8) keep every P positive definite; the
    Euclidean step with the same c leaves the physical set."""
    rng = np.random.default_rng(7)
    dut = nt.NaturalAdaptiveLaw(7, 1.0, step=step)
    euclid_bad = 0
    for _ in range(300):
        P = _random_spd(rng, 7, cond=1e4)
        B = _random_sym(rng, 7, 10.0 ** rng.uniform(-3, 3))
        h = 10.0 ** rng.uniform(-3, 8)
        P1 = P.copy()
        dut.step_duals(P1, B, h)
        assert np.all(np.isfinite(P1))
        assert np.all(np.linalg.eigvalsh(P1)[:, 0] > 0)
        for i in range(7):
            np.linalg.cholesky(P1[i])  # raises if not positive definite
        phi_e = nt.euclidean_step(
            nt.phi_from_pseudo_inertia(P), nt.phi_from_pseudo_inertia(B), h
        )
        euclid_bad += int(
            np.any(np.linalg.eigvalsh(nt.pseudo_inertia(phi_e))[:, 0] <= 0)
        )
    assert dut.status[2] == 0  # no link held
    assert euclid_bad > 100


def test_long_sequences_stay_positive_definite_and_identify_a_link():
    """Least-squares drives B = dual(S^T (S phi_hat - S phi)): with random rows
    S and random step sizes up to 1, P_hat is positive definite at every one
    of 2000 steps; with a fixed well-posed S and a fixed step, the cost falls
    by 10^4 (a sign error would raise it)."""
    rng = np.random.default_rng(8)
    m, r = _point_masses(rng)
    phi = _phi_of_points(m, r)
    P_start = nt.pseudo_inertia(0.5 * phi)[None] + np.diag([0.05, 0.05, 0.05, 0.5])
    dut = nt.NaturalAdaptiveLaw(1, 1.0)
    P = P_start.copy()
    for _ in range(2000):
        S = rng.standard_normal((6, 10))
        y = S.T @ (S @ (nt.phi_from_pseudo_inertia(P[0]) - phi))
        dut.step_duals(P, nt.regressor_dual(y)[None], 10.0 ** rng.uniform(-4, 0))
        assert np.linalg.eigvalsh(P[0])[0] > 0
    S = rng.standard_normal((60, 10)) / np.sqrt(60.0)
    P = P_start.copy()
    cost = []
    for _ in range(4000):
        e = S @ (nt.phi_from_pseudo_inertia(P[0]) - phi)
        cost.append(0.5 * e @ e)
        dut.step_duals(P, nt.regressor_dual(S.T @ e)[None], 1e-2)
        assert np.linalg.eigvalsh(P[0])[0] > 0
    assert cost[-1] < 1e-4 * cost[0]


# ---- invariance -----------------------------------------------------------------


def _rigid(rng):
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] *= -1
    T = np.eye(4)
    T[:3, :3] = Q
    T[:3, 3] = rng.normal(0.0, 0.5, 3)
    return T


def _phi_map(T):
    """A with phi' = A phi for P' = T P T^T (a linear map of the 10 numbers)."""
    A = np.empty((10, 10))
    for k in range(10):
        e = np.zeros(10)
        e[k] = 1.0
        A[:, k] = nt.phi_from_pseudo_inertia(T @ nt.pseudo_inertia(e) @ T.T)
    return A


def test_frame_change_of_p_matches_drake_spatial_inertia():
    """P' = T P T^T is what Drake's ReExpress + Shift give for X_FB = (R, p)."""
    from pydrake.math import RotationMatrix
    from pydrake.multibody.tree import SpatialInertia

    rng = np.random.default_rng(9)
    m, r = _point_masses(rng)
    phi = _phi_of_points(m, r)
    T = _rigid(rng)
    M = SpatialInertia(phi[0], phi[1:4] / phi[0], _unit_from_phi(phi))
    M_F = M.ReExpress(RotationMatrix(T[:3, :3])).Shift(-T[:3, 3])
    I = M_F.CalcRotationalInertia().CopyToFullMatrix3()
    phi_F = np.array(
        [M_F.get_mass(), *(M_F.get_mass() * M_F.get_com()), *I[np.triu_indices(3)]]
    )
    np.testing.assert_allclose(
        nt.pseudo_inertia(phi_F), T @ nt.pseudo_inertia(phi) @ T.T, atol=1e-12
    )


def _unit_from_phi(phi):
    from pydrake.multibody.tree import UnitInertia

    I = (
        np.array(
            [
                [phi[4], phi[5], phi[6]],
                [phi[5], phi[7], phi[8]],
                [phi[6], phi[8], phi[9]],
            ]
        )
        / phi[0]
    )
    return UnitInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])


@pytest.mark.parametrize("change", ["m_to_mm", "link_frame"])
@pytest.mark.parametrize("step", nt.STEPS)
def test_natural_law_is_invariant_and_euclidean_is_not(change, step):
    """The same physical update in two coordinate systems: 50 steps in metres
    (or the original frame) and in millimetres (or a moved link frame) give
    estimates that map onto each other to rounding; the Euclidean law with a
    fixed gain does not."""
    rng = np.random.default_rng(10)
    T = np.diag([1e3, 1e3, 1e3, 1.0]) if change == "m_to_mm" else _rigid(rng)
    Tinv = np.linalg.inv(T)
    A = _phi_map(T)
    dut = nt.NaturalAdaptiveLaw(1, 0.7, step=step)
    dut_t = nt.NaturalAdaptiveLaw(1, 0.7, step=step)
    m, r = _point_masses(rng)
    P = nt.pseudo_inertia(_phi_of_points(m, r))[None].copy()
    Pt = (T @ P[0] @ T.T)[None].copy()
    phi_e = nt.phi_from_pseudo_inertia(P[0])
    phi_et = A @ phi_e
    for _ in range(50):
        y = rng.normal(0.0, 1.0, 10)  # a link's S_r^T s in the first coordinates
        yt = np.linalg.solve(A.T, y)  # the same functional: yt . (A phi) = y . phi
        B = nt.regressor_dual(y)[None]
        Bt = nt.regressor_dual(yt)[None]
        np.testing.assert_allclose(Bt[0], Tinv.T @ B[0] @ Tinv, rtol=1e-9, atol=1e-15)
        dut.step_duals(P, B, 1e-2)
        dut_t.step_duals(Pt, Bt, 1e-2)
        phi_e = nt.euclidean_step(phi_e, y, 1e-2 / 0.7)
        phi_et = nt.euclidean_step(phi_et, yt, 1e-2 / 0.7)
    mapped = T @ P[0] @ T.T
    np.testing.assert_allclose(
        Pt[0], mapped, rtol=1e-9, atol=1e-12 * np.abs(mapped).max()
    )
    e_nat = np.abs(Pt[0] - mapped).max() / np.abs(mapped).max()
    e_euc = np.abs(phi_et - A @ phi_e).max() / np.abs(A @ phi_e).max()
    assert e_nat < 1e-11
    assert e_euc > 1e-3, e_euc


# ---- arguments ------------------------------------------------------------------


@pytest.mark.parametrize("gamma", [0.0, -1.0, float("nan"), [1.0, 0.0, 1.0]])
def test_gamma_not_positive_is_a_value_error_naming_it(gamma):
    with pytest.raises(ValueError, match="adaptation_gain"):
        nt.NaturalAdaptiveLaw(3, gamma)


def test_unknown_step_and_inconsistent_initial_guess_are_value_errors():
    with pytest.raises(ValueError, match="step"):
        nt.NaturalAdaptiveLaw(2, 1.0, step="euler")
    dut = nt.NaturalAdaptiveLaw(1, 1.0)
    with pytest.raises(ValueError, match="link 0"):
        dut.initial_state([-1.0] + [0.0] * 9)


def test_module_imports_without_pydrake(tmp_path):
    """drakeft/online/natural.py loads, compiles and steps with pydrake's import
    blocked (in a fresh numba cache: a cached kernel would re-import the module
    by its package name)."""
    code = textwrap.dedent(
        f"""
        import importlib.abc, importlib.util, sys
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path, target=None):
                if name == "pydrake" or name.startswith("pydrake."):
                    raise ImportError("pydrake is blocked")
        sys.meta_path.insert(0, Block())
        import drakeft  # configures numba's cache only
        spec = importlib.util.spec_from_file_location(
            "natural_alone", {str(ROOT / "drakeft/online/natural.py")!r})
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        import numpy as np
        law = mod.NaturalAdaptiveLaw(2, 1.0)
        P = np.stack([np.eye(4)] * 2)
        law.update(P, np.ones((2, 20)), np.ones(2), 1e-3)
        assert "pydrake" not in sys.modules
        print("ok")
        """
    )
    env = dict(os.environ, DRAKEFT_KERNEL_CACHE=str(tmp_path))
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
        env=env,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


# ---- with a real regressor and in closed loop -----------------------------------


def test_update_uses_each_links_columns_of_the_regressor():
    """update(P, S_r, s, h) equals step_duals with B_i = dual(S_r,i^T s)."""
    from drakeft import robots

    model = robots.load_robot("baxter")
    n = model.num_joints
    rng = np.random.default_rng(11)
    q, v, vr, ar = (rng.normal(0.0, 0.5, n) for _ in range(4))
    S = model.regressor.slotine_li(q, v, vr, ar)
    s = v - vr
    P = nt.pseudo_inertia(model.phi.reshape(n, 10))
    dut = nt.NaturalAdaptiveLaw(n, 0.1)
    P1, P2 = P.copy(), P.copy()
    dut.update(P1, S, s, 1e-3)
    dut.step_duals(P2, nt.regressor_dual((S.T @ s).reshape(n, 10)), 1e-3)
    np.testing.assert_allclose(P1, P2, rtol=1e-13, atol=1e-17)
    for i in range(n):
        np.testing.assert_allclose(
            P1[i],
            _reference_step(
                P[i], nt.regressor_dual(S[:, 10 * i : 10 * i + 10].T @ s), 1e-2
            ),
            rtol=1e-9,
            atol=1e-14,
        )


def _closed_loop(duration=0.5):
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, LeafSystem

    from drakeft import robots
    from drakeft.payload.systems import NaturalAdaptiveController

    class Sines(LeafSystem):
        def __init__(self, q0, amp, w):
            super().__init__()
            self.q0, self.amp, self.w = q0, amp, w
            n = len(q0)
            self.DeclareVectorOutputPort("x", 2 * n, self._x)
            self.DeclareVectorOutputPort("a", n, self._a)

        def _x(self, c, o):
            t = c.get_time()
            o.SetFromVector(np.concatenate(
                [self.q0 + self.amp * np.sin(self.w * t),
                 self.amp * self.w * np.cos(self.w * t)]))  # fmt: skip

        def _a(self, c, o):
            o.SetFromVector(-self.amp * self.w**2 * np.sin(self.w * c.get_time()))

    model = robots.load_robot("panda")
    plant = model.make_plant(0.0)
    n = model.num_joints
    rng = np.random.default_rng(1)
    P = nt.pseudo_inertia(model.phi.reshape(n, 10))
    P0 = np.empty_like(P)
    for i in range(n):
        T = np.eye(4) + 0.2 * rng.standard_normal((4, 4))
        P0[i] = 1.5 * T @ P[i] @ T.T
    phi0 = nt.phi_from_pseudo_inertia(P0).reshape(-1)
    gamma = 0.05
    builder = DiagramBuilder()
    pl = builder.AddSystem(plant)
    dut = builder.AddSystem(
        NaturalAdaptiveController(
            model.regressor,
            K=5.0,
            lambda_=5.0,
            adaptation_gain=gamma,
            initial_parameters=phi0,
        )
    )
    src = builder.AddSystem(Sines(model.q_ready, 0.3 * np.ones(n), 2.0 * np.ones(n)))
    builder.Connect(pl.get_state_output_port(), dut.get_input_port_estimated_state())
    builder.Connect(src.get_output_port(0), dut.get_input_port_desired_state())
    builder.Connect(src.get_output_port(1), dut.get_input_port_desired_acceleration())
    builder.Connect(dut.get_output_port_actuation(), pl.get_actuation_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    pl.SetPositions(pl.GetMyMutableContextFromRoot(root), model.q_ready + 0.2)
    sim.get_mutable_integrator().set_target_accuracy(1e-6)

    def lyapunov():
        xc = dut.GetMyContextFromRoot(root).get_continuous_state_vector().CopyToVector()
        pc = pl.GetMyContextFromRoot(root)
        sc = src.GetMyContextFromRoot(root)
        xd, ad = src.get_output_port(0).Eval(sc), src.get_output_port(1).Eval(sc)
        q, v = pl.GetPositions(pc), pl.GetVelocities(pc)
        _, _, s = dut.sliding_error(q, v, xd[:n], xd[n:], ad)
        M = pl.CalcMassMatrix(pc)  # the plant's, not the regressor's
        P_hat = nt.pseudo_inertia(xc[:-1].reshape(n, 10))
        return 0.5 * s @ M @ s + gamma * nt.log_det_divergence(P, P_hat).sum(), xc[-1]

    V, W, lam = [], [], []
    for t in np.linspace(0.0, duration, 51):
        sim.AdvanceTo(t)
        a, b = lyapunov()
        V.append(a)
        W.append(b)
        xc = dut.GetMyContextFromRoot(root).get_continuous_state_vector().CopyToVector()
        lam.append(
            np.linalg.eigvalsh(nt.pseudo_inertia(xc[:-1].reshape(n, 10)))[:, 0].min()
        )
    return np.array(V), np.array(W), np.array(lam)


def test_closed_loop_lyapunov_function_is_non_increasing_on_panda():
    """Noise free, Panda, continuous time: V = s^T M s / 2 + gamma sum d(P||P_hat)
    never increases, and V(t) + int s^T K s = V(0) to integration tolerance."""
    V, W, lam = _closed_loop()
    assert W[-1] > 0.5  # the run dissipates energy (the check has teeth)
    assert np.max(np.diff(V)) <= 1e-6 * V[0]
    np.testing.assert_allclose(V + W, V[0], atol=1e-2 * W[-1])
    assert np.all(lam > 0)


def test_system_derivative_cancels_the_tracking_cross_term():
    """Unit test without simulating (random states, Baxter): the system's
    dPhi_hat/dt makes gamma d/dt sum d(P || P_hat) = -s^T S_r (Phi_hat - Phi),
    the term that cancels s^T S_r Phi_tilde in d/dt (s^T M s / 2) (a wrong
    sign doubles it instead); the actuation is S_r Phi_hat - K s."""
    from drakeft import robots
    from drakeft.payload.systems import NaturalAdaptiveController

    model = robots.load_robot("baxter")
    n = model.num_joints
    rng = np.random.default_rng(13)
    P = nt.pseudo_inertia(model.phi.reshape(n, 10))
    gamma = 0.3
    for _ in range(5):
        T = np.eye(4) + 0.2 * rng.standard_normal((n, 4, 4))
        P_hat = 1.3 * T @ P @ np.swapaxes(T, -1, -2)
        phi_hat = nt.phi_from_pseudo_inertia(P_hat).reshape(-1)
        dut = NaturalAdaptiveController(
            model.regressor, K=2.0, lambda_=3.0, adaptation_gain=gamma,
            initial_parameters=phi_hat,
        )  # fmt: skip
        ctx = dut.CreateDefaultContext()
        x, xd, a = (
            rng.normal(0, 0.5, 2 * n),
            rng.normal(0, 0.5, 2 * n),
            rng.normal(0, 1, n),
        )
        dut.get_input_port_estimated_state().FixValue(ctx, x)
        dut.get_input_port_desired_state().FixValue(ctx, xd)
        dut.get_input_port_desired_acceleration().FixValue(ctx, a)
        rate = dut.EvalTimeDerivatives(ctx).CopyToVector()
        v_r, a_r, s = dut.sliding_error(x[:n], x[n:], xd[:n], xd[n:], a)
        S = model.regressor.slotine_li(x[:n], x[n:], v_r, a_r)
        eps = 1e-7
        div = [
            nt.log_det_divergence(P, nt.pseudo_inertia(
                (phi_hat + k * eps * rate[:-1]).reshape(n, 10))).sum()
            for k in (-1, 1)
        ]  # fmt: skip
        lhs = gamma * (div[1] - div[0]) / (2 * eps)
        rhs = -s @ S @ (phi_hat - model.phi)
        assert abs(lhs - rhs) <= 1e-5 * max(1.0, abs(rhs)), (lhs, rhs)
        assert rate[-1] == pytest.approx(2.0 * s @ s)
        tau = dut.get_output_port_actuation().Eval(ctx)
        np.testing.assert_allclose(tau, S @ phi_hat - 2.0 * s, rtol=1e-12, atol=1e-12)
