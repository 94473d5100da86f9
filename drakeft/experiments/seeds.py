"""Monte Carlo over seeds (``drakeft run CONFIG --seeds N``, issue 11).

Run i (i = 0..N-1) is the config with every noise seed offset by i: the
``sensors.seed`` of both experiments (torque noise, jitter); the kinematic
experiment's ``noise_seed`` too (the position noise). Everything else, including
the base-parameter seed, is the same in every run, so the spread is the noise's.

The per-seed table (seeds.csv) holds every scalar metric of a run (lists are
left out: per-joint and per-parameter vectors; the kinematic run's
``final_abs_error`` and ``batch_ls_final_abs_error`` enter as their maxima,
``*_max`` in m); ``summary`` gives the mean and the sample standard deviation
(ddof = 1; 0 for one seed) of each column.

Layer: builders.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import numpy as np

__all__ = [
    "seed_config",
    "seed_row",
    "summarize",
    "write_seeds_csv",
    "plot_bands",
]


def seed_config(name: str, config, offset: int):
    """``config`` with its noise seeds offset by ``offset`` (see the module)."""
    if offset == 0:
        return config
    sensors = getattr(config, "sensors", None)
    if sensors is not None:
        sensors = dataclasses.replace(sensors, seed=sensors.seed + offset)
        config = dataclasses.replace(config, sensors=sensors)
    if name == "kinematic":
        return dataclasses.replace(config, noise_seed=config.noise_seed + offset)
    return config


def _scalar(x) -> bool:
    return (
        isinstance(x, int | float | np.integer | np.floating)
        and not isinstance(x, bool)
        and math.isfinite(float(x))
    )


def seed_row(name: str, metrics: dict, seed: int) -> dict:
    """One row of seeds.csv from a run's metrics (the kinematic run's metrics
    are its result dict)."""
    row = {"seed": int(seed)}
    if name == "kinematic":
        for key in ("final_abs_error", "batch_ls_final_abs_error"):
            value = metrics.get(key)
            if value is not None:
                row[f"{key}_max"] = float(np.max(value))
        flat = {k: metrics[k] for k in ("time_to_1mm", "wall_time_s", "sim_time_s")}
    else:
        flat = metrics
    for key, value in flat.items():
        if isinstance(value, bool):
            row[key] = int(value)
        elif _scalar(value):
            row[key] = float(value)
    return row


def summarize(rows: list[dict]) -> dict:
    """{column: {"mean", "std", "min", "max", "count"}} over the rows that have
    the column (std: sample standard deviation, ddof = 1; 0 for one row)."""
    columns = [c for c in rows[0] if c != "seed"] if rows else []
    for row in rows[1:]:
        columns += [c for c in row if c != "seed" and c not in columns]
    out = {}
    for c in columns:
        x = np.array([r[c] for r in rows if c in r], float)
        out[c] = dict(
            mean=float(x.mean()),
            std=float(x.std(ddof=1)) if x.size > 1 else 0.0,
            min=float(x.min()),
            max=float(x.max()),
            count=int(x.size),
        )
    return out


def write_seeds_csv(path: str | Path, rows: list[dict]) -> None:
    """seeds.csv: one row per seed, the union of the rows' columns (empty cell
    where a run has no value)."""
    columns = ["seed"]
    for row in rows:
        columns += [c for c in row if c not in columns]
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, restval="")
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {c: (repr(v) if isinstance(v, float) else v) for c, v in row.items()}
            )


def plot_bands(
    path: str | Path, t: np.ndarray, curves: np.ndarray, ylabel: str, title: str
) -> None:
    """A figure of curves (seeds x K) over t: the mean, a shaded band of
    +- one standard deviation and the min-max envelope, on a log axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = np.asarray(curves, float)
    mean, std = c.mean(axis=0), c.std(axis=0, ddof=1) if len(c) > 1 else 0 * c[0]
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.fill_between(
        t, c.min(axis=0), c.max(axis=0), color="C0", alpha=0.15, label="min-max"
    )
    low = np.maximum(mean - std, c.min(axis=0))
    ax.fill_between(t, low, mean + std, color="C0", alpha=0.35, label="mean +- std")
    ax.plot(t, mean, color="C0", label=f"mean over {len(c)} seeds")
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
