"""BaseParameters: the base (identifiable) parameters, SVD-MR (eqs. 13-16).

Layer: numerics.
"""

from __future__ import annotations

import numpy as np

from drakeft.dynamics.arrays import reject_complex
from drakeft.dynamics.dynamic import DynamicRegressor
from drakeft.dynamics.inertial import InertialRegressor

__all__ = [
    "ALONE",
    "COMBINED",
    "INFORMATION_RTOL",
    "REGRESSOR_RTOL",
    "UNIDENTIFIABLE",
    "BaseParameters",
]

#: Default relative tolerances of BaseParameters (see its docstring).
REGRESSOR_RTOL = 1e-8
INFORMATION_RTOL = 1e-6

UNIDENTIFIABLE = "unidentifiable"
ALONE = "alone"
COMBINED = "combined"


class BaseParameters:
    """The base (identifiable) parameters of a regressor: the SVD-MR of eqs. 13-16.

    Every standard parameter k (a column W_k of the stacked regressor W) is

    - unidentifiable: W_k = 0 (no data ever depends on it);
    - identifiable alone: W_k is independent of all the other columns, i.e. e_k is
      in the row space of W (its row of the null-space basis Y2 of eq. 14 is zero);
    - identifiable in linear combination: the rest.

    Among the "combined" parameters, a greedy pass in the standard order
    (link 1 to N, [m, m*c, I] within a link) keeps a column if it is independent of
    the columns kept before it, and marks it dependent otherwise. The dependent
    columns are W_d = W_c beta for the kept combined columns W_c. Then

        Phi_r = [Phi_a, Phi'_c],   Phi'_c = Phi_c + beta Phi_d,   S_r = [S_a, S_c]

    so S_r Phi_r = S Phi for every (q, v, vdot) (Remark 4). The alone and combined
    base parameters each appear in the standard order. The selection is a function
    of the structure only, hence deterministic and the same for any exciting data.

    Tolerances: columns are first scaled to unit norm (the decisions are then
    independent of units). A column is zero if its norm is <= rtol * the largest
    column norm; a column is dependent if the norm of its residual after projection
    on the kept columns (a sine of an angle) is <= rtol; an entry of beta (in the
    scaled coordinates) is structurally zero if its magnitude is <= rtol. The
    count is checked against the numerical rank of the scaled W (singular values
    > rtol * sigma_max). Defaults: rtol = 1e-8 for regressor data (round-off is
    ~1e-14 and structural zeros of beta come out ~1e-11, while the weakest real
    independent direction is ~0.2 and the smallest real beta entry ~7e-5 on Baxter),
    and 1e-6 for an information matrix U = W^T W (whose square root carries
    round-off of ~1e-8).

    Construct with :meth:`from_regressor` or :meth:`from_information`.
    """

    def __init__(
        self, W: np.ndarray, parameter_names=None, rtol: float = REGRESSOR_RTOL
    ):
        """Reduction from any matrix W (rows x P) whose columns depend on each other
        as the regressor's do (e.g. stacked regressors)."""
        reject_complex("W", W)
        W = np.asarray(W, dtype=float)
        if W.ndim != 2 or W.shape[0] < 1 or W.shape[1] < 1:
            raise ValueError(f"W must be a non-empty 2-D array, got shape {W.shape}")
        if not np.isfinite(W).all():
            raise ValueError("W must be finite")
        if not (0.0 < rtol < 1.0):
            raise ValueError(f"rtol must be in (0, 1), got {rtol}")
        p = W.shape[1]
        if parameter_names is None:
            parameter_names = [f"phi[{k}]" for k in range(p)]
        parameter_names = tuple(str(s) for s in parameter_names)
        if len(parameter_names) != p:
            raise ValueError(
                f"parameter_names has {len(parameter_names)} names for {p} columns"
            )
        self._standard_names = parameter_names
        self._rtol = float(rtol)

        norms = np.linalg.norm(W, axis=0)
        if norms.max() == 0.0:
            raise ValueError("W is zero: nothing is identifiable")
        nonzero = norms > rtol * norms.max()
        Wn = np.zeros_like(W)
        Wn[:, nonzero] = W[:, nonzero] / norms[nonzero]

        # Greedy independent-column selection in the standard order (CGS2).
        basis = np.zeros((W.shape[0], 0))
        kept, dependent = [], []
        for k in np.flatnonzero(nonzero):
            w = Wn[:, k]
            res = w - basis @ (basis.T @ w)
            res = res - basis @ (basis.T @ res)
            nr = np.linalg.norm(res)
            if nr > rtol:
                basis = np.column_stack([basis, res / nr])
                kept.append(k)
            else:
                dependent.append(k)
        kept = np.array(kept, dtype=int)
        dependent = np.array(dependent, dtype=int)

        sv = np.linalg.svd(Wn[:, nonzero], compute_uv=False)
        rank = int(np.sum(sv > rtol * sv[0]))
        if rank != kept.size:
            raise ValueError(
                f"inconsistent rank: {kept.size} independent columns but numerical "
                f"rank {rank}; excite more (more samples) or change rtol={rtol}"
            )
        self._singular_values = sv

        # beta in scaled coordinates: Wn_d = Wn_kept betan
        if dependent.size:
            betan, *_ = np.linalg.lstsq(Wn[:, kept], Wn[:, dependent], rcond=None)
            resid = np.linalg.norm(Wn[:, kept] @ betan - Wn[:, dependent], axis=0)
            if resid.max() > 1e3 * rtol:
                raise ValueError(
                    f"dependent columns are not combinations of the kept ones "
                    f"(residual {resid.max():.3g}); change rtol={rtol}"
                )
        else:
            betan = np.zeros((kept.size, 0))
        significant = np.abs(betan) > rtol
        in_combination = np.any(significant, axis=1)
        alone = kept[~in_combination]
        combined = kept[in_combination]
        beta_all = betan / norms[kept][:, None] * norms[dependent][None, :]
        order = np.concatenate(
            [np.flatnonzero(~in_combination), np.flatnonzero(in_combination)]
        )
        # Full beta (rows in the order of Phi_r) for the maps; the significant
        # entries only for the classification, the names and .beta.
        self._beta_full = beta_all[order]
        beta = np.where(significant, beta_all, 0.0)[in_combination]

        classification = [UNIDENTIFIABLE] * p
        for k in alone:
            classification[k] = ALONE
        for k in np.concatenate([combined, dependent]).astype(int):
            classification[k] = COMBINED
        self._classification = tuple(classification)
        self._alone = alone
        self._combined = combined
        self._dependent = dependent
        self._unidentifiable = np.flatnonzero(~nonzero)
        self._beta = beta
        self._columns = np.concatenate([alone, combined]).astype(np.intp)
        self._columns_total = p
        self._names = tuple(
            [parameter_names[k] for k in alone]
            + [self._combination_name(r) for r in range(combined.size)]
        )

    def _combination_name(self, r: int) -> str:
        name = self._standard_names[self._combined[r]]
        for c in np.flatnonzero(self._beta[r]):
            b = self._beta[r, c]
            sign = "-" if b < 0 else "+"
            coef = "" if abs(abs(b) - 1.0) < 1e-9 else f"{abs(b):.5g}*"
            name += f" {sign} {coef}{self._standard_names[self._dependent[c]]}"
        return name

    @classmethod
    def from_regressor(
        cls,
        regressor: InertialRegressor,
        num_samples: int = 100,
        seed: int = 0,
        rtol: float = REGRESSOR_RTOL,
    ) -> BaseParameters:
        """From ``regressor`` stacked over random states.

        q is uniform within the joint limits, v and vdot standard normal
        (InertialRegressor.sample_states); num_samples * N rows.

        Raises:
            ValueError: not a regressor of these types, or too few samples:
                when the rank found equals the number of rows, more rows could
                raise it, so the base found may be incomplete (P / N samples
                always rule that out: P rows for the P standard parameters).
        """
        if not isinstance(regressor, InertialRegressor | DynamicRegressor):
            raise ValueError(
                "regressor must be an InertialRegressor or DynamicRegressor, got "
                f"{type(regressor).__name__}"
            )
        if isinstance(num_samples, bool) or not isinstance(
            num_samples, int | np.integer
        ):
            raise ValueError(f"num_samples must be an integer, got {num_samples!r}")
        Q, V, Vdot = regressor.sample_states(num_samples, seed)
        S = regressor.regressor_batch(Q, V, Vdot)
        W = S.reshape(-1, regressor.num_parameters)
        dut = cls(W, regressor.parameter_names, rtol)
        if dut.num_base >= W.shape[0] and W.shape[0] < W.shape[1]:
            raise ValueError(
                f"from_regressor: {num_samples} samples x {regressor.num_joints} "
                f"joints = {W.shape[0]} rows reach rank {dut.num_base}, the row "
                "count: too few samples to find the full rank (use at least "
                f"{-(-regressor.num_parameters // regressor.num_joints)})"
            )
        return dut

    @classmethod
    def from_information(
        cls, U, parameter_names=None, rtol: float = INFORMATION_RTOL
    ) -> BaseParameters:
        """From an information matrix U = sum_k S_k^T S_k (eq. 13) accumulated
        along a trajectory (10N x 10N, symmetric positive semidefinite)."""
        reject_complex("U", U)
        U = np.asarray(U, dtype=float)
        if U.ndim != 2 or U.shape[0] != U.shape[1]:
            raise ValueError(f"U must be square, got shape {U.shape}")
        if not np.isfinite(U).all():
            raise ValueError("U must be finite")
        U = 0.5 * (U + U.T)
        d = np.diag(U)
        if d.max() <= 0.0 or d.min() < 0.0:
            raise ValueError("U must be positive semidefinite and non-zero")
        # Scale to unit diagonal first so that small columns keep their accuracy,
        # then W = sqrt(Lambda) V^T D has W^T W = U.
        scale = np.sqrt(d)
        live = scale > rtol * scale.max()
        inv = np.where(live, 1.0 / np.where(live, scale, 1.0), 0.0)
        lam, vec = np.linalg.eigh(inv[:, None] * U * inv[None, :])
        if lam[0] < -1e3 * np.finfo(float).eps * lam[-1]:
            raise ValueError(
                f"U must be positive semidefinite (eigenvalue {lam[0]:.3g} of the "
                "unit-diagonal scaling)"
            )
        W = (np.sqrt(np.clip(lam, 0.0, None))[:, None] * vec.T) * scale[None, :]
        return cls(W, parameter_names, rtol)

    # ---- description -----------------------------------------------------------

    @property
    def num_standard(self) -> int:
        return len(self._standard_names)

    @property
    def num_base(self) -> int:
        """Number of base parameters, = rank of the stacked regressor."""
        return self._columns.size

    @property
    def num_alone(self) -> int:
        return self._alone.size

    @property
    def num_combined(self) -> int:
        """Number of base parameters that are linear combinations."""
        return self._combined.size

    @property
    def names(self) -> tuple[str, ...]:
        """Names of Phi_r, e.g. "m*cx(link3) + 0.36442*m(link4)"."""
        return self._names

    @property
    def standard_names(self) -> tuple[str, ...]:
        return self._standard_names

    @property
    def classification(self) -> tuple[str, ...]:
        """Per standard parameter: "unidentifiable", "alone" or "combined"."""
        return self._classification

    @property
    def column_indices(self) -> np.ndarray:
        """Standard-parameter index of each column of S_r (alone, then combined)."""
        return self._columns.copy()

    @property
    def alone_indices(self) -> np.ndarray:
        return self._alone.copy()

    @property
    def combined_indices(self) -> np.ndarray:
        """Standard indices of the combined base parameters' leading terms."""
        return self._combined.copy()

    @property
    def dependent_indices(self) -> np.ndarray:
        """Standard indices regrouped into the combined base parameters."""
        return self._dependent.copy()

    @property
    def unidentifiable_indices(self) -> np.ndarray:
        return self._unidentifiable.copy()

    @property
    def beta(self) -> np.ndarray:
        """(num_combined x num_dependent): Phi'_c = Phi_c + beta Phi_d.

        Entries at or below the tolerance are shown as 0 here and in the names;
        ``project`` keeps them (they are real when a model's joint frames are
        nearly but not exactly orthogonal, as with the URDF's 1.57079632679), so
        that Remark 4 holds to round-off."""
        return self._beta.copy()

    @property
    def singular_values(self) -> np.ndarray:
        """Singular values of the column-scaled nonzero columns of W."""
        return self._singular_values.copy()

    # ---- maps ------------------------------------------------------------------

    def reduce(self, S) -> np.ndarray:
        """S_r: the base columns of S (..., 10N) -> (..., num_base). No checks
        beyond the last dimension; cheap (one gather)."""
        if type(S) is not np.ndarray or S.dtype.kind == "c":
            reject_complex("S", S)
            S = np.asarray(S, dtype=float)
        if S.ndim < 1 or S.shape[-1] != self._columns_total:
            raise ValueError(
                f"S must have {self._columns_total} columns, got shape {S.shape}"
            )
        return S.take(self._columns, axis=-1)

    def project(self, Phi) -> np.ndarray:
        """Phi_r = [Phi_a, Phi_c + beta Phi_d] from standard parameters (..., 10N)."""
        reject_complex("Phi", Phi)
        Phi = np.asarray(Phi, dtype=float)
        if Phi.ndim < 1 or Phi.shape[-1] != self.num_standard:
            raise ValueError(
                f"Phi must have {self.num_standard} entries, got shape {Phi.shape}"
            )
        return Phi[..., self._columns] + Phi[..., self._dependent] @ self._beta_full.T
