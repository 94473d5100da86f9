"""InertialRegressor and BaseParameters against MultibodyPlant oracles.

Oracles: CalcInverseDynamics (with gravity added back from
CalcGravityGeneralizedForces), CalcMassMatrix, and the Christoffel symbols of M
obtained by differentiating CalcMassMatrix with AutoDiffXd (so C and Mdot are
exact up to round-off, not finite differences).
"""

import numpy as np
import pytest
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    BallRpyJoint,
    FixedOffsetFrame,
    MultibodyForces,
    PlanarJoint,
    PrismaticJoint,
    RevoluteJoint,
    RotationalInertia,
    SpatialInertia,
    WeldJoint,
)

from drakeft import models
from drakeft.dynamics import ALONE, COMBINED, UNIDENTIFIABLE, BaseParameters
from drakeft.dynamics import InertialRegressor as DUT
from drakeft.kinematics import BAXTER_DH

NUM_SAMPLES = 100
CHAIN_CASES = [  # (num_joints, seed): 1 to 8 joints, mixed revolute/prismatic
    (1, 11),
    (2, 12),
    (3, 13),
    (4, 14),
    (5, 15),
    (6, 16),
    (7, 17),
    (8, 18),
]


# ---- models ------------------------------------------------------------------------


def _random_rotation(rng):
    q = rng.standard_normal(4)
    return RotationMatrix(Quaternion(q / np.linalg.norm(q)))


def _random_pose(rng, scale=0.3):
    return RigidTransform(_random_rotation(rng), scale * rng.uniform(-1, 1, 3))


def _random_spatial_inertia(rng):
    """A physically valid M_BBo_B: random mass, COM and rotated central inertia."""
    mass = rng.uniform(0.2, 5.0)
    second_moments = mass * rng.uniform(0.001, 0.05, 3)  # sum m x^2 etc. > 0
    principal = second_moments.sum() - second_moments  # triangle inequality holds
    R = _random_rotation(rng).matrix()
    I = R @ np.diag(principal) @ R.T
    I_Bcm = RotationalInertia(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])
    return SpatialInertia.MakeFromCentralInertia(mass, rng.uniform(-0.2, 0.2, 3), I_Bcm)


def make_random_chain(num_joints, seed, plant=None, finalize=True):
    """A fixed-base serial chain with random axes, joint offsets and inertias.

    Joint kinds alternate randomly between revolute and prismatic (at least one of
    each for >= 2 joints); joint frames are offset on both sides; an extra body is
    welded to a random moving body and the next joint (if any) hangs from it; a
    massive body welded to the world carries the first joint. Gravity points in a
    random direction.
    """
    rng = np.random.default_rng(seed)
    if plant is None:
        plant = MultibodyPlant(0.0)
        plant.mutable_gravity_field().set_gravity_vector(
            9.81 * _random_rotation(rng).col(2)
        )
    instance = plant.AddModelInstance(f"chain_{seed}")
    base = plant.AddRigidBody("base", instance, _random_spatial_inertia(rng))
    plant.WeldFrames(plant.world_frame(), base.body_frame(), _random_pose(rng))
    kinds = rng.integers(0, 2, num_joints)
    if num_joints >= 2:
        kinds[rng.choice(num_joints, 2, replace=False)] = [0, 1]
    welded_at = int(rng.integers(0, num_joints))
    parent = base
    for i in range(num_joints):
        body = plant.AddRigidBody(
            f"link{i + 1}", instance, _random_spatial_inertia(rng)
        )
        F = plant.AddFrame(
            FixedOffsetFrame(f"F{i}", parent.body_frame(), _random_pose(rng))
        )
        M = plant.AddFrame(
            FixedOffsetFrame(f"M{i}", body.body_frame(), _random_pose(rng))
        )
        axis = rng.standard_normal(3)
        axis /= np.linalg.norm(axis)
        if kinds[i] == 0:
            plant.AddJoint(RevoluteJoint(f"joint{i + 1}", F, M, axis))
        else:
            plant.AddJoint(PrismaticJoint(f"joint{i + 1}", F, M, axis))
        parent = body
        if i == welded_at:
            extra = plant.AddRigidBody(
                f"extra{i + 1}", instance, _random_spatial_inertia(rng)
            )
            plant.AddJoint(
                WeldJoint(
                    f"weld{i + 1}",
                    body.body_frame(),
                    extra.body_frame(),
                    _random_pose(rng),
                )
            )
            parent = extra
    if finalize:
        plant.Finalize()
    return plant, instance


@pytest.fixture(scope="module")
def baxter():
    plant = models.make_baxter_plant()
    return plant, DUT(plant)


@pytest.fixture(scope="module")
def baxter_base(baxter):
    return BaseParameters.from_regressor(baxter[1], num_samples=100, seed=0)


@pytest.fixture(scope="module", params=CHAIN_CASES, ids=lambda c: f"n{c[0]}")
def chain(request):
    plant, _ = make_random_chain(*request.param)
    return plant, DUT(plant)


# ---- oracles -----------------------------------------------------------------------


def inverse_dynamics_with_gravity(plant, context, q, v, vdot):
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)
    tau = plant.CalcInverseDynamics(context, vdot, MultibodyForces(plant))
    # CalcInverseDynamics leaves gravity out; tau_g = -g(q).
    return tau - plant.CalcGravityGeneralizedForces(context)


class ChristoffelOracle:
    """M, g, Christoffel C(q, v) and Mdot from the plant (AutoDiffXd on M(q))."""

    def __init__(self, plant):
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.plant_ad = plant.ToAutoDiffXd()
        self.context_ad = self.plant_ad.CreateDefaultContext()

    def __call__(self, q, v):
        n = q.size
        self.plant_ad.SetPositions(self.context_ad, InitializeAutoDiff(q).ravel())
        M_ad = self.plant_ad.CalcMassMatrix(self.context_ad)
        M = np.array([[x.value() for x in row] for row in M_ad])
        dM = np.array([[x.derivatives() for x in row] for row in M_ad])  # [i,j,k]
        assert dM.shape == (n, n, n)
        # Gamma_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2; C_ij = Gamma_ijk v_k
        gamma = 0.5 * (dM + dM.transpose(0, 2, 1) - dM.transpose(2, 0, 1))
        self.plant.SetPositions(self.context, q)
        g = -self.plant.CalcGravityGeneralizedForces(self.context)
        return M, gamma @ v, dM @ v, g


def _samples(dut, seed):
    Q, V, A = dut.sample_states(NUM_SAMPLES, seed)
    rng = np.random.default_rng(seed + 1000)
    Vr = rng.standard_normal(Q.shape)
    Ar = rng.standard_normal(Q.shape)
    return Q, V, A, Vr, Ar


def _relative(err, ref):
    return np.linalg.norm(err) / max(np.linalg.norm(ref), 1e-300)


# ---- the regressor against inverse dynamics -----------------------------------------


def _check_inverse_dynamics(plant, dut, seed):
    context = plant.CreateDefaultContext()
    phi = dut.parameters(context)
    Q, V, A, _, _ = _samples(dut, seed)
    worst = 0.0
    for q, v, a in zip(Q, V, A, strict=True):
        tau = inverse_dynamics_with_gravity(plant, context, q, v, a)
        worst = max(worst, _relative(dut.regressor(q, v, a) @ phi - tau, tau))
    assert worst < 1e-9
    return worst


def test_baxter_matches_inverse_dynamics(baxter):
    plant, dut = baxter
    assert dut.num_joints == 7 and dut.num_parameters == 70
    assert dut.joint_names == models.BAXTER_JOINTS
    assert dut.lumped_body_names[-1] == ("left_wrist", "left_hand")
    _check_inverse_dynamics(plant, dut, seed=1)


def test_random_chain_matches_inverse_dynamics(chain):
    plant, dut = chain
    assert dut.num_joints == plant.num_positions()
    assert any(len(g) == 2 for g in dut.lumped_body_names)  # the welded extra body
    _check_inverse_dynamics(plant, dut, seed=2)


def test_baxter_parameters_lump_the_hand(baxter):
    plant, dut = baxter
    phi = dut.parameters(plant.CreateDefaultContext())
    names = dut.parameter_names
    assert names[:3] == ("m(left_upper_shoulder)", "m*cx(left_upper_shoulder)",
                         "m*cy(left_upper_shoulder)")  # fmt: skip
    m = dict(zip(names, phi, strict=True))
    assert m["m(left_wrist)"] == pytest.approx(0.35093 + 0.19125, abs=1e-12)
    assert m["m(left_upper_shoulder)"] == pytest.approx(5.70044, abs=1e-12)
    # first moment about the body origin: m * com
    assert m["m*cz(left_upper_shoulder)"] == pytest.approx(5.70044 * 0.19127, abs=1e-12)


def test_parameters_follow_the_context(baxter):
    plant, dut = baxter
    context = plant.CreateDefaultContext()
    phi0 = dut.parameters(context)
    body = plant.GetBodyByName("left_upper_elbow")
    M_new = SpatialInertia.MakeFromCentralInertia(
        7.0, [0.01, -0.02, 0.1], RotationalInertia(0.05, 0.06, 0.03)
    )
    body.SetSpatialInertiaInBodyFrame(context, M_new)
    phi1 = dut.parameters(context)
    k = dut.link_names.index("left_upper_elbow")
    changed = np.flatnonzero(phi1 != phi0)
    assert set(changed) <= set(range(10 * k, 10 * k + 10)) and changed.size >= 7
    assert phi1[10 * k] == 7.0
    Q, V, A = dut.sample_states(5, seed=3)
    for q, v, a in zip(Q, V, A, strict=True):
        tau = inverse_dynamics_with_gravity(plant, context, q, v, a)
        np.testing.assert_allclose(dut.regressor(q, v, a) @ phi1, tau, rtol=1e-9)


def test_model_instance_selects_one_chain():
    plant = MultibodyPlant(0.0)
    baxter_instance = models.add_baxter(plant)
    make_random_chain(3, seed=5, plant=plant, finalize=False)
    plant.Finalize()
    dut = DUT(plant, baxter_instance)
    assert dut.joint_names == models.BAXTER_JOINTS
    context = plant.CreateDefaultContext()
    phi = dut.parameters(context)
    rng = np.random.default_rng(6)
    iq, iv = dut.position_indices, dut.velocity_indices
    for _ in range(5):
        q = rng.uniform(-1, 1, plant.num_positions())
        v = rng.standard_normal(plant.num_velocities())
        a = rng.standard_normal(plant.num_velocities())
        tau = inverse_dynamics_with_gravity(plant, context, q, v, a)
        np.testing.assert_allclose(
            dut.regressor(q[iq], v[iv], a[iv]) @ phi, tau[iv], rtol=1e-9
        )
    with pytest.raises(ValueError, match="serial chain"):
        DUT(plant)  # the whole plant is two chains


# ---- Slotine-Li ----------------------------------------------------------------------


def _check_slotine_li(plant, dut, seed):
    oracle = ChristoffelOracle(plant)
    phi = dut.parameters(plant.CreateDefaultContext())
    Q, V, A, Vr, Ar = _samples(dut, seed)
    n = dut.num_joints
    worst_rel, worst_skew = 0.0, 0.0
    for q, v, a, vr, ar in zip(Q, V, A, Vr, Ar, strict=True):
        np.testing.assert_array_equal(
            dut.slotine_li(q, v, v, a), dut.regressor(q, v, a)
        )
        M, C, Mdot, g = oracle(q, v)
        expected = M @ ar + C @ vr + g
        err = dut.slotine_li(q, v, vr, ar) @ phi - expected
        worst_rel = max(worst_rel, _relative(err, expected))
        # The regressor's own C(q, v): column j is S_r(q, v, e_j, 0) Phi - g.
        g_dut = dut.slotine_li(q, v, np.zeros(n), np.zeros(n)) @ phi
        C_dut = np.column_stack(
            [dut.slotine_li(q, v, e, np.zeros(n)) @ phi - g_dut for e in np.eye(n)]
        )
        N = Mdot - 2.0 * C_dut
        worst_skew = max(
            worst_skew, np.abs(N + N.T).max() / max(1.0, np.abs(Mdot).max())
        )
    assert worst_rel < 1e-9
    assert worst_skew < 1e-8
    return worst_rel, worst_skew


def test_baxter_slotine_li(baxter):
    _check_slotine_li(*baxter, seed=4)


def test_random_chain_slotine_li(chain):
    _check_slotine_li(*chain, seed=5)


def test_batches_equal_single_calls(baxter):
    _, dut = baxter
    Q, V, A, Vr, Ar = _samples(dut, seed=6)
    S = dut.regressor_batch(Q, V, A)
    Sr = dut.slotine_li_batch(Q, V, Vr, Ar)
    assert S.shape == Sr.shape == (NUM_SAMPLES, 7, 70)
    for k in range(NUM_SAMPLES):
        np.testing.assert_array_equal(S[k], dut.regressor(Q[k], V[k], A[k]))
        np.testing.assert_array_equal(Sr[k], dut.slotine_li(Q[k], V[k], Vr[k], Ar[k]))
    out = np.empty((7, 70))
    res = dut.slotine_li_unchecked(Q[0], V[0], Vr[0], Ar[0], out=out)
    assert res is out
    np.testing.assert_array_equal(out, Sr[0])


# ---- base parameters ----------------------------------------------------------------


def _check_remark_4(plant, dut, base, seed):
    phi = dut.parameters(plant.CreateDefaultContext())
    Q, V, A, Vr, Ar = _samples(dut, seed)
    for S in (dut.regressor_batch(Q, V, A), dut.slotine_li_batch(Q, V, Vr, Ar)):
        tau = S @ phi
        tau_r = base.reduce(S) @ base.project(phi)
        assert _relative(tau_r - tau, tau) < 1e-10
        # single-sample form too
        np.testing.assert_allclose(base.reduce(S[0]) @ base.project(phi), tau[0],
                                   rtol=1e-10, atol=1e-10)  # fmt: skip


def test_baxter_has_43_base_parameters(baxter, baxter_base):
    plant, dut = baxter
    base = baxter_base
    assert base.num_base == 43
    assert base.num_alone + base.num_combined == 43
    assert len(base.names) == 43 and len(set(base.names)) == 43
    counts = {
        c: base.classification.count(c) for c in (UNIDENTIFIABLE, ALONE, COMBINED)
    }
    assert counts[ALONE] == base.num_alone
    assert sum(counts.values()) == 70
    # joint 1 turns about gravity: link 1 only shows its inertia about that axis
    link1 = base.classification[:10]
    assert link1.count(UNIDENTIFIABLE) == 9
    _check_remark_4(plant, dut, base, seed=7)


def test_baxter_in_dh_frames_splits_22_plus_21():
    """The paper's split (22 alone + 21 combinations) belongs to DH link frames.

    The base structure depends on the kinematics and the choice of link frames
    only, so generic inertias do: the same arm with modified-DH body frames gives
    the paper's 22 + 21, while the URDF's frames give another split of the same 43.
    """
    rng = np.random.default_rng(3)
    plant = MultibodyPlant(0.0)
    inertias = []
    for _ in range(7):
        x = rng.uniform(0.01, 0.05, 3)
        R = _random_rotation(rng).matrix()
        inertias.append(R @ np.diag(x.sum() - x) @ R.T)
    models.add_dh_chain(plant, BAXTER_DH, rng.uniform(1, 5, 7),
                        rng.uniform(-0.1, 0.1, (7, 3)), inertias)  # fmt: skip
    plant.Finalize()
    dut = BaseParameters.from_regressor(DUT(plant), num_samples=100, seed=0)
    assert (dut.num_base, dut.num_alone, dut.num_combined) == (43, 22, 21)


def test_base_selection_is_deterministic(baxter, baxter_base):
    _, dut = baxter
    again = BaseParameters.from_regressor(dut, num_samples=100, seed=0)
    other_data = BaseParameters.from_regressor(dut, num_samples=60, seed=99)
    for b in (again, other_data):
        np.testing.assert_array_equal(b.column_indices, baxter_base.column_indices)
        np.testing.assert_array_equal(
            b.dependent_indices, baxter_base.dependent_indices
        )
        assert b.classification == baxter_base.classification
        np.testing.assert_allclose(b.beta, baxter_base.beta, atol=1e-9)
    assert again.names == baxter_base.names


def test_from_information_matches_from_regressor(baxter, baxter_base):
    plant, dut = baxter
    Q, V, A = dut.sample_states(200, seed=8)
    S = dut.regressor_batch(Q, V, A)
    U = np.einsum("kij,kil->jl", S, S)  # eq. 13 accumulated over samples
    dut_base = BaseParameters.from_information(U, dut.parameter_names)
    np.testing.assert_array_equal(dut_base.column_indices, baxter_base.column_indices)
    assert dut_base.classification == baxter_base.classification
    np.testing.assert_allclose(dut_base.beta, baxter_base.beta, atol=1e-6)
    _check_remark_4(plant, dut, dut_base, seed=9)


def test_classification_against_the_null_space(baxter_base, baxter):
    """Alone <=> zero row of the null-space basis Y2 of eq. 14; unidentifiable <=>
    zero column; checked on fresh data with numpy's own rank decision."""
    _, dut = baxter
    Q, V, A = dut.sample_states(150, seed=10)
    W = dut.regressor_batch(Q, V, A).reshape(-1, 70)
    _, s, Vt = np.linalg.svd(W)
    rank = np.linalg.matrix_rank(W)
    assert rank == baxter_base.num_base
    Y2 = Vt[rank:].T
    row = np.linalg.norm(Y2, axis=1)
    cls = np.array(baxter_base.classification)
    assert row[cls == ALONE].max() < 1e-8
    assert row[cls != ALONE].min() > 1e-3
    col = np.linalg.norm(W, axis=0)
    assert col[cls == UNIDENTIFIABLE].max() < 1e-12 * col.max()
    assert col[cls != UNIDENTIFIABLE].min() > 1e-6 * col.max()


def test_random_chain_base_count_is_the_rank_and_remark_4(chain):
    plant, dut = chain
    base = BaseParameters.from_regressor(dut, num_samples=60, seed=1)
    Q, V, A = dut.sample_states(80, seed=12)
    W = dut.regressor_batch(Q, V, A).reshape(-1, dut.num_parameters)
    assert base.num_base == np.linalg.matrix_rank(W)
    assert base.num_base < dut.num_parameters
    _check_remark_4(plant, dut, base, seed=13)


def test_base_names_show_the_combinations(baxter_base):
    combined = baxter_base.names[baxter_base.num_alone :]
    assert all((" + " in n) or (" - " in n) for n in combined)
    alone = baxter_base.names[: baxter_base.num_alone]
    assert not any((" + " in n) or (" - " in n) for n in alone)
    # a mass regrouped onto the previous link's first moment, with d3 = 0.36442 m
    assert any("0.36442*m(left_lower_elbow)" in n for n in combined)


# ---- bad input -----------------------------------------------------------------------


def test_bad_shapes_and_values(baxter, baxter_base):
    _, dut = baxter
    z = np.zeros(7)
    for args, name in [
        ((np.zeros(6), z, z), "q"),
        ((z, np.zeros((7, 1)), z), "v"),
        ((z, z, np.zeros(8)), "vdot"),
    ]:
        with pytest.raises(ValueError, match=f"^{name} must have shape"):
            dut.regressor(*args)
    bad = z.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="^v_r must be finite"):
        dut.slotine_li(z, z, bad, z)
    bad[3] = np.inf
    with pytest.raises(ValueError, match="^q must be finite"):
        dut.regressor(bad, z, z)
    with pytest.raises(ValueError, match="vdot_r must have shape"):
        dut.slotine_li(z, z, z, z[:3])
    with pytest.raises(ValueError, match="numeric"):
        dut.regressor(["a"] * 7, z, z)
    Z = np.zeros((4, 7))
    with pytest.raises(ValueError, match=r"^Vdot must have shape \(4, 7\)"):
        dut.regressor_batch(Z, Z, np.zeros((3, 7)))
    with pytest.raises(ValueError, match=r"^Q must have shape \(K, 7\)"):
        dut.slotine_li_batch(z, Z, Z, Z)
    badZ = Z.copy()
    badZ[2, 5] = np.nan
    with pytest.raises(ValueError, match=r"^Vr must be finite.*\(2, 5\)"):
        dut.slotine_li_batch(Z, Z, badZ, Z)
    with pytest.raises(ValueError, match="S must have 70 columns"):
        baxter_base.reduce(np.zeros((7, 69)))
    with pytest.raises(ValueError, match="Phi must have 70 entries"):
        baxter_base.project(np.zeros(43))
    with pytest.raises(ValueError, match="num_samples"):
        BaseParameters.from_regressor(dut, num_samples=0)
    with pytest.raises(ValueError, match="U must be square"):
        BaseParameters.from_information(np.zeros((70, 69)))


def test_bad_plants():
    with pytest.raises(ValueError, match="MultibodyPlant"):
        DUT("plant")
    plant, _ = make_random_chain(3, seed=20, finalize=False)
    with pytest.raises(ValueError, match="finalized"):
        DUT(plant)

    M = SpatialInertia.SolidSphereWithMass(1.0, 0.1)
    plant = MultibodyPlant(0.0)
    a = plant.AddRigidBody("a", M)
    b = plant.AddRigidBody("b", M)
    plant.AddJoint(RevoluteJoint("ja", plant.world_frame(), a.body_frame(), [0, 0, 1]))
    plant.AddJoint(RevoluteJoint("jb", plant.world_frame(), b.body_frame(), [0, 0, 1]))
    plant.Finalize()
    with pytest.raises(ValueError, match="not a serial chain"):
        DUT(plant)

    for make_joint in (
        lambda p, body: BallRpyJoint("ball", p.world_frame(), body.body_frame()),
        lambda p, body: PlanarJoint("planar", p.world_frame(), body.body_frame()),
    ):
        plant = MultibodyPlant(0.0)
        body = plant.AddRigidBody("a", M)
        plant.AddJoint(make_joint(plant, body))
        plant.Finalize()
        with pytest.raises(ValueError, match="only revolute and prismatic"):
            DUT(plant)

    plant = MultibodyPlant(0.0)
    plant.AddRigidBody("free", M)
    plant.Finalize()
    with pytest.raises(ValueError, match="not fixed-base"):
        DUT(plant)
