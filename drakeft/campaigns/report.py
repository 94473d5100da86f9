"""DIR/report.md of a benchmark: medians and IQRs, box plots, convergence bands, and
the "finite time under noise" section. Built only from the rows of the grid's cells
in results.csv and their curves. Each file is replaced atomically
(drakeft.io.atomic_output_file), so an interrupted report leaves the old one."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from drakeft.campaigns.config import BenchmarkConfig
from drakeft.io import atomic_output_file

__all__ = ["arm_summary", "headline", "settings_lines", "write_report"]

#: The target of issue 20: FT in the noisy cells within this ratio of the floor.
FT_FLOOR_TARGET = 2.5


def _q(values) -> tuple[float, float, float]:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if v.size == 0:
        return math.nan, math.nan, math.nan
    return tuple(float(x) for x in np.percentile(v, [50, 25, 75]))


def _g(x: float) -> str:
    if not math.isfinite(x):
        return "-"
    return f"{x:.3g}"


def _mi(values) -> str:
    m, lo, hi = _q(values)
    if not math.isfinite(m):
        return "-"
    return f"{_g(m)} [{_g(lo)}, {_g(hi)}]"


def _groups(rows, config: BenchmarkConfig):
    out = {}
    for s in config.sensors:
        for e in config.estimators:
            out[s, e] = [r for r in rows if r["sensors"] == s and r["estimator"] == e]
    return out


def _noisy(settings) -> bool:
    """A sensor entry with measurement noise (torque noise, quantization, an
    estimated velocity, delay or jitter)."""
    sensors = settings.sensors
    return bool(
        settings.torque_noise_sigma > 0
        or np.any(np.asarray(sensors.get("encoder_resolution", 0.0)) > 0)
        or sensors.get("velocity", True) is not True
        or sensors.get("delay_steps", 0)
        or sensors.get("jitter_steps", 0)
    )


def settings_lines(config: BenchmarkConfig) -> list[str]:
    """One line per (robot, sensor entry): the settings the estimators run with
    where the grid leaves them to drakeft (the rule) or sets them, each value
    once with the estimators that use it."""
    lines = []
    for r in config.robots:
        for s in config.sensors:
            users: dict[str, list[str]] = {}
            for e in config.estimators:
                chosen = config.chosen.get((r, s, e))
                if chosen is None:
                    continue
                for k, v in sorted(chosen.record.items()):
                    users.setdefault(
                        f"{k}={v['value']:.4g} ({v['source']})", []
                    ).append(e)
            groups: dict[tuple, list[str]] = {}
            for item, who in users.items():
                groups.setdefault(tuple(who), []).append(item)
            if groups:
                parts = [
                    f"{', '.join(items)} for {', '.join(who)}"
                    for who, items in groups.items()
                ]
                lines.append(f"drakeft benchmark: {r} / {s}: " + "; ".join(parts))
    return lines


def arm_summary(rows: list[dict], config: BenchmarkConfig) -> list[dict]:
    """Per (robot, sensor entry): the estimator first within 1 % (lowest median
    settling time, among those where at least half the seeds settle), the one
    lowest at the end (median all-parameter error), each with its median ratio
    to the settled batch floor of the same cell, and FT's ratio."""
    out = []
    for r in config.robots:
        for s, settings in config.sensors.items():
            best_t, best_e, ratios, ft, floor = (
                (math.inf, None),
                (math.inf, None),
                {},
                [],
                [],
            )
            for e, spec in config.estimators.items():
                ok = [
                    x
                    for x in rows
                    if x["robot"] == r
                    and x["sensors"] == s
                    and x["estimator"] == e
                    and not x["error"]
                ]
                if not ok:
                    continue
                ratios[e] = _q([x["floor_ratio"] for x in ok])[0]
                times = [x["time_to_rel_error_1pct"] for x in ok]
                if sum(math.isfinite(t) for t in times) * 2 >= len(ok):
                    t = float(
                        np.median([t if math.isfinite(t) else np.inf for t in times])
                    )
                    if t < best_t[0]:
                        best_t = (t, e)
                m = _q([x["estimator_final_rel_error"] for x in ok])[0]
                if m < best_e[0]:
                    best_e = (m, e)
                if spec.get("kind") == "ft":
                    ft += [x["floor_ratio"] for x in ok]
                floor += [x["batch_ls_settled_rel_error"] for x in ok]
            out.append(
                {
                    "robot": r,
                    "sensors": s,
                    "noisy": _noisy(settings),
                    "first_to_1pct": best_t[1],
                    "first_to_1pct_s": best_t[0],
                    "first_ratio": ratios.get(best_t[1], math.nan),
                    "lowest_final": best_e[1],
                    "lowest_final_median": best_e[0],
                    "lowest_ratio": ratios.get(best_e[1], math.nan),
                    "floor_median": _q(floor)[0],
                    "ft_ratio_median": _q(ft)[0],
                    "ft_ratio_max": max(
                        (x for x in ft if math.isfinite(x)), default=math.nan
                    ),
                    "ft_cells": len(ft),
                }
            )
    return out


def _arm_section(rows, config: BenchmarkConfig) -> list[str]:
    lines = [
        "## Per arm: against the batch least-squares floor of the same cell",
        "",
        "Errors here are over all of the estimator's parameters (friction and "
        "armature included); the floor is the batch least squares of the "
        "samples the estimator saw from the settled start on "
        "(min(5 s, duration / 2)); a ratio is the cell's final error / its "
        "floor, median over seeds. First within 1 %: the lowest median settling "
        "time among estimators where at least half the seeds settle. FT's "
        f"target in the noisy cells: within {FT_FLOOR_TARGET:g}x the floor.",
        "",
        "| robot | sensors | first within 1 % | at (s) | its ratio | lowest at the "
        "end | its error | its ratio | floor | FT ratio (median / max) | FT target |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for a in arm_summary(rows, config):
        if a["ft_cells"] and a["noisy"]:
            ok = a["ft_ratio_max"] <= FT_FLOOR_TARGET
            target = "met" if ok else "not met"
        else:
            target = "-"
        lines.append(
            f"| {a['robot']} | {a['sensors']} | {a['first_to_1pct'] or 'none'} "
            f"| {_g(a['first_to_1pct_s'])} | {_g(a['first_ratio'])} "
            f"| {a['lowest_final'] or '-'} | {_g(a['lowest_final_median'])} "
            f"| {_g(a['lowest_ratio'])} | {_g(a['floor_median'])} "
            f"| {_g(a['ft_ratio_median'])} / {_g(a['ft_ratio_max'])} | {target} |"
        )
    lines.append("")
    chosen = settings_lines(config)
    if chosen:
        lines += [
            "Settings (grid: set in the grid; rule: chosen by "
            "drakeft.experiments.dynamic.auto from the cell's declared signals; "
            "default: the paper's value in the ideal world):",
            "",
        ]
        lines += [f"- {x.removeprefix('drakeft benchmark: ')}" for x in chosen]
        lines.append("")
    return lines


def headline(rows: list[dict], config: BenchmarkConfig) -> list[dict]:
    """Per sensor setting: the estimator that settles within 1 % first (lowest
    median settling time among those where at least half the seeds settle), the
    one that ends lowest (median final error), and the batch-LS floor."""
    groups = _groups(rows, config)
    result = []
    for s in config.sensors:
        best_t = (math.inf, None)
        best_e = (math.inf, None)
        floor = []
        for e in config.estimators:
            ok = [r for r in groups[s, e] if not r["error"]]
            if not ok:
                continue
            times = [r["time_to_rel_error_1pct"] for r in ok]
            reached = [t for t in times if math.isfinite(t)]
            if len(reached) * 2 >= len(ok):
                t = float(np.median([t if math.isfinite(t) else np.inf for t in times]))
                if t < best_t[0]:
                    best_t = (t, e)
            m = _q([r["final_rel_error"] for r in ok])[0]
            if m < best_e[0]:
                best_e = (m, e)
            floor += [r["batch_ls_rel_error"] for r in ok]
        result.append(
            {
                "sensors": s,
                "first_to_1pct": best_t[1],
                "first_to_1pct_median_s": best_t[0],
                "lowest_final": best_e[1],
                "lowest_final_median": best_e[0],
                "batch_ls_floor_median": _q(floor)[0],
            }
        )
    return result


def _figures(rows, config: BenchmarkConfig, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drakeft.campaigns.results import curve_name

    names = []
    sensors = list(config.sensors)
    labels = list(config.estimators)
    fig, axes = plt.subplots(
        1, len(sensors), figsize=(4.5 * len(sensors), 4), squeeze=False, sharey=True
    )
    for ax, s in zip(axes[0], sensors, strict=True):
        data, floor = [], []
        for e in labels:
            vals = [
                r["final_rel_error"]
                for r in rows
                if r["sensors"] == s and r["estimator"] == e and not r["error"]
            ]
            data.append([v for v in vals if math.isfinite(v) and v > 0] or [np.nan])
            floor += [
                r["batch_ls_rel_error"]
                for r in rows
                if r["sensors"] == s and r["estimator"] == e and not r["error"]
            ]
        ax.boxplot(data, tick_labels=labels)
        m = _q(floor)[0]
        if math.isfinite(m) and m > 0:
            ax.axhline(m, ls="--", c="k", lw=1, label="batch LS (median)")
            ax.legend(loc="lower left", fontsize=8)
        ax.set_yscale("log")
        ax.set_title(f"sensors: {s}")
        ax.tick_params(axis="x", rotation=45)
    axes[0][0].set_ylabel("final relative parameter error")
    fig.tight_layout()
    with atomic_output_file(out / "box_final_error.png", force=True) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    names.append("box_final_error.png")

    fig, axes = plt.subplots(
        1, len(sensors), figsize=(4.5 * len(sensors), 4), squeeze=False, sharey=True
    )
    for ax, s in zip(axes[0], sensors, strict=True):
        for e in labels:
            curves = []
            for r in rows:
                if r["sensors"] == s and r["estimator"] == e and not r["error"]:
                    path = out / "curves" / curve_name(r["cell"])
                    if path.is_file():
                        curves.append(np.load(path))
            if not curves:
                continue
            k = min(c.shape[1] for c in curves)
            t = curves[0][0, :k]
            E = np.array([c[1, :k] for c in curves])
            med = np.median(E, axis=0)
            lo, hi = np.percentile(E, [25, 75], axis=0)
            (line,) = ax.plot(t, med, label=e)
            ax.fill_between(t, lo, hi, color=line.get_color(), alpha=0.25)
        ax.axhline(0.01, ls=":", c="gray", lw=1)
        ax.set_yscale("log")
        ax.set_xlabel("t (s)")
        ax.set_title(f"sensors: {s}")
    axes[0][0].set_ylabel("relative parameter error (median, IQR band)")
    axes[0][-1].legend(fontsize=8)
    fig.tight_layout()
    with atomic_output_file(out / "convergence.png", force=True) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    names.append("convergence.png")
    return names


def write_report(config: BenchmarkConfig, rows: list[dict], out: str | Path) -> Path:
    """Writes DIR/report.md (and its PNG figures) of ``rows``, the rows of the
    grid's cells (one each); returns its path."""
    out = Path(out)
    groups = _groups(rows, config)
    failed = [r for r in rows if r["error"]]
    total_wall = sum(r["wall_time_s"] for r in rows if math.isfinite(r["wall_time_s"]))
    lines = [
        "# Online estimator benchmark",
        "",
        f"{len(rows)} cells: robots {', '.join(config.robots)}; "
        f"{len(config.estimators)} estimators x {len(config.sensors)} sensor "
        f"settings x {len(config.initial_estimates)} initial estimates x "
        f"{len(config.seeds)} seeds; {config.duration:g} s each, estimator period "
        f"{config.time_step:g} s"
        + (
            ""
            if config.sensor_time_step is None
            else f", sensor and plant step {config.sensor_time_step:g} s"
        )
        + f". {len(failed)} failed or diverged. "
        f"Summed cell wall time {total_wall:.0f} s.",
        "",
        "Each cell: the arm tracks its Fourier excitation under Drake's "
        "InverseDynamicsController (exact model, plus the true friction and "
        "armature torques at the reference when the entry declares them: a pure "
        "identification run); the estimator sees the plant's acceleration and "
        "the applied torque plus white noise of std `torque_noise_sigma` (N m), "
        "or, for an entry with other sensor fields, the dynamic experiment's "
        "sensor blocks (encoders, velocity estimate, delay, torque noise) and "
        "its regressor (acceleration or filtered). The final error column is "
        "||Phi_hat - Phi_r|| / ||Phi_r|| over the inertial base parameters; "
        "times are "
        "settling times (the error stays below the threshold until the end); the "
        "validation RMSE is the torque error (N m) on the same path at 0.7x speed; "
        "the batch-LS floor fits all the samples the estimator saw. The update "
        "cost is the wall time of one estimator update event in the run (input "
        "evaluation, i.e. the regressor and the plant's acceleration, included; "
        "machine load included); benchmarks/bench_estimators.py times the "
        "estimator step alone.",
        "",
        "Medians with [25 %, 75 %] quantiles over seeds.",
        "",
    ]
    multi = len(config.robots) > 1 or config.robots != ["baxter"]
    if multi or not all(x.legacy for x in config.sensors.values()):
        lines += _arm_section(rows, config)
    for robot in config.robots if multi else [None]:
        own = rows if robot is None else [r for r in rows if r["robot"] == robot]
        groups = _groups(own, config)
        for s, settings in config.sensors.items():
            title = f"sensors: {s}" if robot is None else f"{robot}, sensors: {s}"
            lines += [
                f"## {title} (torque noise sigma {settings.torque_noise_sigma:g} N m)",
                "",
                "| estimator | kind | final rel. error | settles within 1 % at (s) "
                "| reached 1 % | validation torque RMSE (N m) | batch-LS floor "
                "| update cost (us) |",
                "|---|---|---|---|---|---|---|---|",
            ]
            for e, spec in config.estimators.items():
                ok = [r for r in groups[s, e] if not r["error"]]
                n_all = len(groups[s, e])
                reached = sum(math.isfinite(r["time_to_rel_error_1pct"]) for r in ok)
                lines.append(
                    f"| {e} | {spec.get('kind')} "
                    f"| {_mi([r['final_rel_error'] for r in ok])} "
                    f"| {_mi([r['time_to_rel_error_1pct'] for r in ok])} "
                    f"| {reached}/{n_all} "
                    f"| {_mi([r['torque_rmse_validation'] for r in ok])} "
                    f"| {_mi([r['batch_ls_rel_error'] for r in ok])} "
                    f"| {_mi([r['update_cost_us'] for r in ok])} |"
                )
            lines.append("")
    groups = _groups(rows, config)
    lines += [
        "## Finite time under noise",
        "",
        "Per sensor setting: the estimator whose median settling time within 1 % is "
        "lowest (among those where at least half the seeds settle), the one with "
        "the lowest median final error, and the batch least-squares floor of the "
        "same data (median over all its cells).",
        "",
        "| sensors | first within 1 % | at (s, median) | lowest final error "
        "| median final | batch-LS floor |",
        "|---|---|---|---|---|---|",
    ]
    for h in headline(rows, config):
        lines.append(
            f"| {h['sensors']} | {h['first_to_1pct'] or 'none'} "
            f"| {_g(h['first_to_1pct_median_s'])} | {h['lowest_final'] or '-'} "
            f"| {_g(h['lowest_final_median'])} | {_g(h['batch_ls_floor_median'])} |"
        )
    lines.append("")
    lines += [
        "Per estimator: median settling time within 1 % (seeds that settle / all) "
        "and the median ratio of its final error to the batch-LS floor of the same "
        "cell (1 = as good as keeping all the data).",
        "",
        "| estimator | "
        + " | ".join(f"{s}: t 1 % (s) | {s}: final / LS" for s in config.sensors)
        + " |",
        "|---|" + "---|---|" * len(config.sensors),
    ]
    for e in config.estimators:
        cells = []
        for s in config.sensors:
            ok = [r for r in groups[s, e] if not r["error"]]
            times = [r["time_to_rel_error_1pct"] for r in ok]
            reached = sum(math.isfinite(t) for t in times)
            t_med = (
                float(np.median([t if math.isfinite(t) else np.inf for t in times]))
                if ok
                else math.nan
            )
            ratios = [
                r["final_rel_error"] / r["batch_ls_rel_error"]
                for r in ok
                if r["batch_ls_rel_error"] > 0
            ]
            t_text = "never" if math.isinf(t_med) else _g(t_med)
            cells += [f"{t_text} ({reached}/{len(groups[s, e])})", _g(_q(ratios)[0])]
        lines.append(f"| {e} | " + " | ".join(cells) + " |")
    lines.append("")
    try:
        figures = _figures(rows, config, out)
    except Exception as e:  # a report without figures beats no report
        figures = []
        lines += [f"(figures not drawn: {type(e).__name__}: {e})", ""]
    for name in figures:
        lines += [f"![{name}]({name})", ""]
    if failed:
        lines += ["## Failed or diverged cells", ""]
        lines += [f"- `{r['cell']}`: {r['error']}" for r in failed]
        lines.append("")
    path = out / "report.md"
    with atomic_output_file(path, force=True) as tmp:
        tmp.write_text("\n".join(lines))
    return path
