"""drakeft.kernels.natural's parameters_into and pseudo_inertia_check against
numpy (drakeft.online.natural.phi_from_pseudo_inertia, numpy.linalg.eigvalsh
and numpy.linalg.cholesky)."""

import numpy as np

from drakeft.kernels.natural import parameters_into, pseudo_inertia_check
from drakeft.online.natural import phi_from_pseudo_inertia


def _spd(rng, n, cond):
    out = np.empty((n, 4, 4))
    for i in range(n):
        Q, _ = np.linalg.qr(rng.standard_normal((4, 4)))
        out[i] = Q @ np.diag(np.geomspace(1.0, 1.0 / cond, 4)) @ Q.T
    return out


def test_parameters_into_is_the_numpy_map():
    rng = np.random.default_rng(0)
    P = _spd(rng, 7, 1e3)
    out = np.empty((7, 10))
    parameters_into(P, out)
    np.testing.assert_allclose(out, phi_from_pseudo_inertia(P), rtol=0, atol=1e-15)


def test_check_finds_the_smallest_eigenvalue_and_the_indefinite_links():
    rng = np.random.default_rng(1)
    P = _spd(rng, 7, 1e6)
    work = np.zeros((4, 4, 4))
    lam, bad = pseudo_inertia_check(P, work)
    assert bad == 0
    assert lam == np.float64(lam)
    np.testing.assert_allclose(lam, np.linalg.eigvalsh(P)[:, 0].min(), rtol=1e-8)
    Q = P.copy()
    Q[3] -= 2e-6 * np.eye(4)  # link 3's smallest eigenvalue 1e-6 -> -1e-6
    lam, bad = pseudo_inertia_check(Q, work)
    assert bad == 1
    np.testing.assert_allclose(lam, np.linalg.eigvalsh(Q)[:, 0].min(), rtol=1e-6)
    assert lam < 0
    try:
        np.linalg.cholesky(Q[3])
        raise AssertionError("numpy factored an indefinite matrix")
    except np.linalg.LinAlgError:
        pass
