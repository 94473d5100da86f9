"""Parallel filtering (Gautier): the same zero-phase low-pass on the torque and
on the regressor's inputs, then decimation; the cut-off chosen from the data.

Layer: identification (numpy; its kernel is drakeft.kernels.smoothing; no
scipy, no systems).

1. The log's (irregular) samples are interpolated linearly onto a uniform grid
   of step h = the median time step (rounded to 4 significant digits).
2. q, v and tau are filtered forward and backward by the same Butterworth
   low-pass of order ``FILTER_ORDER`` (4) and cut-off f_c (bilinear transform
   with pre-warping, second-order sections; odd extension at both ends). The
   forward-backward filter has zero phase and the gain

       |H(f)|^2 = 1 / (1 + (tan(pi f h) / tan(pi f_c h))^(2 FILTER_ORDER)),

   so 1/2 at f_c. a is the central difference of the filtered v (without a
   logged v, v is first the derivative of a local quartic through q at the
   log's stamps, model.local_polynomial: one-sided at the ends, where the odd
   extension would flip the curvature of q).
3. Decimation: every ``stride``-th grid sample, with stride such that the rows
   come at >= ``ROWS_PER_CUTOFF`` (10) times the highest cut-off in use. Rows
   inside a gap of the log (more than ``GAP_STEPS`` median steps without a
   sample) are left out, with a margin of ``GAP_MARGIN`` / f_c (the states
   are interpolated across a gap by cubic Hermite segments, q with v and v
   with its local slope, and tau linearly).

The cut-off is chosen from the data by drakeft.identification.cutoff (blocked
cross-validation on the identification part only).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drakeft.identification.model import default_half_width, local_polynomial
from drakeft.kernels.smoothing import sosfilt_inplace

__all__ = [
    "FILTER_ORDER",
    "FilteredRows",
    "GAP_STEPS",
    "ROWS_PER_CUTOFF",
    "butterworth_sos",
    "filter_columns",
    "filtfilt",
    "grid_step",
    "nyquist_hz",
    "parallel_filter",
    "zero_phase_gain",
]

#: Order of the Butterworth low-pass (applied forward and backward).
FILTER_ORDER = 4

#: Decimated rows per period of the highest cut-off in use.
ROWS_PER_CUTOFF = 16

#: A gap of the log: more than this many median steps without a sample.
GAP_STEPS = 10

#: Rows within GAP_MARGIN / f_c (s) of a gap are left out of the fit too.
GAP_MARGIN = 0.25

#: Degree of the polynomial that bridges a gap, and its least window on each
#: side (s) (_bridge_gaps).
BRIDGE_DEGREE = 5
BRIDGE_WINDOW = 0.025


def nyquist_hz(t) -> float:
    """The Nyquist frequency (Hz) of stamps t: 1 / (2 median step)."""
    return 0.5 / float(np.median(np.diff(np.asarray(t, dtype=float))))


def butterworth_sos(order: int, cutoff_hz: float, time_step: float) -> np.ndarray:
    """(order / 2, 6) second-order sections [b0 b1 b2 1 a1 a2] of the digital
    Butterworth low-pass of even ``order`` and cut-off ``cutoff_hz`` at sample
    period ``time_step`` (s), by the bilinear transform with pre-warping: each
    analog factor 1 / (s'^2 + 2 sin((2k - 1) pi / (2 order)) s' + 1),
    s' = s / omega_c, becomes a biquad with K = tan(pi f_c h)."""
    if order < 2 or order % 2:
        raise ValueError(f"order must be even and >= 2, got {order}")
    if not (0.0 < cutoff_hz * time_step < 0.5):
        raise ValueError(
            f"cutoff {cutoff_hz} Hz must be in (0, {0.5 / time_step:g}) Hz (Nyquist)"
        )
    K = math.tan(math.pi * cutoff_hz * time_step)
    sos = np.empty((order // 2, 6))
    for k in range(1, order // 2 + 1):
        c = 2.0 * math.sin((2 * k - 1) * math.pi / (2 * order))
        d0 = 1.0 + c * K + K * K
        sos[k - 1] = [
            K * K / d0,
            2.0 * K * K / d0,
            K * K / d0,
            1.0,
            (2.0 * K * K - 2.0) / d0,
            (1.0 - c * K + K * K) / d0,
        ]
    return sos


def zero_phase_gain(f_hz, cutoff_hz: float, time_step: float, order=FILTER_ORDER):
    """The closed-form gain of :func:`filtfilt` with butterworth_sos at f_hz."""
    r = np.tan(np.pi * np.asarray(f_hz) * time_step) / math.tan(
        math.pi * cutoff_hz * time_step
    )
    return 1.0 / (1.0 + r ** (2 * order))


def filtfilt(sos: np.ndarray, x, pad: int) -> np.ndarray:
    """Zero-phase filtering of x (K,) or (K, C) along axis 0: odd extension by
    ``pad`` samples at each end (at most K - 1), the sections forward, then
    backward. Its gain is zero_phase_gain (squared magnitude, no phase)."""
    x = np.asarray(x, dtype=float)
    one = x.ndim == 1
    X = x[:, None] if one else x
    K = X.shape[0]
    pad = int(min(max(pad, 0), K - 1))
    if pad:
        head = 2.0 * X[0] - X[pad:0:-1]  # odd extension: value and slope kept
        tail = 2.0 * X[-1] - X[-2 : -pad - 2 : -1]
        Y = np.concatenate([head, X, tail])
    else:
        Y = np.array(X, order="C")
    sosfilt_inplace(sos, Y, False)
    sosfilt_inplace(sos, Y, True)
    Y = Y[pad : pad + K]
    return Y[:, 0].copy() if one else Y


@dataclasses.dataclass
class FilteredRows:
    """Decimated rows of a parallel-filtered log part (see the module docstring).

    Attributes:
        t: (R,) row times (s).
        q, v, a: (R, N) filtered states (rad, rad/s, rad/s^2).
        tau: (R, N) filtered torque F(tau) (N m).
        tau_measured: (R, N) the measured torque interpolated at t (N m).
        Yr: (R, N, P_r) the filtered base regressor F(Y_r(q, v, a)), or None.
        Yr_states: (R, N, P_r) Y_r(q, v, a) at the rows, unfiltered, or None.
        Y: (R, N, P) the filtered standard regressor, if asked for, else None.
        cutoff_hz, time_step, stride: the filter's cut-off, the grid step (s)
            and the decimation.
        grid: (t, q, v, a, tau) on the whole uniform grid (for interpolation
            back to the log's stamps).
        measured: (t, tau) of the log (the torque filtered, as measured).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    tau_measured: np.ndarray
    cutoff_hz: float
    time_step: float
    stride: int
    grid: tuple
    Yr: np.ndarray | None = None
    Yr_states: np.ndarray | None = None
    Y: np.ndarray | None = None
    measured: tuple = ()
    tau_antialiased: np.ndarray | None = None
    row_index: np.ndarray | None = None
    keep: np.ndarray | None = None

    def antialiased(self, X: np.ndarray) -> np.ndarray:
        """X (grid, N) through the anti-aliasing low-pass at 4 f_c that
        precedes decimation (X itself without decimation)."""
        if self.stride <= 1:
            return X
        h = self.time_step
        f_aa = min(4.0 * self.cutoff_hz, 0.2 / h)
        sos_aa = butterworth_sos(FILTER_ORDER, f_aa, h)
        return filtfilt(sos_aa, X, int(math.ceil(2.0 / (f_aa * h))))

    def filter_decimated(self, fn) -> np.ndarray:
        """(R, N) fn(q, v, a) of the filtered states on the whole grid,
        filtered as the torque is (anti-aliased, decimated, low-passed), at
        the kept rows: a further column of the same parallel filtering, for
        columns that change faster than the decimated rows (friction)."""
        X = self.antialiased(fn(*self.grid[1:4]))
        rate = self.time_step * self.stride
        sos = butterworth_sos(FILTER_ORDER, self.cutoff_hz, rate)
        pad = int(math.ceil(2.0 / (self.cutoff_hz * rate)))
        return filtfilt(sos, X[self.row_index], pad)[self.keep]

    def replay_log(self, log):
        """``log`` (the part these rows filter) as the online method replays
        it: every ``stride``-th stamp, the filtered q and v there, and the
        torque through the anti-aliasing low-pass only (the online regressor
        filters S and tau itself)."""
        t = log.t[:: self.stride]
        q, v, _, _ = self.at(t)
        tg = self.grid[0]
        tau = np.column_stack(
            [np.interp(t, tg, self.tau_antialiased[:, j])
             for j in range(q.shape[1])]
        )  # fmt: skip
        return dataclasses.replace(log, t=t, q=q, v=v, tau=tau, x=None)

    def tau_at(self, t) -> np.ndarray:
        """The measured torque interpolated at stamps t (N m)."""
        t_log, tau = self.measured
        return np.column_stack(
            [np.interp(t, t_log, tau[:, j]) for j in range(tau.shape[1])]
        )

    def at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(q, v, a, tau) of the filtered grid interpolated at stamps t."""
        tg = self.grid[0]
        return tuple(
            np.column_stack([np.interp(t, tg, g[:, j]) for j in range(g.shape[1])])
            for g in self.grid[1:]
        )


def grid_step(t) -> float:
    """The uniform grid's step (s): the median step of stamps t rounded to 4
    significant digits (so that the same log with stamps rounded to ns, as
    in a bag, gets the same grid)."""
    return float(f"{float(np.median(np.diff(t))):.4g}")


def stride_for(cutoff_hz: float, time_step: float) -> int:
    """Decimation keeping >= ROWS_PER_CUTOFF rows per period of cutoff_hz."""
    return max(1, int(1.0 / (ROWS_PER_CUTOFF * cutoff_hz * time_step)))


def parallel_filter(
    log,
    cutoff_hz: float,
    stride: int | None = None,
    tau=None,
    model=None,
    full: bool = False,
) -> FilteredRows:
    """The parallel filtering of a JointLog (module docstring, steps 1-3).

    Args:
        log: a JointLog (columns in the model's joint order).
        cutoff_hz: the low-pass cut-off (Hz), below the Nyquist frequency.
        stride: the decimation (None: stride_for(cutoff_hz, h)).
        tau: (K, N) torque to filter instead of log.tau (e.g. winsorized).
        model: an IdentificationModel: also the regressor at the filtered
            states on the whole grid, its columns filtered by the same filter
            (``Yr``; ``Y`` too if ``full``).
    """
    t = log.t
    h = grid_step(t)
    steps = max(int(round((t[-1] - t[0]) / h)), 1)
    tg = t[0] + h * np.arange(steps + 1)
    tg[-1] = min(tg[-1], t[-1])
    tau = log.tau if tau is None else tau

    def grid(x):
        return np.column_stack([np.interp(tg, t, x[:, j]) for j in range(x.shape[1])])

    sos = butterworth_sos(FILTER_ORDER, cutoff_hz, h)
    v_log = log.v
    if v_log is None:  # v of a local quartic through q at the stamps (one-sided
        # at the ends, where the odd extension would flip the curvature of q)
        w = 1.5 * default_half_width(t)
        v_log = local_polynomial(t, log.q, w, 4)[1]
    a_log = _slopes(t, v_log, GAP_STEPS * h)
    q_grid = _hermite(tg, t, log.q, v_log)
    v_grid = _hermite(tg, t, v_log, a_log)
    _bridge_gaps(tg, t, log.q, v_log, q_grid, v_grid, GAP_STEPS * h)
    pad = int(math.ceil(2.0 / (cutoff_hz * h)))
    n = log.num_joints
    F = filtfilt(sos, np.hstack([q_grid, grid(tau), v_grid]), pad)
    q, tau_f, v = F[:, :n], F[:, n : 2 * n], F[:, 2 * n :]
    a = np.gradient(v, h, axis=0)
    stride = stride_for(cutoff_hz, h) if stride is None else int(stride)
    rows = np.arange(0, tg.size, stride)
    keep = np.ones(rows.size, dtype=bool)
    # rows inside a gap of the log (and a margin) are left out
    gaps = np.flatnonzero(np.diff(t) > GAP_STEPS * h)
    if gaps.size:
        margin = GAP_MARGIN / cutoff_hz
        for g in gaps:
            keep &= ~(
                (tg[rows] > t[g] + h - margin) & (tg[rows] < t[g + 1] - h + margin)
            )
    kept = rows[keep]
    tau_measured = np.column_stack(
        [np.interp(tg[kept], t, tau[:, j]) for j in range(n)]
    )
    out = FilteredRows(
        t=tg[kept],
        q=q[kept],
        v=v[kept],
        a=a[kept],
        tau=tau_f[kept],
        tau_measured=tau_measured,
        cutoff_hz=float(cutoff_hz),
        time_step=h,
        stride=stride,
        grid=(tg, q, v, a, tau_f),
        measured=(t, tau),
        row_index=rows,
        keep=keep,
    )
    if model is not None:
        # the regressor at the decimated states, its columns filtered by the
        # same low-pass at the decimated rate (Y_r theta_r = tau holds row by
        # row, so F(Y_r) theta_r = F(tau): the filter cannot bias the fit)
        Y = model.regressor_batch(q[rows], v[rows], a[rows])
        Yr = model.base.reduce(Y)
        sos_r = butterworth_sos(FILTER_ORDER, cutoff_hz, h * stride)
        pad_r = int(math.ceil(2.0 / (cutoff_hz * h * stride)))
        out.Yr_states = Yr[keep]
        out.Yr = filter_columns(sos_r, pad_r, Yr)[keep]
        # tau on the same decimated grid, filtered at the same rate (after an
        # anti-aliasing low-pass at 4 f_c, which leaves the band below f_c)
        tau_g = out.antialiased(grid(tau))
        out.tau_antialiased = tau_g
        out.tau = filtfilt(sos_r, tau_g[rows], pad_r)[keep]
        if full:
            out.Y = filter_columns(sos_r, pad_r, Y)[keep]
        _coulomb_full_rate(out, model, v)
    return out


def _coulomb_full_rate(out: FilteredRows, model, v_grid) -> None:
    """In place: the Coulomb columns tanh(v / v_c) of out.Yr (and out.Y)
    filtered as the torque is (on the whole grid, anti-aliased, decimated,
    filtered), not sampled at the decimated rows first: tanh(v / v_c) steps
    within v_c / |a| (a few ms) at each velocity reversal, faster than the
    decimated rows, and its decimated samples alias (on a clean log the
    filtered-row residual dropped 2-3 % when a narrow extra friction column
    absorbed the aliasing)."""
    terms = model.dynamic.joint_model.terms
    if "coulomb" not in terms:
        return
    idx = model.dynamic.term_indices("coulomb")
    C = out.filter_decimated(lambda q, v, a: np.tanh(v / model.coulomb_velocity))
    P = model.num_parameters
    for j, i in enumerate(idx):
        e = np.zeros(P)
        e[i] = 1.0
        pos = np.flatnonzero(model.base.reduce(e))
        if pos.size == 1 and out.Yr is not None:
            out.Yr[:, j, pos[0]] = C[:, j]
        if out.Y is not None:
            out.Y[:, j, i] = C[:, j]


def _hermite(tg, t, x, dx) -> np.ndarray:
    """x (K, N) at stamps t interpolated at tg by cubic Hermite segments with
    the derivatives dx: across a gap of the log (a dropped burst), q follows
    v and v follows a, instead of a straight line."""
    k = np.clip(np.searchsorted(t, tg, side="right") - 1, 0, t.size - 2)
    d = (t[k + 1] - t[k])[:, None]
    s = ((tg - t[k])[:, None] / d).clip(0.0, 1.0)
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * x[k]
        + (s3 - 2 * s2 + s) * d * dx[k]
        + (-2 * s3 + 3 * s2) * x[k + 1]
        + (s3 - s2) * d * dx[k + 1]
    )


def _bridge_gaps(tg, t, q, v, q_grid, v_grid, min_gap: float) -> None:
    """In place: q_grid and v_grid inside each gap of the stamps t (a step
    above ``min_gap``) by a least-squares polynomial of degree BRIDGE_DEGREE
    through the samples within max(gap, BRIDGE_WINDOW) on each side (q and v
    fitted separately). The Hermite segment uses one noisy sample and one
    noisy slope at each end; its error, spread by the filter over 1 / f_c
    around the gap, was 25 times the acceleration error of a log without
    gaps."""
    gaps = np.flatnonzero(np.diff(t) > min_gap)
    for g in gaps:
        lo, hi = t[g], t[g + 1]
        w = max(hi - lo, BRIDGE_WINDOW)
        near = (t >= lo - w) & (t <= hi + w)
        inside = (tg > lo) & (tg < hi)
        if near.sum() <= 2 * (BRIDGE_DEGREE + 1) or not inside.any():
            continue
        c = 0.5 * (lo + hi)
        s = (t[near] - c) / w
        V = np.vander(s, BRIDGE_DEGREE + 1)
        Vg = np.vander((tg[inside] - c) / w, BRIDGE_DEGREE + 1)
        coef = np.linalg.lstsq(V, np.hstack([q[near], v[near]]), rcond=None)[0]
        fill = Vg @ coef
        n = q.shape[1]
        q_grid[inside] = fill[:, :n]
        v_grid[inside] = fill[:, n:]


def _slopes(t, x, width: float) -> np.ndarray:
    """dx/dt (K, N) at the stamps: the slope of the line through the samples
    within +-width / 2 (a local linear fit; noise averaged over ~width)."""
    return local_polynomial(t, x, 0.5 * width, 1)[1]


def filter_columns(sos, pad: int, Y: np.ndarray) -> np.ndarray:
    """filtfilt of every column of a (K, N, P) regressor along K."""
    K = Y.shape[0]
    return filtfilt(sos, Y.reshape(K, -1), pad).reshape(Y.shape)
