"""Payload identification (issue 23, item 1): drakeft.payload.

Oracles: the plant's own parameters with the payload's spatial inertia set in
the context (InertialRegressor.parameters, from Drake's SpatialInertia), and
the true payload of a simulated pick-up and swap.
"""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.multibody.tree import RotationalInertia, SpatialInertia

from drakeft.dynamics import InertialRegressor
from drakeft.online.natural import pseudo_inertia
from drakeft.payload.estimator import (
    check_payload,
    payload_from_parameters,
    payload_parameters,
    project_to_cone,
)
from drakeft.payload.simulate import (
    DEFAULT_PAYLOAD,
    PayloadEvent,
    _build,
    payload_metrics,
    simulate_payload,
)

BOX = DEFAULT_PAYLOAD
SECOND = PayloadEvent(2.5, 1.0, [0.03, -0.02, 0.08], [0.002, 0.003, 0.004, 0, 0, 0])


@pytest.fixture(scope="module", params=["panda", "baxter"])
def arm(request):
    model, plant, body = _build(request.param)
    regressor = InertialRegressor(plant)
    context = plant.CreateDefaultContext()
    B = plant.GetBodyByName(regressor.link_names[-1])
    X = plant.CalcRelativeTransform(context, B.body_frame(), body.body_frame())
    return plant, body, regressor, context, (X.rotation().matrix(), X.translation())


def test_payload_parameters_match_the_plant_with_the_payload_in_its_context(arm):
    """phi_p in the last link's frame = the plant's last-link parameters with
    the payload's spatial inertia set, minus those without it."""
    plant, body, regressor, context, X_BF = arm
    n = regressor.num_joints
    base = regressor.parameters(context)[10 * (n - 1) :]
    I = [0.002, 0.003, 0.004, 0.0003, -0.0002, 0.0001]
    c = np.array([0.03, -0.02, 0.08])
    ctx = context.Clone()
    body.SetSpatialInertiaInBodyFrame(
        ctx, SpatialInertia.MakeFromCentralInertia(1.5, c, RotationalInertia(*I))
    )
    with_payload = regressor.parameters(ctx)[10 * (n - 1) :]
    I_c = np.array([[I[0], I[3], I[4]], [I[3], I[1], I[5]], [I[4], I[5], I[2]]])
    phi_p = payload_parameters(1.5, c, I_c, X_BF)
    np.testing.assert_allclose(phi_p, with_payload - base, atol=1e-12)
    m, c2, I2 = payload_from_parameters(phi_p, X_BF)
    assert m == pytest.approx(1.5)
    np.testing.assert_allclose(c2, c, atol=1e-12)
    np.testing.assert_allclose(I2, I_c, atol=1e-12)


def test_projection_on_the_cone():
    rng = np.random.default_rng(0)
    for _ in range(50):
        phi = rng.standard_normal(10)
        out, moved = project_to_cone(phi)
        w = np.linalg.eigvalsh(pseudo_inertia(out))
        assert w[0] >= -1e-12 * max(1.0, abs(w[-1]))
        assert moved == (np.linalg.eigvalsh(pseudo_inertia(phi))[0] < 0)
        # nearest: no random P >= 0 is closer in the Frobenius norm
        P = pseudo_inertia(phi)
        d = np.linalg.norm(pseudo_inertia(out) - P)
        for _ in range(20):
            A = rng.standard_normal((4, 4))
            assert np.linalg.norm(A @ A.T - P) >= d - 1e-12


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"mass": -1.0}, "mass"),
        ({"mass": float("nan")}, "mass"),
        ({"inertia": [0.001, 0.001, 0.01, 0, 0, 0]}, "inertia"),  # 1 + 1 < 10
        ({"inertia": [-0.001, 0.002, 0.002, 0, 0, 0]}, "inertia"),
        ({"com": [0.0, 0.1]}, "com"),
        ({"mass": 0.0}, "inertia"),  # a release carries no inertia
    ],
)
def test_bad_payload_is_one_value_error_naming_the_key(kwargs, key):
    spec = {"mass": 2.0, "com": [0, 0, 0.05], "inertia": [0.003] * 3 + [0] * 3}
    spec.update(kwargs)
    with pytest.raises(ValueError, match=f"payloads\\[0\\]: {key}") as err:
        check_payload(where="payloads[0]", **spec)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("time", [-0.1, 2.0, 5.0])
def test_pick_up_time_outside_the_run_fails_before_the_run(time):
    event = PayloadEvent(time, 2.0, [0, 0, 0.05], [0.003] * 3 + [0] * 3)
    with pytest.raises(ValueError, match=r"payloads\[0\]: time .* outside the run"):
        simulate_payload("baxter", [event], duration=2.0)


@pytest.fixture(scope="module")
def baxter_run():
    return simulate_payload(
        "baxter",
        [PayloadEvent(0.3, *_spec(BOX)), SECOND],
        duration=4.5,
        torque_noise=0.05,
        seed=1,
    )


def _spec(e):
    return e.mass, e.com, e.inertia


def test_pick_up_and_swap_converge_within_2_s_with_torque_noise(baxter_run):
    """Baxter, the shipped excitation, torque noise 0.05 N m: after the pick-up
    of the 2-kg box and after the swap, mass within 2 % and the centre of mass
    within 5 mm within 2 s, and it stays there."""
    metrics = payload_metrics(baxter_run)
    assert len(metrics) == 2
    for m in metrics:
        assert m["time_to_mass_2pct_s"] is not None and m["time_to_mass_2pct_s"] <= 2.0
        assert m["time_to_com_5mm_s"] is not None and m["time_to_com_5mm_s"] <= 2.0
    # the final estimate is the swapped payload, not the box
    mass, com, _ = baxter_run.vendor()
    assert mass == pytest.approx(SECOND.mass, rel=0.02)
    np.testing.assert_allclose(com, SECOND.com, atol=0.005)


def test_estimate_is_physically_consistent_at_every_step(baxter_run):
    """The projected estimate's pseudo-inertia is >= 0 at every sample (to
    rounding), while the raw FT estimate leaves the cone at some."""
    assert baxter_run.min_eigenvalue.min() >= -1e-12
    assert baxter_run.raw_min_eigenvalue.min() < -1e-6


def test_controller_uses_the_estimate(baxter_run):
    """Between 1.5 s and 2.5 s (after re-convergence) the tracking RMSE is
    far below that of the same run whose controller ignores the estimate."""
    blind = simulate_payload(
        "baxter",
        [PayloadEvent(0.3, *_spec(BOX))],
        duration=2.5,
        torque_noise=0.05,
        seed=1,
        use_estimate=False,
    )

    def rmse(run):
        sel = (run.t >= 1.5) & (run.t < 2.5)
        return np.sqrt(np.mean((run.q[sel] - run.q_d[sel]) ** 2))

    assert rmse(baxter_run) < 0.2 * rmse(blind), (rmse(baxter_run), rmse(blind))
