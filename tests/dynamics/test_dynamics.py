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


# ---- joint terms and the momentum form (issue 11) ---------------------------------

from drakeft.dynamics import (  # noqa: E402
    DynamicRegressor,
    JointModel,
    MomentumFilter,
)
from drakeft.excitation import FourierExcitation  # noqa: E402
from drakeft.experiments.dynamic import repo_root  # noqa: E402
from drakeft.systems.friction import set_joint_terms  # noqa: E402

ALL_TERMS = JointModel(
    viscous=True, coulomb=True, offset=True, armature=True, coulomb_velocity=0.05
)


def make_chain_with_joint_terms(num_joints, seed):
    """make_random_chain with an actuator per joint, random damping, rotor
    inertia and gear ratio (so the plant's mass matrix has reflected inertia)."""
    plant, instance = make_random_chain(num_joints, seed, finalize=False)
    rng = np.random.default_rng(seed + 500)
    names = [f"joint{i + 1}" for i in range(num_joints)]
    for name in names:
        plant.AddJointActuator(f"act_{name}", plant.GetJointByName(name, instance))
    set_joint_terms(
        plant,
        names,
        viscous=rng.uniform(0.1, 2.0, num_joints),
        armature=rng.uniform(0.01, 0.5, num_joints),
        gear_ratio=rng.uniform(1.0, 100.0, num_joints),
    )
    plant.Finalize()
    return plant


@pytest.fixture(scope="module", params=CHAIN_CASES, ids=lambda c: f"n{c[0]}")
def chain_with_terms(request):
    plant = make_chain_with_joint_terms(*request.param)
    return plant, DynamicRegressor(DUT(plant), ALL_TERMS)


def _terms_phi(plant, dut, seed):
    rng = np.random.default_rng(seed)
    n = dut.num_joints
    fc, fo = rng.uniform(0.1, 1.0, n), rng.uniform(-0.5, 0.5, n)
    return dut.parameters(plant.CreateDefaultContext(), coulomb=fc, offset=fo), fc, fo


def _check_momentum(plant, dut, seed):
    """Y_p Phi = (M + I_a) v from CalcMassMatrix (reflected inertia included);
    Y_c Phi = C^T v - g - f(v) with C the AutoDiffXd Christoffel oracle, and
    = Mdot v - (C v + g) - f(v) with CalcBiasTerm for C v (two oracles)."""
    oracle = ChristoffelOracle(plant)
    context = plant.CreateDefaultContext()
    phi, fc, fo = _terms_phi(plant, dut, seed)
    fv = dut.parameters(context)[dut.term_indices("viscous")]
    vs = dut.joint_model.coulomb_velocity
    Q, V, _, _, _ = _samples(dut, seed)
    worst = np.zeros(3)
    for q, v in zip(Q, V, strict=True):
        Yp, Yc = dut.momentum(q, v)
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        p = plant.CalcMassMatrix(context) @ v
        _, C, Mdot, g = oracle(q, v)
        f = fv * v + fc * np.tanh(v / vs) + fo
        expected = C.T @ v - g - f
        bias = Mdot @ v - plant.CalcBiasTerm(context) - g - f
        worst = np.maximum(
            worst,
            [
                _relative(Yp @ phi - p, p),
                _relative(Yc @ phi - expected, expected),
                _relative(Yc @ phi - bias, bias),
            ],
        )
    assert np.all(worst < 1e-9), worst
    return worst


def test_baxter_momentum_form(baxter):
    plant, regressor = baxter
    dut = DynamicRegressor(regressor, ALL_TERMS)
    _check_momentum(plant, dut, seed=21)
    # without joint terms the momentum is M v exactly (one complex-step call)
    dut = DynamicRegressor(regressor)
    phi = dut.parameters(plant.CreateDefaultContext())
    context = plant.CreateDefaultContext()
    Q, V, _, _, _ = _samples(dut, 22)
    for q, v in zip(Q[:10], V[:10], strict=True):
        plant.SetPositions(context, q)
        np.testing.assert_allclose(
            dut.momentum(q, v)[0] @ phi,
            plant.CalcMassMatrix(context) @ v,
            rtol=0,
            atol=1e-13,
        )


def test_random_chain_momentum_form(chain_with_terms):
    _check_momentum(*chain_with_terms, seed=23)


def test_random_chain_acceleration_form_with_joint_terms(chain_with_terms):
    """Y Phi = CalcInverseDynamics (with the damping force element and the
    reflected inertia) + gravity + Coulomb + offset."""
    plant, dut = chain_with_terms
    context = plant.CreateDefaultContext()
    phi, fc, fo = _terms_phi(plant, dut, 24)
    vs = dut.joint_model.coulomb_velocity
    Q, V, A, _, _ = _samples(dut, 24)
    Y = dut.regressor_batch(Q, V, A)
    worst = 0.0
    for q, v, a, y in zip(Q, V, A, Y, strict=True):
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        forces = MultibodyForces(plant)
        plant.CalcForceElementsContribution(context, forces)  # gravity, damping
        tau = plant.CalcInverseDynamics(context, a, forces)
        tau += fc * np.tanh(v / vs) + fo
        np.testing.assert_array_equal(y, dut.regressor(q, v, a))
        worst = max(worst, _relative(y @ phi - tau, tau))
    assert worst < 1e-9


def test_joint_parameters_come_from_the_plant():
    plant = make_chain_with_joint_terms(3, 31)
    dut = DynamicRegressor(DUT(plant), ALL_TERMS)
    context = plant.CreateDefaultContext()
    phi = dut.parameters(context, coulomb=[1.0, 2.0, 3.0])
    for i, joint in enumerate(dut.inertial.joints):
        act = plant.get_joint_actuator(plant.GetJointActuatorIndices()[i])
        assert act.joint().index() == joint.index()
        assert phi[dut.term_indices("viscous")[i]] == joint.default_damping()
        np.testing.assert_allclose(
            phi[dut.term_indices("armature")[i]],
            act.default_rotor_inertia() * act.default_gear_ratio() ** 2,
            rtol=1e-14,
        )
    np.testing.assert_array_equal(phi[dut.term_indices("coulomb")], [1, 2, 3])
    np.testing.assert_array_equal(phi[dut.term_indices("offset")], 0)
    assert dut.parameter_names[-1] == "Ia(joint3)"
    assert dut.parameter_names[30] == "fv(joint1)"


def test_baxter_base_counts_with_joint_terms(baxter):
    """43 inertial + 7 viscous + 7 Coulomb = 57; + armature: 62, not 64: the
    reflected inertias of s0 and s1 only ever multiply qddot_1 and qddot_2 in
    their own rows, exactly as the links' inertias about those axes do, so they
    join the combined base parameters of Izz(left_upper_shoulder) and
    Izz(left_lower_shoulder)."""
    _, regressor = baxter
    counts = {}
    for key, jm in {
        "inertial": JointModel(),
        "friction": JointModel(viscous=True, coulomb=True, coulomb_velocity=0.05),
        "armature": JointModel(armature=True),
        "friction+armature": JointModel(
            viscous=True, coulomb=True, armature=True, coulomb_velocity=0.05
        ),
        "all": ALL_TERMS,
    }.items():
        dut = DynamicRegressor(regressor, jm)
        base = BaseParameters.from_regressor(dut)
        counts[key] = base.num_base
        if jm.armature:
            ia = dut.term_indices("armature")
            cls = [base.classification[k] for k in ia]
            assert cls == [COMBINED] * 2 + [ALONE] * 5
            assert base.names[-2].endswith("+ Ia(left_s0)") or any(
                n.endswith("+ Ia(left_s0)") for n in base.names
            )
    assert counts == {
        "inertial": 43,
        "friction": 57,
        "armature": 48,
        "friction+armature": 62,
        "all": 69,
    }


def test_unexcited_joint_terms_are_unidentifiable_not_nan(baxter):
    """On data where joint w2 never moves its friction and armature columns are
    zero: unidentifiable. Where e1 never reverses, sign-Coulomb equals the
    offset column: neither is identifiable alone, only fc + fo is (one combined
    base parameter). No NaN anywhere."""
    plant, regressor = baxter
    jm = JointModel(viscous=True, coulomb=True, offset=True, armature=True)
    dut = DynamicRegressor(regressor, jm)
    Q, V, A = dut.sample_states(200, seed=5)
    V[:, 6] = 0.0
    A[:, 6] = 0.0
    V[:, 3] = np.abs(V[:, 3]) + 0.1  # e1 never reverses
    W = dut.regressor_batch(Q, V, A).reshape(-1, dut.num_parameters)
    base = BaseParameters(W, dut.parameter_names)
    names = dut.parameter_names
    k = {t: dut.term_indices(t) for t in jm.terms}
    for t in ("viscous", "coulomb", "armature"):
        assert base.classification[k[t][6]] == UNIDENTIFIABLE, names[k[t][6]]
    assert base.classification[k["coulomb"][3]] == COMBINED
    assert base.classification[k["offset"][3]] == COMBINED
    assert "fc(left_e1) + fo(left_e1)" in base.names
    phi_r = base.project(dut.parameters(plant.CreateDefaultContext()))
    assert np.all(np.isfinite(phi_r)) and np.all(np.isfinite(base.reduce(W)))


# ---- the filtered momentum form --------------------------------------------------


def _exact_samples(plant, dut, phi_terms, h, duration):
    """(Q, V, Tau) at t_k = k h on the paper's excitation, with Tau[k] the mean
    torque over [t_k, t_k+1) (5-point Gauss-Legendre of the plant's inverse
    dynamics): the exact impulse a zero-order-hold torque would deliver."""
    excitation = FourierExcitation.load(
        repo_root() / "diagrams" / "dynamic_excitation.yaml"
    )
    context = plant.CreateDefaultContext()
    fc, fo, vs = phi_terms
    nodes, weights = np.polynomial.legendre.leggauss(5)

    def tau(t):
        q, v, a = excitation.evaluate(t)
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        forces = MultibodyForces(plant)
        plant.CalcForceElementsContribution(context, forces)
        return plant.CalcInverseDynamics(context, a, forces) + fc * np.tanh(v / vs) + fo

    t = np.arange(round(duration / h) + 1) * h
    Q = np.array([excitation.evaluate(s)[0] for s in t])
    V = np.array([excitation.evaluate(s)[1] for s in t])
    Tau = np.array(
        [
            sum(
                w * tau(s + 0.5 * h * (1 + x))
                for x, w in zip(nodes, weights, strict=True)
            )
            / 2
            for s in t
        ]
    )
    return Q, V, Tau


@pytest.fixture(scope="module")
def baxter_with_terms():
    plant = MultibodyPlant(0.0)
    models.add_baxter(plant)
    names = [
        plant.get_joint_actuator(a).joint().name()
        for a in plant.GetJointActuatorIndices()
    ]
    set_joint_terms(
        plant,
        names,
        viscous=np.linspace(0.05, 1.0, 7),
        armature=np.linspace(0.05, 0.005, 7),
    )
    plant.Finalize()
    dut = DynamicRegressor(DUT(plant), ALL_TERMS)
    fc, fo = np.linspace(0.5, 0.05, 7), np.linspace(-0.2, 0.2, 7)
    phi = dut.parameters(plant.CreateDefaultContext(), coulomb=fc, offset=fo)
    return plant, dut, phi, (fc, fo, ALL_TERMS.coulomb_velocity)


def test_filtered_residual_is_third_order(baxter_with_terms):
    """|tau_f - S_f Phi| / max |tau_f| on exact trajectories with every joint
    term, at 1, 2 and 4 kHz: <= 1e-6 at 1 kHz, and each halving of h divides it
    by ~8 (the Adams-Moulton 3 rule of MomentumFilter)."""
    plant, dut, phi, terms = baxter_with_terms
    base = BaseParameters.from_regressor(dut)
    phi_r = base.project(phi)
    residual = []
    for h in (1e-3, 5e-4, 2.5e-4):
        Q, V, Tau = _exact_samples(plant, dut, terms, h, 3.0)
        f = MomentumFilter(dut, base, time_constant=0.02, time_step=h)
        Sf, tf = f.run(Q, V, Tau)
        residual.append(np.abs(tf - Sf @ phi_r).max() / np.abs(tf).max())
    order = np.log2(np.array(residual[:-1]) / residual[1:])
    assert residual[0] <= 1e-6, residual
    assert np.all((order > 2.7) & (order < 3.3)), (residual, order)


def test_filtered_step_matches_the_recursion(baxter_with_terms):
    """MomentumFilter.step against the documented recursion written out in
    numpy from DynamicRegressor.momentum; the first sample only anchors."""
    plant, dut, phi, terms = baxter_with_terms
    h, tc = 1e-3, 0.01
    a = np.exp(-h / tc)
    Q, V, Tau = _exact_samples(plant, dut, terms, h, 0.05)
    Tau = Tau + np.random.default_rng(0).standard_normal(Tau.shape)  # any torque
    dut_f = MomentumFilter(dut, time_constant=tc, time_step=h)
    Sf, tf = dut_f.run(Q, V, Tau)
    S = np.zeros((7, dut.num_parameters))
    t = np.zeros(7)
    Yp0, Yc0 = dut.momentum(Q[0], V[0])
    Ycm = None
    np.testing.assert_array_equal(Sf[0], 0)
    for k in range(1, len(Q)):
        Yp, Yc = dut.momentum(Q[k], V[k])
        if k == 1:  # trapezoid
            integral = h / 2 * (Yc + Yc0)
        else:  # Adams-Moulton 3
            integral = h / 12 * (5 * Yc + 8 * Yc0 - Ycm)
        S = a * S + (1 - a) / h * ((Yp - Yp0) - integral)
        t = a * t + (1 - a) * Tau[k - 1]
        Yp0, Yc0, Ycm = Yp, Yc, Yc0
        np.testing.assert_allclose(Sf[k], S, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(tf[k], t, rtol=1e-14, atol=1e-14)


def test_filtered_bad_sample_is_skipped_consistently(baxter_with_terms):
    """A NaN sample is counted; S_f Phi - tau_f keeps its bound afterwards."""
    plant, dut, phi, terms = baxter_with_terms
    h = 1e-3
    Q, V, Tau = _exact_samples(plant, dut, terms, h, 1.0)
    f = MomentumFilter(dut, time_constant=0.02, time_step=h)
    state = f.initial_state()
    prev = np.zeros(7)
    worst = 0.0
    for k in range(len(Q)):
        q = Q[k].copy()
        if k == 400:
            q[2] = np.nan
        code = f.step(state, q, V[k], prev)
        assert code == (1 if k == 400 else 0)
        prev = Tau[k]
        assert np.all(np.isfinite(state))
        worst = max(worst, np.abs(f.torque(state) - f.regressor(state) @ phi).max())
    assert f.rejected(state) == 1
    assert worst < 1e-4


def test_joint_model_and_filter_bad_input(baxter):
    _, regressor = baxter
    with pytest.raises(ValueError, match="coulomb_velocity"):
        JointModel(coulomb=True, coulomb_velocity=-1.0)
    with pytest.raises(ValueError, match="InertialRegressor"):
        DynamicRegressor("x")
    dut = DynamicRegressor(regressor, ALL_TERMS)
    with pytest.raises(ValueError, match="not in the model"):
        DynamicRegressor(regressor).term_indices("viscous")
    with pytest.raises(ValueError, match="time_constant must be >= 2 time_steps"):
        MomentumFilter(dut, time_constant=1.5e-3, time_step=1e-3)
    with pytest.raises(ValueError, match="time_step"):
        MomentumFilter(dut, time_constant=1.0, time_step=0.0)
    with pytest.raises(ValueError, match="standard parameters"):
        MomentumFilter(
            dut,
            BaseParameters.from_regressor(regressor),
            time_constant=0.1,
            time_step=1e-3,
        )
    with pytest.raises(ValueError, match="v must be finite"):
        dut.momentum(np.zeros(7), np.full(7, np.inf))
    with pytest.raises(ValueError, match="shape"):
        dut.regressor(np.zeros(6), np.zeros(7), np.zeros(7))
    with pytest.raises(ValueError, match="coulomb must be"):
        dut.parameters(regressor.plant.CreateDefaultContext(), coulomb=[1.0])


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_registered_robot_momentum_form(name):
    """The momentum form on other arms (drakeft.robots), against the same oracles."""
    from drakeft.robots import load_robot

    robot = load_robot(name)
    _check_momentum(robot.plant, DynamicRegressor(robot.regressor, ALL_TERMS), 7)
