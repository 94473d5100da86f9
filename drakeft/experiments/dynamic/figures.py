"""Figures and tables of the dynamic experiment (Figs. 16-25, Table III).

The only module of the dynamic experiment that imports matplotlib (lazily, with
the Agg backend). Every figure works for any number of joints.

Layer: builders.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = [
    "LABELS",
    "labels",
    "table3_rows",
    "write_parameter_figure",
    "write_parameter_rmse_figure",
    "write_rmse_figure",
    "write_robust_term_figure",
    "write_table3",
    "write_tracking_figures",
]

#: Plot labels of the controllers.
LABELS = {
    "ft": "FT (proposed)",
    "ft_sign": "FT, literal sign term",
    "na2015": "adaptive after [26]",
    "slotine_li": "Slotine-Li",
    "pid": "PID",
    "ft_full": "FT, no MR (70 params)",
    "ft_1khz": "FT, 1 kHz (sample-rate-aware)",
    "ft_500hz": "FT, 500 Hz (sample-rate-aware, URDF inertia)",
}


def labels(num_standard: int = 70) -> dict[str, str]:
    """Plot labels for an arm with ``num_standard`` = 10 N standard parameters."""
    out = dict(LABELS)
    out["ft_full"] = f"FT, no MR ({num_standard} params)"
    return out


_STYLES = {
    "ft": dict(color="C0", lw=1.4),
    "ft_sign": dict(color="C5", lw=0.8),
    "na2015": dict(color="C1", lw=1.0, ls="--"),
    "slotine_li": dict(color="C2", lw=1.0, ls=":"),
    "pid": dict(color="C3", lw=1.0, ls="-."),
    "ft_full": dict(color="C4", lw=1.0, ls="--"),
    "ft_1khz": dict(color="C6", lw=1.0, ls="--"),
    "ft_500hz": dict(color="C7", lw=1.0, ls=":"),
}


def _label(result, key: str) -> str:
    return labels(10 * result.q.shape[1])[key]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_tracking_figures(
    results: dict, out_dir: Path, keys=("ft", "na2015", "slotine_li", "pid")
) -> list[str]:
    """Figs. 16-22: per joint, q_d and q (top) and q - q_d (bottom)."""
    plt = _plt()
    names = []
    ref = results[keys[0]]
    for j in range(ref.q.shape[1]):
        fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        ax0.plot(ref.t, ref.q_d[:, j], "k", lw=2.0, alpha=0.35, label="reference")
        for k in keys:
            if k in results:
                r = results[k]
                ax0.plot(r.t, r.q[:, j], label=_label(r, k), **_STYLES[k])
                ax1.plot(r.t, r.q[:, j] - r.q_d[:, j], label=_label(r, k), **_STYLES[k])
        ax0.set_ylabel(f"q{j + 1} (rad)")
        ax1.set_ylabel(f"q{j + 1} - q{j + 1},d (rad)")
        ax1.set_xlabel("t (s)")
        ax1.set_yscale("symlog", linthresh=1e-5)
        ax0.legend(fontsize=7, loc="upper right")
        ax0.set_title(f"Tracking performance of joint {j + 1} (cf. Fig. {16 + j})")
        fig.tight_layout()
        name = f"fig{16 + j}_tracking_joint{j + 1}.png"
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        names.append(name)
    return names


def write_rmse_figure(
    results: dict,
    out_dir: Path,
    keys=("ft", "na2015", "slotine_li", "pid", "ft_full", "ft_1khz", "ft_500hz"),
) -> str:
    """Fig. 23: tracking RMSE per joint (after 5 s) and the running RMSE."""
    plt = _plt()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
    keys = [k for k in keys if k in results]
    width = 0.8 / len(keys)
    for i, k in enumerate(keys):
        r = results[k]
        rmse = np.asarray(r.metrics["tracking_rmse"])
        x = np.arange(len(rmse)) + (i - (len(keys) - 1) / 2) * width
        ax0.bar(x, rmse, width, label=_label(r, k), color=_STYLES[k]["color"])
        err2 = np.mean((r.q - r.q_d) ** 2, axis=1)
        window = max(1, min(len(err2), int(round(1.0 / r.config.log_period))))
        running = np.sqrt(np.convolve(err2, np.ones(window) / window, mode="same"))
        ax1.plot(r.t, running, label=_label(r, k), **_STYLES[k])
    ax0.set_yscale("log")
    num_joints = len(results[keys[0]].metrics["tracking_rmse"])
    ax0.set_xticks(range(num_joints), [f"J{j + 1}" for j in range(num_joints)])
    ax0.set_ylabel("tracking RMSE after 5 s (rad)")
    ax0.legend(fontsize=7)
    ax1.set_yscale("log")
    ax1.set_xlabel("t (s)")
    ax1.set_ylabel("1-s running RMSE over joints (rad)")
    fig.suptitle("RMSE of the tracking error (cf. Fig. 23)")
    fig.tight_layout()
    name = "fig23_tracking_rmse.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def write_parameter_figure(result, out_dir: Path) -> str:
    """Fig. 24: Phi_hat_r(t) and Q B_c(t) of the FT run against Phi_r."""
    plt = _plt()
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for i in range(result.phi_r.shape[0]):
        c = f"C{i % 10}"
        ax0.plot(result.t, result.phi_hat[:, i], color=c, lw=0.8)
        ax0.axhline(result.phi_r[i], color=c, lw=0.6, ls="--")
    ax0.set_ylabel("Phi_hat_r (solid), Phi_r (dashed)")
    err = np.abs(result.phi_hat - result.phi_r)
    ax1.semilogy(result.t, np.maximum(err, 1e-16), lw=0.6)
    tol = np.maximum(0.01 * np.abs(result.phi_r), 1e-4)
    ax1.semilogy(
        result.t,
        np.max(err / tol, axis=1),
        "k",
        lw=1.5,
        label="max_i |error_i| / max(1% |Phi_r,i|, 1e-4)",
    )
    ax1.axhline(1.0, color="k", ls=":", lw=1)
    ax1.set_ylabel("|Phi_hat_r,i - Phi_r,i|")
    ax1.set_xlabel("t (s)")
    ax1.legend(fontsize=7)
    fig.suptitle(
        f"FT estimates of the {result.phi_r.shape[0]} base parameters (cf. Fig. 24)"
    )
    fig.tight_layout()
    name = "fig24_parameters.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def write_parameter_rmse_figure(
    results: dict, out_dir: Path, keys=("ft", "na2015", "slotine_li", "ft_full")
) -> str:
    """Fig. 25: the paper's e_RMSE = sum_i sqrt((Phi_hat_i - Phi_i)^2 / n) and the
    ordinary RMSE, over time."""
    plt = _plt()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
    for k in keys:
        if k in results and results[k].phi_hat is not None:
            r = results[k]
            e = r.phi_hat - r.phi_r
            n = e.shape[1]
            ax0.semilogy(
                r.t,
                np.abs(e).sum(axis=1) / np.sqrt(n),
                label=_label(r, k),
                **_STYLES[k],
            )
            ax1.semilogy(
                r.t, np.sqrt(np.mean(e**2, axis=1)), label=_label(r, k), **_STYLES[k]
            )
    ax0.set_ylabel("paper's e_RMSE")
    ax1.set_ylabel("RMSE of Phi_hat_r")
    for ax in (ax0, ax1):
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=7)
    fig.suptitle("RMSE of the estimated base parameters (cf. Fig. 25)")
    fig.tight_layout()
    name = "fig25_parameter_rmse.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def write_robust_term_figure(results: dict, out_dir: Path) -> str | None:
    """Commanded torque of the FT controller with the literal sign term and with
    the boundary layer (chattering)."""
    if "ft" not in results or "ft_sign" not in results:
        return None
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    last = results["ft"].tau.shape[1] - 1
    for ax, j in zip(axes, (0, last), strict=True):
        for k in ("ft_sign", "ft"):
            r = results[k]
            sel = r.t_tau >= r.t_tau[-1] - 0.1
            ax.plot(
                r.t_tau[sel],
                r.tau[sel, j],
                label=(f"{_label(r, k)}: TV {r.metrics['torque_tv_per_s']:.0f} N m/s"),
                **_STYLES[k],
            )
        ax.set_ylabel(f"tau{j + 1} (N m)")
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle("Robust term: literal -K2 e_s/||e_s|| vs boundary layer (last 0.1 s)")
    fig.tight_layout()
    name = "robust_term_chattering.png"
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)
    return name


def table3_rows(results: dict):
    """Rows (number, name, real, FT, adaptive after [26], Slotine-Li) of Table III."""
    ft = results["ft"]
    adaptive = results.get("na2015")
    sl = results.get("slotine_li")
    rows = []
    for i, name in enumerate(ft.base_names):
        rows.append(
            (
                i + 1,
                name,
                float(ft.phi_r[i]),
                float(ft.phi_hat[-1, i]),
                float(adaptive.phi_hat[-1, i])
                if adaptive is not None
                else float("nan"),
                float(sl.phi_hat[-1, i]) if sl is not None else float("nan"),
            )
        )
    return rows


def write_table3(results: dict, out_dir: Path) -> None:
    """table3.csv and table3.md: every base parameter, like the paper's Table III."""
    import csv

    rows = table3_rows(results)
    header = ["number", "name", "real", "ft", "adaptive_after_26", "slotine_li"]
    with open(out_dir / "table3.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow([r[0], r[1], *(f"{x:.10g}" for x in r[2:])])
    lines = [
        f"# Table III: estimated base parameters at t = "
        f"{results['ft'].config.duration:g} s",
        "",
        "Units: kg, kg m, kg m^2 (combinations mix them). 'Adaptive' is the "
        "estimation-error law after [26]; Slotine-Li is the gradient law.",
        "",
        "| No. | name | real | FT | adaptive (after [26]) | Slotine-Li |",
        "|---:|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r[0]} | `{r[1]}` | {r[2]:.6g} | {r[3]:.6g} | {r[4]:.6g} | {r[5]:.6g} |"
        )
    (out_dir / "table3.md").write_text("\n".join(lines) + "\n")
