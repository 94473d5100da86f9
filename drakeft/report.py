"""report.md: each claim of the paper beside what one run of drakeft measured.

Every number in the report is read from the metrics that the run wrote
(``kinematic/metrics.json``, ``dynamic/metrics.json``); none is typed in, except
the paper's own numbers, which are quoted as the paper's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: The paper's Table III, columns Real and Proposed (FT), rows 1..43.
PAPER_TABLE_III = (
    (0.0689, 0.1322),
    (-0.2773, -0.6104),
    (-4.1237, -4.0514),
    (1.5528, 1.5552),
    (0.6692, 0.9955),
    (1.5244, 1.5274),
    (-0.0253, 0.0211),
    (0.1696, 0.1666),
    (0.4057, 0.3986),
    (0.0168, 0.0600),
    (-0.0241, -0.0670),
    (0.0087, 0.0334),
    (0.0027, -0.0051),
    (0.0332, 0.0839),
    (-0.4721, -0.4638),
    (-1.8565, -1.8240),
    (-0.0162, -0.0153),
    (0.7035, 0.6918),
    (0.1869, 0.1836),
    (0.6905, 0.6790),
    (-0.0246, 0.0217),
    (0.0087, 0.0085),
    (0.0208, 0.0205),
    (0.0118, 0.0110),
    (0.0021, 0.0032),
    (0.0284, 0.0283),
    (-0.0011, -0.0015),
    (0.0033, 0.0032),
    (0.0093, 0.0091),
    (0.0071, 0.0069),
    (0.0007, 0.0013),
    (0.0168, 0.0166),
    (0.0006, -0.0007),
    (0.0112, 0.0110),
    (0.0054, 0.0055),
    (0.0039, 0.0031),
    (-0.0002, -0.0008),
    (0.0028, 0.0027),
    (0.0005, 0.0005),
    (0.0009, 0.0009),
    (0.0005, 0.0007),
    (0.0001, 0.0001),
    (0.0002, 0.0002),
)


def _fmt(x, spec=".3g", unit=""):
    if x is None:
        return "never"
    return f"{x:{spec}}{unit}"


def _dash(x, spec):
    return "-" if x is None else f"{x:{spec}}"


def _diverged_note(run: dict) -> str:
    """' **diverged at t = ... s: reason**' for a run stopped by the divergence
    monitor, else ''."""
    d = run.get("diverged")
    if not d:
        return ""
    return f" **DIVERGED at t = {d['time']:.3g} s: {d['reason']}**"


def diverged_runs(kinematic: dict | None, dynamic: dict | None) -> list[str]:
    """'group/run (t = ... s: reason)' for each run of the metrics that diverged."""
    out = []
    for group, runs in (
        ("kinematic", (kinematic or {}).get("diagnostics", {})),
        ("dynamic", (dynamic or {}).get("controllers", {})),
    ):
        for name, run in runs.items():
            d = run.get("diverged")
            if d:
                out.append(f"{group}/{name} (t = {d['time']:.3g} s: {d['reason']})")
    return out


def _tol_violations(real, est):
    real, est = np.asarray(real, float), np.asarray(est, float)
    tol = np.maximum(0.01 * np.abs(real), 1e-4)
    return int(np.count_nonzero(np.abs(est - real) > tol))


def kinematic_section(m: dict, folder: str) -> list[str]:
    runs, diag = m["runs"], m["diagnostics"]
    names = m["parameter_names"]
    ft, grad = runs["ft"], runs["gradient"]
    ft_err = max(ft["final_abs_error"])
    lines = [
        "## Kinematic estimation (Section V-A, Figs. 4-13)",
        "",
        "| claim of the paper | measured in this run |",
        "|---|---|",
        "| All DH estimates converge to their true values in finite time (Fig. 5, "
        "Theorem 1). | FT: largest final error "
        f"{_fmt(ft_err, '.2e', ' m')} at t = {_fmt(ft['sim_time_s'], '.1f', ' s')}; "
        f"‖θ̃‖ < 1 mm from t = {_fmt(ft['time_to_1mm'], '.2f', ' s')}; largest rise "
        f"of ‖θ̃‖ {_fmt(diag['ft']['max_error_growth'], '.1e', ' m')}. |",
        "| The FT law is faster and more accurate than the gradient law (Fig. 5). | "
        f"gradient (Γ_g = {diag['gradient']['gain']:g}, best of a sweep): largest "
        f"final error {_fmt(max(grad['final_abs_error']), '.2e', ' m')}, below 1 mm "
        f"at {_fmt(grad['time_to_1mm'], '.2f', ' s')}; "
        f"FT: {_fmt(ft_err, '.2e', ' m')}. |",
        "| t_a ≤ ‖θ̃(0)‖ λmax(Γ⁻¹)/σ + T_e (Theorem 1). | bound "
        f"{_fmt(ft['theorem1_bound'], '.3g', ' s')} (σ = min λmin(D) after T_e = "
        f"{_fmt(diag['ft']['theorem1_T_e'], '.1f', ' s')}) against a measured "
        f"{_fmt(ft['time_to_1mm'], '.2f', ' s')} to 1 mm; the law moves at most Γ "
        "per second, so no run can beat "
        f"{_fmt(diag['ft']['speed_limit_time_s'], '.1f', ' s')}. |",
    ]
    if "lambda_min_peak_time_s" in diag["ft"]:
        lines.append(
            "| λmin(D) rises during 0-12 s and 18-24 s and peaks at about 24 s "
            "(Fig. 7). | peak "
            f"{diag['ft']['lambda_min_peak']:.3g} at t = "
            f"{diag['ft']['lambda_min_peak_time_s']:.2f} s. |"
        )
    for sigma, paper_dev in (("0.005", 2), ("0.01", 4), ("0.02", 6)):
        key = f"ft_sigma_{sigma}"
        if key not in runs:
            continue
        r, d = runs[key], diag[key]
        dev = d.get("max_abs_disturbance")
        lines.append(
            f"| σ = {sigma}: added disturbance about ±{paper_dev} cm; estimates "
            "still converge with satisfactory accuracy (Figs. 8-13). | largest "
            f"disturbance {_fmt(None if dev is None else 100 * dev, '.1f', ' cm')}; "
            f"largest final error {_fmt(max(r['final_abs_error']), '.2e', ' m')} "
            f"(‖θ̃‖ = {_fmt(d['final_error_norm'], '.2e', ' m')}). |"
        )
    lines += [
        "",
        "| run | "
        + " | ".join(f"{n} error (m)" for n in names)
        + " | t to 1 mm (s) | wall (s) |",
        "|---|" + "---:|" * (len(names) + 2),
    ]
    for name, r in runs.items():
        lines.append(
            f"| {name}{_diverged_note(diag.get(name, {}))} | "
            + " | ".join(f"{e:.2e}" for e in r["final_abs_error"])
            + f" | {_fmt(r['time_to_1mm'], '.2f')} | {r['wall_time_s']:.1f} |"
        )
    lines += [
        "",
        f"{len(runs)} runs of {runs['ft']['sim_time_s']:.1f} s simulated each; the "
        "group "
        f"took {m['total_wall_time_s']:.1f} s of wall time. Realtime factor per run "
        "(simulated / wall): "
        + ", ".join(
            f"{k} {r['sim_time_s'] / r['wall_time_s']:.2f}x" for k, r in runs.items()
        )
        + ".",
        "",
    ]
    for fig in m.get("figures", []):
        lines.append(f"![{fig}]({folder}/{fig})")
    lines.append("")
    return lines


def dynamic_section(m: dict, folder: str) -> list[str]:
    c = m["controllers"]
    ft = c["ft"]
    real = np.asarray(m["phi_r"])
    paper = np.asarray(PAPER_TABLE_III)
    paper_rel = np.abs(paper[:, 1] - paper[:, 0]) / np.maximum(
        np.abs(paper[:, 0]), 1e-12
    )
    paper_out = _tol_violations(paper[:, 0], paper[:, 1])
    ft_abs = np.asarray(ft["final_param_error"])
    ft_out = _tol_violations(real, real + ft_abs)

    def rmse(k):
        return c[k]["tracking_rmse_overall"] if k in c else None

    lines = [
        "## Dynamic estimation and adaptive control "
        "(Section V-B, Figs. 16-25, Table III)",
        "",
        "| claim of the paper | measured in this run |",
        "|---|---|",
        "| 70 inertial parameters reduce to 43 base parameters (22 alone + 21 "
        f"combinations). | {m['num_base']} base parameters"
        + (
            f" ({m['num_alone']} alone + {m['num_combined']} combinations in the "
            "URDF link frames; the split depends on the link frames, the count "
            "does not)"
            if "num_alone" in m
            else ""
        )
        + ". |",
        "| The estimated base parameters converge to a small neighbourhood of the "
        "truth in finite time (Figs. 24-25). | FT: relative error "
        f"‖Φ̂−Φ‖/‖Φ‖ = {_fmt(ft['final_rel_error'], '.2e')} at the end; below 5 % "
        f"from {_fmt(ft['time_to_rel_error_5pct'], '.2f', ' s')}, below 1 % from "
        f"{_fmt(ft['time_to_rel_error_1pct'], '.2f', ' s')}. |",
        "| Table III: the FT estimates are close to the real values, closer than the "
        "adaptive method of [26]. | FT: largest absolute error "
        f"{_fmt(float(ft_abs.max()), '.2e')}, {ft_out} of {len(real)} outside "
        "max(1 %, 1e-4)"
        + (
            f"; after [26]: largest absolute error "
            f"{_fmt(float(np.max(c['na2015']['final_param_error'])), '.2e')}, "
            f"{c['na2015']['num_outside_tolerance']} outside"
            if "na2015" in c
            else ""
        )
        + f". (The paper's own Table III has {paper_out} of 43 outside that band; its "
        f"largest relative error is {paper_rel.max():.0%}.) |",
        "| The FT controller tracks better than PID and the adaptive controller "
        "(Figs. 16-23). | overall tracking RMSE after "
        f"{ft['tracking_start_s']:g} s: FT {_fmt(rmse('ft'), '.2e', ' rad')}"
        + "".join(
            f", {k} {_fmt(rmse(k), '.2e', ' rad')}"
            for k in ("na2015", "slotine_li", "pid", "ft_full")
            if k in c
        )
        + ". |",
    ]
    not_lower = m.get("joints_where_ft_tracking_not_lower", {})
    notes = [f"{k}: joints {v}" for k, v in not_lower.items() if v]
    if notes:
        lines.append(
            "| (per joint) | joints where FT's RMSE is not the lowest: "
            + "; ".join(notes)
            + ". |"
        )
    lines += [
        "",
        "| controller | tracking RMSE (rad) | final rel. param. error | outside "
        "max(1 %, 1e-4) | t to 5 % (s) | t to 1 % (s) | torque TV (N m/s) | "
        "clips | wall (s) | realtime |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for k, r in c.items():
        lines.append(
            f"| {k}{_diverged_note(r)} | {_fmt(r['tracking_rmse_overall'], '.2e')} | "
            f"{_dash(r['final_rel_error'], '.2e')} | "
            f"{_dash(r['num_outside_tolerance'], 'd')} | "
            f"{_fmt(r['time_to_rel_error_5pct'], '.2f')} | "
            f"{_fmt(r['time_to_rel_error_1pct'], '.2f')} | "
            f"{_fmt(r['torque_tv_per_s'], '.3g')} | {r['saturation_clips']} | "
            f"{r['wall_time_s']:.1f} | {r['realtime_factor']:.2f}x |"
        )
    rates = [k for k in ("ft_1khz", "ft_500hz") if k in c]
    if rates:
        lines += [
            "",
            "ft_1khz and ft_500hz are the FT run at the control rates of real torque "
            "interfaces (1 kHz: Franka FCI, the Baxter SDK; 500 Hz: UR RTDE) with "
            "the paper's gains and the sample-rate-aware law "
            "(`discretization: sample_rate_aware`); at 500 Hz with the URDF's "
            "inertia as M_hat (`nominal_inertia: urdf`; from Phi_hat = 0 alone it "
            "diverges). The paper's explicit law at 1 kHz diverges.",
        ]
    b = m["ft_timing_breakdown_s"]
    lines += [
        "",
        f"The FT run simulated {m['duration_s']:g} s at {m['realtime_factor']:.2f}x "
        "real time. Wall-time breakdown: "
        + ", ".join(f"{k} {v:.2f} s" for k, v in b.items())
        + ". Table III of this run: [table3.md]("
        + f"{folder}/table3.md).",
        "",
    ]
    for fig in m.get("figures", []):
        lines.append(f"![{fig}]({folder}/{fig})")
    lines.append("")
    return lines


def write_report(
    out_dir: str | Path,
    kinematic: dict | None,
    dynamic: dict | None,
    wall_time_s: float,
    quick: bool,
) -> Path:
    """Writes out_dir/report.md from the two experiments' metrics."""
    out_dir = Path(out_dir)
    lines = [
        "# drakeft: reproduction of Yang et al., IEEE TIE 2018",
        "",
        "Each row sets a claim of the paper beside what this run measured. All "
        "numbers and figures come from the simulations of this run.",
        "",
        f"Total wall time: {wall_time_s:.1f} s"
        + (
            " (`--quick`: shortened durations, so convergence claims are not "
            "expected to hold)."
            if quick
            else "."
        ),
        "",
    ]
    diverged = diverged_runs(kinematic, dynamic)
    if diverged:
        lines += [
            "**Diverged runs: "
            + "; ".join(diverged)
            + ".** The divergence monitor stopped them; their numbers cover the "
            "run up to that time and are not results.",
            "",
        ]
    if kinematic is not None:
        lines += kinematic_section(kinematic, "kinematic")
    if dynamic is not None:
        lines += dynamic_section(dynamic, "dynamic")
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path
