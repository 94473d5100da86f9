"""Figures of the kinematic experiment (Figs. 4-13): the only module of it that
imports matplotlib (lazily, Agg backend). Works for any number of joints and
parameters.

Layer: builders.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["write_kinematic_figures"]


def _grid(plt, num: int):
    """A 2-column grid with one cell per parameter, filled column by column
    (3 x 2 for the paper's six DH lengths); unused cells are hidden."""
    rows = max(1, -(-num // 2))
    fig, axes = plt.subplots(
        rows, 2, figsize=(9, 8 * rows / 3), sharex=True, squeeze=False
    )
    cells = list(axes.T.ravel())
    for ax in cells[num:]:
        ax.set_visible(False)
    return fig, axes, cells[:num]


def write_kinematic_figures(
    results: dict[str, dict], out_dir: str | Path
) -> list[Path]:
    """Draws Figs. 4-13 equivalents from results keyed by run name; returns files.

    Expects run "ft" (and optionally "gradient" and "ft_sigma_<s>" runs).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    files: list[Path] = []

    def save(fig, name):
        path = out_dir / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)

    ft = results["ft"]
    logs = ft["logs"]
    names = ft["parameter_names"]
    intervals = ft["moving_intervals"]

    def shade(ax):
        for a, b in intervals:
            ax.axvspan(a, min(b, logs["t"][-1]), color="0.9", zorder=0)

    # Fig. 4: joint velocities with the excitation intervals shaded.
    fig, ax = plt.subplots(figsize=(8, 4))
    shade(ax)
    for i in range(logs["qdot"].shape[1]):
        ax.plot(logs["t"], logs["qdot"][:, i], label=f"$\\dot q_{i + 1}$")
    ax.set(
        xlabel="t (s)", ylabel="joint velocity (rad/s)", title="Fig. 4: inputs with IE"
    )
    ax.legend(ncol=4, fontsize=8)
    save(fig, "fig04_joint_velocities.png")

    # Fig. 5: each DH estimate vs true, FT and gradient.
    fig, axes, cells = _grid(plt, len(names))
    for k, ax in enumerate(cells):
        shade(ax)
        for key, style in (("ft", "-"), ("gradient", "-.")):
            if key in results:
                r = results[key]
                ax.plot(
                    r["logs"]["t_estimate"],
                    r["logs"]["theta_hat"][:, k],
                    style,
                    label="FT" if key == "ft" else "gradient",
                )
        ax.axhline(ft["theta_true"][k], color="k", ls="--", lw=1, label="true")
        ax.set_ylabel(f"{names[k]} (m)")
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle("Fig. 5: DH estimates, FT vs gradient")
    fig.tight_layout()
    save(fig, "fig05_estimates_ft_vs_gradient.png")

    # Fig. 5 (log scale): estimation error norm.
    fig, ax = plt.subplots(figsize=(8, 4))
    shade(ax)
    for key, r in results.items():
        e = np.linalg.norm(r["logs"]["theta_hat"] - r["theta_true"], axis=1)
        ax.semilogy(r["logs"]["t_estimate"], np.maximum(e, 1e-16), label=key)
    ax.axhline(1e-3, color="k", ls=":", lw=1)
    ax.set(xlabel="t (s)", ylabel="||theta_hat - theta|| (m)", title="Estimation error")
    ax.legend(fontsize=8)
    save(fig, "fig05b_error_norm.png")

    # Fig. 6: joint tracking errors.
    fig, ax = plt.subplots(figsize=(8, 4))
    shade(ax)
    for i in range(logs["q"].shape[1]):
        ax.plot(
            logs["t"], logs["q_desired"][:, i] - logs["q"][:, i], label=f"$e_{i + 1}$"
        )
    ax.set(xlabel="t (s)", ylabel="q_d - q (rad)", title="Fig. 6: tracking errors")
    ax.legend(ncol=4, fontsize=8)
    save(fig, "fig06_tracking_errors.png")

    # Fig. 7: lambda_min(D).
    fig, ax = plt.subplots(figsize=(8, 4))
    shade(ax)
    ax.plot(logs["t"], logs["excitation"])
    ax.set(xlabel="t (s)", ylabel="lambda_min(D)", title="Fig. 7: min eigenvalue of D")
    save(fig, "fig07_lambda_min_D.png")

    # Figs. 8-13: disturbance and estimates for each sigma.
    fig_no = 8
    for key in sorted(k for k in results if k.startswith("ft_sigma_")):
        r = results[key]
        sigma = key.removeprefix("ft_sigma_")
        lg = r["logs"]
        fig, ax = plt.subplots(figsize=(8, 4))
        for i, axis in enumerate("xyz"):
            ax.plot(lg["t_disturbance"], lg["disturbance"][:, i], lw=0.5, label=axis)
        ax.set(
            xlabel="t (s)",
            ylabel="d (m)",
            title=f"Fig. {fig_no}: disturbance, sigma = {sigma}",
        )
        ax.legend(fontsize=8)
        save(fig, f"fig{fig_no:02d}_disturbance_sigma_{sigma}.png")
        fig, axes, cells = _grid(plt, len(names))
        # The position-level FT on the same noise, if run (issue 11).
        position = results.get(f"position_sigma_{sigma}")
        for k, ax in enumerate(cells):
            shade(ax)
            ax.plot(lg["t_estimate"], lg["theta_hat"][:, k], label="FT")
            if position is not None:
                pl = position["logs"]
                ax.plot(
                    pl["t_estimate"],
                    pl["theta_hat"][:, k],
                    label="FT, position form",
                )
            ax.axhline(r["theta_true"][k], color="k", ls="--", lw=1, label="true")
            ax.set_ylabel(f"{names[k]} (m)")
        axes[0, 0].legend(fontsize=8)
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
        fig.suptitle(f"Fig. {fig_no + 1}: DH estimates, sigma = {sigma}")
        fig.tight_layout()
        save(fig, f"fig{fig_no + 1:02d}_estimates_sigma_{sigma}.png")
        fig_no += 2
    return files
