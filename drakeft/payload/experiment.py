"""``experiment: payload``: one run, its metrics.json and logs.npz (issue 23).

``run_payload_experiment(config)`` runs drakeft.payload.simulate's loop with
the config's robot, payload events, estimator, sensors and friction, and
(``baseline``, default on) the same loop without any payload, for the tracking
comparison. ``write_payload_run(config, out, ...)`` is what ``drakeft run
cfg.yaml --out D`` does for it: the output folder is drakeft.io's atomic one
(the dynamic experiment's rules: D appears whole or not at all, ``--force``
replaces it), with config.yaml, metrics.json and logs.npz.

metrics.json:

- ``payloads``: per event, ``time``, ``mass``, ``final_mass_rel_error``,
  ``final_com_error_m``, ``final_inertia_rel_error`` (3 x 3 inertia about the
  centre of mass, Frobenius, relative), ``time_to_mass_2pct_s``,
  ``time_to_com_5mm_s`` (s after the event, null if never), and
  ``tracking_rmse`` / ``tracking_rmse_without_payload`` / ``tracking_ratio``
  over [time + tracking_window, next event) (rad);
- ``physically_consistent_every_step`` (every sample's estimate has a
  positive semidefinite pseudo-inertia), ``min_pseudo_inertia_eigenvalue``,
  ``raw_estimate_left_the_cone_steps`` (FT: samples the projection moved),
  ``detected_changes_s`` (the loop times of the estimator's detected
  payload changes, with ``change_threshold``);
- ``tracking_rmse_overall`` (rad, all joints, whole run) and its baseline;
- ``K`` (the gains used), ``diverged`` (null or {time, reason}).

Layer: payload.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from drakeft.excitation import FourierExcitation
from drakeft.online.natural import pseudo_inertia
from drakeft.payload.config import PayloadExperimentConfig, PayloadFiniteTime
from drakeft.payload.simulate import PayloadRun, simulate_payload
from drakeft.robots import load_robot
from drakeft.systems.sensors.delayed_velocity import STENCILS

__all__ = [
    "CONE_TOLERANCE",
    "chosen_settings",
    "run_payload_experiment",
    "write_payload_run",
]

#: A sample is physically consistent when its pseudo-inertia's smallest
#: eigenvalue is >= -CONE_TOLERANCE x max(1, max |P_ij| over the run).
CONE_TOLERANCE = 1e-12


def _excitation(config: PayloadExperimentConfig, model):
    if config.excitation_file:
        return FourierExcitation.load(config.excitation_file), config.excitation_file
    path = model.excitation_file
    if path is None:
        raise ValueError(
            f"excitation_file: robot {model.name} has no shipped excitation; set "
            "excitation_file (drakeft design-excitation --robot ... writes one)"
        )
    return FourierExcitation.load(path), str(path)


def _coulomb(config, model):
    if config.friction.coulomb:
        return list(config.friction.coulomb), "friction.coulomb"
    rc = list(model.config.coulomb_friction)
    return rc, "the robot config's coulomb_friction" if rc else ""


def chosen_settings(config: PayloadExperimentConfig) -> list[str]:
    """One line per setting chosen for an unset field (printed before the run)."""
    model = load_robot(config.robot)
    lines = []
    if not config.excitation_file:
        lines.append(
            f"excitation_file = {_excitation(config, model)[1]} (unset; the "
            "robot's shipped excitation)"
        )
    if not config.K:
        from drakeft.payload.simulate import build_payload_plant, payload_gains

        _, plant, body, _ = build_payload_plant(config.robot)
        K = payload_gains(model, plant, body, config.payloads, config.time_step)
        lines.append(
            f"K = {np.array2string(K, precision=3, separator=', ')} (unset; the "
            "default-gain rule K1 = 2 omega_b diag M(q_ready) with the heaviest "
            "payload held)"
        )
    fc, source = _coulomb(config, model)
    if fc and source != "friction.coulomb":
        lines.append(f"friction.coulomb = {fc} (unset; {source})")
    s = config.sensors
    if s.velocity in STENCILS and s.velocity_window is None:
        lines.append(
            f"sensors.velocity_window = {s.window(config.time_step):g} (unset; "
            "the even number of periods nearest DEFAULT_VELOCITY_WINDOW, 5 ms: "
            "the payload experiment has no window rule)"
        )
    return lines


def _simulate(config: PayloadExperimentConfig, events, K=None) -> PayloadRun:
    model = load_robot(config.robot)
    trajectory, _ = _excitation(config, model)
    if config.trajectory == "pick_and_place":
        from drakeft.payload.motion import PickAndPlace

        trajectory = PickAndPlace(
            trajectory.evaluate(0.0)[0], stops=[p.time for p in config.payloads]
        )
    s, e, f = config.sensors, config.estimator, config.friction
    use_estimate = isinstance(e, PayloadFiniteTime)
    if not use_estimate:
        e = PayloadFiniteTime()
    fc, _ = _coulomb(config, model)
    return simulate_payload(
        config.robot,
        events,
        duration=config.duration,
        time_step=config.time_step,
        law=e.law,
        torque_noise=s.torque_noise_sigma,
        torque_bias=s.torque_bias,
        encoder_resolution=s.encoder_resolution,
        velocity="true" if s.velocity is True else s.velocity,
        velocity_time_constant=s.velocity_time_constant,
        velocity_window=s.window(config.time_step),
        velocity_degree=s.velocity_degree,
        seed=s.seed,
        K=(list(config.K) or None) if K is None else K,
        lambda_=config.lambda_,
        estimator_options={
            "time_constant": e.time_constant,
            "forgetting": e.forgetting,
            "initial_information": e.initial_information,
            "consistent": e.consistent,
            "adaptation_gain": e.adaptation_gain,
            "natural_step": e.natural_step,
            "natural_iterations": 2,
            "prior_radius": e.prior_radius,
            "change_threshold": e.change_threshold,
        },
        accuracy=config.accuracy,
        use_estimate=use_estimate,
        viscous=list(f.viscous) or None,
        coulomb=fc or None,
        coulomb_velocity=f.coulomb_velocity,
        trajectory=trajectory,
    )


def _rmse(run: PayloadRun, a: float, b: float):
    sel = (run.t >= a) & (run.t < b)
    if not np.any(sel):
        return None
    return float(np.sqrt(np.mean((run.q[sel] - run.q_d[sel]) ** 2)))


def run_payload_experiment(
    config: PayloadExperimentConfig, baseline: bool = True
) -> dict:
    """{"metrics": dict, "logs": dict of arrays, "run": PayloadRun}."""
    from drakeft.payload.simulate import payload_metrics

    t0 = time.perf_counter()
    run = _simulate(config, config.payloads)
    empty = None
    if baseline:
        empty = _simulate(config, [], K=run.K)
    wall = time.perf_counter() - t0
    events = payload_metrics(run)
    ends = [e.time for e in run.events[1:]] + [config.duration + 1.0]
    for m, end in zip(events, ends, strict=False):
        a = m["time"] + config.tracking_window
        m["tracking_rmse"] = _rmse(run, a, end)
        m["tracking_rmse_without_payload"] = (
            _rmse(empty, a, end) if empty is not None else None
        )
        m["tracking_ratio"] = (
            m["tracking_rmse"] / m["tracking_rmse_without_payload"]
            if m["tracking_rmse"] is not None and m["tracking_rmse_without_payload"]
            else None
        )
    lam = float(run.min_eigenvalue.min()) if run.t.size else float("nan")
    # On the cone {P >= 0} to rounding: the projection sets negative
    # eigenvalues to 0, and eigvalsh of the result is exact to ~1e-16 x |P|.
    scale = np.abs(pseudo_inertia(run.phi_hat)).max() if run.t.size else 1.0
    consistent = bool(lam >= -CONE_TOLERANCE * max(1.0, float(scale)))
    metrics = {
        "robot": config.robot.name or load_robot(config.robot).name,
        "law": getattr(config.estimator, "law", "none"),
        "payloads": events,
        "physically_consistent_every_step": consistent,
        "min_pseudo_inertia_eigenvalue": lam,
        "raw_estimate_left_the_cone_steps": int(np.sum(run.raw_min_eigenvalue < 0)),
        "detected_changes_s": [float(t) for t in run.change_times],
        "tracking_rmse_overall": _rmse(run, 0.0, config.duration + 1.0),
        "tracking_rmse_overall_without_payload": (
            _rmse(empty, 0.0, config.duration + 1.0) if empty is not None else None
        ),
        "K": run.K.tolist(),
        "diverged": run.diverged or (empty.diverged if empty is not None else None),
        "wall_time_s": wall,
    }
    logs = {
        "t": run.t,
        "phi_hat": run.phi_hat,
        "phi_true": run.phi_true,
        "q": run.q,
        "q_d": run.q_d,
        "tau": run.tau,
        "min_eigenvalue": run.min_eigenvalue,
    }
    if empty is not None:
        logs["q_without_payload"] = empty.q
    return {"metrics": metrics, "logs": logs, "run": run}


def write_payload_run(config: PayloadExperimentConfig, args, config_file) -> int:
    """``drakeft run`` of a payload config (args: the parsed ``run`` command:
    out, force, seeds, meshcat, html): prints the chosen settings, runs, writes
    out/{config.yaml, metrics.json, logs.npz} atomically. Returns the exit code
    (3: diverged, results written). --seeds, --meshcat and --html are not
    implemented for it: a ConfigError (exit 2) before anything runs."""
    import sys

    from pydrake.common.yaml import yaml_dump_typed

    from drakeft.io import atomic_output_dir, check_output_dir, write_json
    from drakeft.schema import ConfigError

    for flag in ("seeds", "meshcat", "html"):
        if getattr(args, flag, None):
            raise ConfigError(
                config_file, "experiment",
                f"--{flag} is not available for experiment: payload",
            )  # fmt: skip
    out, force = args.out, args.force
    check_output_dir(out, force)
    for line in chosen_settings(config):
        print(f"drakeft run: {line}", file=sys.stderr)
    with atomic_output_dir(out, force, command="run") as tmp:
        (tmp / "config.yaml").write_text(yaml_dump_typed(config))
        result = run_payload_experiment(config)
        metrics = dict(result["metrics"])
        metrics["experiment"] = "payload"
        metrics["config_file"] = str(config_file)
        np.savez_compressed(
            Path(tmp) / "logs.npz",
            **{f"run/{k}": np.asarray(v) for k, v in result["logs"].items()},
        )
        write_json(tmp / "metrics.json", metrics)
    diverged = metrics["diverged"]
    if diverged:
        print(
            f"drakeft: run diverged at t = {diverged['time']:.3g} s: "
            f"{diverged['reason']}; results so far in {out}",
            file=sys.stderr,
        )
        return 3
    print(f"drakeft run: wrote {out}", file=sys.stderr)
    return 0
