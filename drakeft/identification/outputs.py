"""Files of an identification run: identification.json, identified.urdf,
figures and report.md (built only from the result's numbers)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drakeft.io import write_json

__all__ = ["write_outputs"]


def write_outputs(result, out: Path) -> None:
    """Writes every output of ``result`` (an IdentificationResult) into ``out``."""
    data = result.to_json()
    urdf_written = False
    if "physical" in result.methods:
        from drakeft.identification.urdf import write_identified_urdf

        write_identified_urdf(
            result.model,
            result.methods["physical"].theta,
            out / "identified.urdf",
            comment=(
                f"drakeft identify: physically consistent inertias of "
                f"{result.robot} from {result.log.source}"
            ),
        )
        urdf_written = True
    data["identified_urdf"] = "identified.urdf" if urdf_written else None
    data["identified_robot"] = None
    if urdf_written:
        write_identified_robot(
            result, out / "identified_robot.yaml", Path("identified.urdf")
        )
        data["identified_robot"] = "identified_robot.yaml"
    figures = _figures(result, out)
    data["figures"] = figures
    write_json(out / "identification.json", data)
    (out / "report.md").write_text(_report(result, data, figures))


def write_identified_robot(result, path: Path, urdf: Path) -> None:
    """identified_robot.yaml: a drakeft.robots.RobotConfig of identified.urdf
    (``urdf``, relative to the YAML's folder, as every path of a robot YAML
    is, so the output folder can be moved), mounted as the identified
    robot, with the URDF's damping (viscous friction) and rotor inertia
    (armature) kept in the plant, and the identified Coulomb friction as the
    RobotConfig field ``coulomb_friction`` (Drake's URDF has none; it is also
    in identification.json, methods.physical.friction). Negative identified
    Coulomb values (a fit can give them on a joint that hardly moves) are
    written as 0, the field's floor. A Stribeck term of the identification
    (identification.json's smoothing.stribeck, when adopted) is the field
    ``stribeck`` (drakeft.robots.StribeckFriction: excess_coulomb f_s,
    velocity v_s and the identification's tanh velocity v_c), each f_s
    raised to at least -coulomb_friction (the friction at v -> 0 opposes
    the motion); without one the file has no ``stribeck``."""
    config = result.model.robot.config
    parts = result.model.split(result.methods["physical"].theta)
    fc = np.maximum(parts["fc"], 0.0)

    def flow(values) -> str:
        return "[" + ", ".join(repr(float(x)) for x in values) + "]"

    lock = "{" + ", ".join(f"{k}: {float(v)!r}" for k, v in config.lock.items()) + "}"
    ready = config.ready
    if isinstance(ready, dict):
        ready = "{" + ", ".join(f"{k}: {float(v)!r}" for k, v in ready.items()) + "}"
    else:
        ready = flow(ready)
    joints = ", ".join(result.model.joint_names)
    text = f"""\
# drakeft identify: {result.robot} identified from {result.log.source}
# (physically consistent fit). A drakeft.robots.RobotConfig: give this file's
# path as `robot:` of an experiment YAML, or as --robot of drakeft identify and
# drakeft validate, or as `prior:` of a dynamic experiment (the controller's
# initial estimate). identified.urdf holds the inertias, the viscous friction
# (joint damping, N m s/rad) and the armature (drake:rotor_inertia, kg m^2);
# coulomb_friction (N m, chain order) is the identified Coulomb friction.
# Joints (chain order): {joints}
# torque_offset: {flow(parts["fo"])}
name: {result.robot}_identified
urdf: {str(urdf)!r}
base: {config.base!r}
end_effector: {config.end_effector!r}
lock: {lock}
ready: {ready}
joint_damping: keep
rotor_inertia: keep
coulomb_friction: {flow(fc)}
"""
    entry = (result.smoothing or {}).get("stribeck") or {}
    if entry.get("velocity_rad_s") is not None:
        fs = np.maximum(np.asarray(entry["excess_coulomb_nm"], dtype=float), -fc)
        text += f"""\
# stribeck: the identified stick-slip friction above the Coulomb level, per
# joint f_s tanh(v / coulomb_velocity) exp(-(v / velocity)^2) (f_s N m, rad/s)
stribeck:
  excess_coulomb: {flow(fs)}
  velocity: {float(entry["velocity_rad_s"])!r}
  coulomb_velocity: {float(result.model.coulomb_velocity)!r}
"""
    path.write_text(text)


def read_coulomb_friction(path: Path) -> list[float] | None:
    """The ``coulomb_friction`` of an identified_robot.yaml (the RobotConfig
    field; the ``# coulomb_friction: [...]`` comment of the files written
    before it was one); None if it has neither."""
    from drakeft.robots import read_robot_yaml

    data = read_robot_yaml(path)
    if isinstance(data, dict) and data.get("coulomb_friction"):
        return [float(x) for x in data["coulomb_friction"]]
    for line in Path(path).read_text().splitlines():
        if line.startswith("# coulomb_friction: ["):
            body = line.split("[", 1)[1].rstrip("]")
            return [float(x) for x in body.split(",") if x.strip()]
    return None


def _save(fig, out: Path, name: str, ax=None) -> str:
    """Saves and closes ``fig`` as out/name (after the legend and the grid of
    ``ax``, if given); returns name."""
    import matplotlib.pyplot as plt

    if ax is not None:
        ax.legend(fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    return name


def _row(before: list[str], values, after: list[str]) -> str:
    """A markdown table row: the cells ``before``, each value as .3g, ``after``."""
    cells = [*before, *(f"{x:.3g}" for x in values), *after]
    return "| " + " | ".join(cells) + " |"


def _figures(result, out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    val = result.validation_log
    n = val.num_joints
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.6 * n + 1), sharex=True)
    axes = np.atleast_1d(axes)
    t = val.t - result.log.t[0]
    for j, ax in enumerate(axes):
        ax.plot(t, val.tau[:, j], color="0.6", lw=0.6, label="measured")
        ax.plot(t, result.nominal_predicted[:, j], "k--", lw=0.8, label="nominal URDF")
        for name, r in result.methods.items():
            ax.plot(t, r.predicted[:, j], lw=0.8, label=name)
        ax.set_ylabel(f"{val.joint_names[j]}\n(N m)", fontsize=7)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7, ncol=5, loc="upper right")
    axes[-1].set_xlabel("t (s), held-out part")
    fig.suptitle("Measured vs predicted torque on the validation part", fontsize=9)
    names.append(_save(fig, out, "validation_torque.png"))
    curve = (result.smoothing or {}).get("cv_curve")
    if curve:
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.semilogx(curve["cutoff_hz"], curve["cv_torque_rmse"], "o-", lw=1)
        best = result.smoothing["cutoff_hz"]
        k = curve["cutoff_hz"].index(best)
        ax.semilogx([best], [curve["cv_torque_rmse"][k]], "r*", ms=12,
                    label=f"chosen: {best:g} Hz")  # fmt: skip
        ax.set_xlabel("cut-off of the parallel zero-phase filter (Hz)")
        ax.set_ylabel("blocked CV torque RMSE (N m)")
        ax.set_title(
            f"Cut-off chosen by {curve['folds']}-fold blocked cross-validation "
            "(identification part)",
            fontsize=8,
        )
        names.append(_save(fig, out, "cv_curve.png", ax))
    online = result.methods.get("online")
    if online is not None and online.history is not None:
        h = online.history
        est = h["estimate"]
        final = online.fit.values
        fig, ax = plt.subplots(figsize=(7, 3.5))
        err = np.linalg.norm(est - final, axis=1) / max(np.linalg.norm(final), 1e-300)
        ax.semilogy(h["t"] - result.log.t[0], np.maximum(err, 1e-16), label="to final")
        if "batch" in result.methods:
            b = result.methods["batch"].fit.values
            eb = np.linalg.norm(est - b, axis=1) / max(np.linalg.norm(b), 1e-300)
            ax.semilogy(
                h["t"] - result.log.t[0], np.maximum(eb, 1e-16), label="to batch"
            )
        ax.set_xlabel("t (s)")
        ax.set_ylabel("relative distance of the estimate")
        ax.set_title("Online (finite-time) estimate converging", fontsize=9)
        names.append(_save(fig, out, "online_convergence.png", ax))
    return names


def _report(result, data: dict, figures: list[str]) -> str:
    lines = [f"# Identification of {result.robot}", ""]
    log = data["log"]
    ts = log["time_step_s"]
    lines += [
        f"Log: `{log['source']}`, {log['samples']} samples over "
        f"{log['duration_s']:.3f} s; time steps {1e3 * ts['min']:.3g} / "
        f"{1e3 * ts['median']:.3g} / {1e3 * ts['max']:.3g} ms (min / median / max); "
        f"velocity {'logged' if log['has_velocity'] else 'from q'}.",
        f"Removed rows: {data['removed_rows']}."
        + ("" if not log["issues"] else " " + "; ".join(log["issues"]) + "."),
        f"Identification: first {100 * (1 - result.validate_fraction):.0f} % "
        f"({data['identification_samples']} samples); validation: last "
        f"{100 * result.validate_fraction:.0f} % ({data['validation_samples']} "
        "samples).",
        f"Model: {data['model']['num_standard']} standard parameters "
        f"(friction {'on' if data['model']['friction'] else 'off'}, armature "
        f"{'on' if data['model']['armature'] else 'off'}), "
        f"{data['model']['num_base']} base; excitation rank "
        f"{data['excitation']['rank']}, condition "
        f"{data['excitation']['condition']:.3g} (column-scaled).",
        "",
        "## Held-out torque RMSE (N m)",
        "",
    ]
    joints = list(result.model.joint_names)
    header = "| model | overall | vs nominal | " + " | ".join(joints) + " | time (s) |"
    lines += [header, "|" + "---|" * (len(joints) + 4)]
    nominal = data["nominal_validation"]
    lines.append(
        _row(
            ["nominal URDF", f"{nominal['torque_rmse_overall']:.4g}", "1"],
            nominal["torque_rmse"],
            ["-"],
        )
    )
    for name, m in data["methods"].items():
        v = m["validation"]
        lines.append(
            _row(
                [
                    name,
                    f"{v['torque_rmse_overall']:.4g}",
                    f"{v['improvement_over_nominal']:.3g}x better",
                ],
                v["torque_rmse"],
                [f"{m['wall_time_s']:.2f}"],
            )
        )
    sm = data.get("smoothing") or {}
    if sm.get("cutoff_hz") is not None:
        how = sm.get("chosen_by", "")
        lines += [
            "",
            f"Smoothing: {sm['method']}, order {sm['order']}, cut-off "
            f"{sm['cutoff_hz']:g} Hz ({how}; Nyquist {sm['nyquist_hz']:.4g} Hz).",
            "",
            "Held-out torque RMSE against the filtered torque (N m; the filtered "
            "prediction):",
            "",
            "| model | overall | " + " | ".join(joints) + " |",
            "|" + "---|" * (len(joints) + 2),
        ]
        filtered = {"nominal URDF": data["nominal_validation_filtered"]}
        filtered.update(
            (name, m["validation_filtered"]) for name, m in data["methods"].items()
        )
        for name, v in filtered.items():
            lines.append(
                _row([name, f"{v['torque_rmse_overall']:.4g}"], v["torque_rmse"], [])
            )
    lines += [
        "",
        "Shared smoothing and regressor evaluation: "
        f"{data['preprocessing_wall_time_s']:.2f} s; "
        f"total {data['wall_time_s']:.2f} s.",
        "",
    ]
    if data.get("identified_urdf"):
        lines += [
            "`identified.urdf`: the robot's URDF with the physical fit's inertias "
            "(pseudo-inertias positive definite), joint damping (viscous "
            "friction) and drake:rotor_inertia (armature); "
            "`identified_robot.yaml`: the robot config of it (with the Coulomb "
            "friction as `coulomb_friction`, and the Stribeck term, if one was "
            "identified, as `stribeck`).",
            "",
        ]
    for f in figures:
        lines += [f"![{f}]({f})", ""]
    lines += ["## Base parameters", ""]
    names = (
        list(data["methods"].values())[0]["base_parameters"]["names"]
        if data["methods"]
        else []
    )
    cols = list(data["methods"])
    lines += [
        "| parameter | " + " | ".join(cols) + " |",
        "|" + "---|" * (len(cols) + 1),
    ]
    for k, pname in enumerate(names):
        cells = []
        for c in cols:
            bp = data["methods"][c]["base_parameters"]
            s = bp["std"][k]
            cells.append(
                f"{bp['values'][k]:.5g}" + ("" if s is None else f" ± {s:.2g}")
            )
        lines.append(f"| `{pname}` | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
