"""Right-preconditioned (flexible) GMRES of hipwear.krylov against dense direct solves."""

from __future__ import annotations

import numpy as np
import pytest

from hipwear.krylov import gmres


def _system(n: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    a = np.eye(n) * 4.0 + rng.normal(size=(n, n)) / np.sqrt(n)  # nonsymmetric, well conditioned
    return a, rng.normal(size=n)


def test_an_exact_preconditioner_solves_in_one_iteration() -> None:
    a, b = _system()
    inv = np.linalg.inv(a)
    out = gmres(lambda v: a @ v, lambda v: inv @ v, b, rtol=1e-10, restart=5, maxiter=2)
    assert out.converged and out.iterations == 1
    # the true residual, not only the least-squares estimate, meets the tolerance
    assert np.linalg.norm(b - a @ out.x) <= 1e-10 * np.linalg.norm(b) * 1.01


@pytest.mark.parametrize("rtol", [1e-1, 1e-4, 1e-9])
def test_unpreconditioned_gmres_meets_the_tolerance_on_the_true_residual(rtol: float) -> None:
    a, b = _system()
    out = gmres(lambda v: a @ v, lambda v: v, b, rtol=rtol, restart=60, maxiter=1)
    assert out.converged
    true = np.linalg.norm(b - a @ out.x) / np.linalg.norm(b)
    assert true <= rtol * 1.001  # rounding of the Givens estimate only
    assert out.residual == pytest.approx(true, rel=1e-3, abs=1e-14)


def test_restarts_continue_from_the_last_iterate() -> None:
    a, b = _system(seed=1)
    out = gmres(lambda v: a @ v, lambda v: v, b, rtol=1e-8, restart=4, maxiter=50)
    assert out.converged
    np.testing.assert_allclose(out.x, np.linalg.solve(a, b), rtol=1e-6, atol=1e-9)


def test_a_preconditioner_that_changes_between_calls_is_allowed() -> None:
    a, b = _system(seed=2)
    calls = [0]

    def psolve(v: np.ndarray) -> np.ndarray:
        calls[0] += 1
        return v / (4.0 + 0.5 * (calls[0] % 3))  # a different scalar each call

    out = gmres(lambda v: a @ v, psolve, b, rtol=1e-9, restart=60, maxiter=1)
    assert out.converged
    assert np.linalg.norm(b - a @ out.x) <= 1e-9 * np.linalg.norm(b) * 1.001


def test_non_convergence_is_reported_with_the_true_residual() -> None:
    a, b = _system(seed=3)
    out = gmres(lambda v: a @ v, lambda v: v, b, rtol=1e-12, restart=2, maxiter=1)
    assert not out.converged and out.iterations == 2
    assert out.residual == pytest.approx(np.linalg.norm(b - a @ out.x) / np.linalg.norm(b), rel=1e-12)


def test_zero_right_hand_side_and_bad_arguments() -> None:
    a, _ = _system()
    out = gmres(lambda v: a @ v, lambda v: v, np.zeros(60), rtol=1e-6, restart=5, maxiter=1)
    assert out.converged and out.iterations == 0 and not out.x.any()
    with pytest.raises(ValueError, match="rtol"):
        gmres(lambda v: a @ v, lambda v: v, np.ones(60), rtol=0.0, restart=5, maxiter=1)


def test_the_image_of_the_solution_is_the_combination_of_the_matvec_images() -> None:
    """With ``image`` (L v of the latest matvec's v), the result carries L x without applying L
    to x: over restarts, and with a preconditioner, to rounding."""
    a, b = _system(seed=2)
    lin = np.random.default_rng(3).normal(size=(25, a.shape[0]))
    latest: list[np.ndarray] = []

    def matvec(v: np.ndarray) -> np.ndarray:
        latest[:] = [lin @ v]
        return a @ v

    diag = np.diag(a).copy()
    out = gmres(matvec, lambda v: v / diag, b, rtol=1e-9, restart=4, maxiter=40, image=lambda: latest[0])
    assert out.converged and out.iterations > 4  # restarted at least once
    assert out.image is not None
    np.testing.assert_allclose(out.image, lin @ out.x, rtol=0, atol=1e-12 * float(np.abs(lin @ out.x).max()))
    assert gmres(matvec, lambda v: v, b, rtol=1e-6, restart=5, maxiter=1).image is None
