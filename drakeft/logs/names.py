"""The joint-name mapping: a log's joint names to the robot's (``--joint-names``,
a common prefix/suffix).

Layer: numerics (no pydrake).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from drakeft.logs.joint_log import JointLog, LogError


def _affix(log_name: str, robot_name: str) -> tuple[str, str, str] | None:
    """How ``log_name`` differs from ``robot_name`` by a prefix and/or a suffix:
    ("+", prefix, suffix) if the log adds them, ("-", ...) if it lacks them,
    None if neither name holds the other (or they are equal)."""
    if log_name == robot_name:
        return None
    if robot_name in log_name:
        i = log_name.find(robot_name)
        return ("+", log_name[:i], log_name[i + len(robot_name) :])
    if log_name in robot_name:
        i = robot_name.find(log_name)
        return ("-", robot_name[:i], robot_name[i + len(log_name) :])
    return None


def _affix_text(affix: tuple[str, str, str]) -> str:
    sign, pre, post = affix
    parts = [f"prefix '{pre}'"] * bool(pre) + [f"suffix '{post}'"] * bool(post)
    return ("the log adds " if sign == "+" else "the log drops ") + " and ".join(parts)


def parse_joint_names(spec: str) -> list[str] | dict[str, str]:
    """The value of ``--joint-names``: a comma-separated list (the robot joint
    of each log column, in the log's column order), or a YAML file holding a
    mapping {log joint name: robot joint name}.

    Raises:
        LogError: naming the file or the flag, for an unreadable YAML, a YAML
            that is not a mapping of names, or an empty or duplicated list.
    """
    spec = str(spec)
    path = Path(spec)
    if spec.endswith((".yaml", ".yml")) or path.is_file():
        import yaml

        from drakeft.schema import load_yaml

        try:
            data = load_yaml(path.read_text(encoding="utf-8"))
        except OSError as err:
            raise LogError(
                f"--joint-names {spec}: cannot read ({err.strerror or err})"
            ) from None
        except UnicodeDecodeError as err:
            raise LogError(
                f"--joint-names {spec}: not UTF-8 text (byte "
                f"0x{err.object[err.start]:02x} at offset {err.start})"
            ) from None
        except yaml.YAMLError as err:
            mark = getattr(err, "problem_mark", None)
            at = f" at line {mark.line + 1}" if mark is not None else ""
            problem = getattr(err, "problem", None) or str(err).splitlines()[0]
            raise LogError(
                f"--joint-names {spec}: invalid YAML{at} ({problem})"
            ) from None
        if (
            not isinstance(data, dict)
            or not data
            or not all(
                isinstance(k, (str, int)) and isinstance(v, (str, int))
                for k, v in data.items()
            )
        ):
            raise LogError(
                f"--joint-names {spec}: needs a mapping 'log joint name: robot "
                f"joint name', got {type(data).__name__}"
            )
        mapping = {str(k): str(v) for k, v in data.items()}
        twice = sorted(
            {v for v in mapping.values() if list(mapping.values()).count(v) > 1}
        )
        if twice:
            raise LogError(
                f"--joint-names {spec}: robot joints {twice} are mapped more than once"
            )
        return mapping
    names = [x.strip() for x in spec.split(",")]
    if not all(names):
        raise LogError(
            f"--joint-names {spec!r}: empty name in the list (give a,b,... or a "
            "YAML mapping file)"
        )
    twice = sorted({x for x in names if names.count(x) > 1})
    if twice:
        raise LogError(f"--joint-names {spec!r}: {twice} given more than once")
    return names


def map_joint_names(
    log: JointLog,
    robot_names: Sequence[str],
    given: Sequence[str] | dict[str, str] | None = None,
    robot: str = "the robot",
) -> tuple[JointLog, list[str]]:
    """The log with its columns named and ordered as the robot's joints, and
    the lines that tell the user how (empty when the names already match).

    - ``given`` a list: the robot joint of each log column (the log's order);
      a mapping: {log name: robot name} (other columns keep their names).
    - A log whose file named no joints, with as many columns as the robot has
      joints: read in the robot's order (one warning line).
    - Log names that differ from every robot name by one common prefix and/or
      suffix (``joint1`` and ``panda_joint1``): mapped, one table line per joint.

    Raises:
        LogError: one line naming the log's names and the robot's, for names
            that cannot be mapped (or map ambiguously), or a ``given`` that does
            not fit the log's columns or names joints the robot does not have.
    """
    robot_names = tuple(robot_names)
    where = f"{log.source}: " if log.source else ""
    have = list(log.joint_names)
    n = len(robot_names)

    def rename(new: Sequence[str]) -> JointLog:
        return log.reorder_as(tuple(new), robot_names)

    if given is not None:
        if isinstance(given, dict):
            unknown = [k for k in given if k not in have]
            if unknown:
                raise LogError(
                    f"{where}--joint-names maps log joints {unknown} that the log "
                    f"does not have (the log has {have})"
                )
            new = [given.get(j, j) for j in have]
        else:
            new = list(given)
            if len(new) != len(have):
                raise LogError(
                    f"{where}--joint-names gives {len(new)} names for the log's "
                    f"{len(have)} joint columns {have}"
                )
        named = list(given.values()) if isinstance(given, dict) else new
        alien = [j for j in named if j not in robot_names]
        if alien:
            raise LogError(
                f"{where}--joint-names names {alien}, not joints of {robot} "
                f"{list(robot_names)}"
            )
        missing = [j for j in robot_names if j not in new]
        if missing:
            raise LogError(
                f"{where}--joint-names leaves robot joints {missing} without a "
                f"log column (the log has {have}; {robot} has {list(robot_names)})"
            )
        return rename(new), _table("--joint-names", have, new, robot_names)
    if set(robot_names) <= set(have):
        return log.reorder(robot_names), []
    if not log.named:
        if len(have) != n:
            raise LogError(
                f"{where}the log names no joints and has {len(have)} joint "
                f"columns, {robot} has {n} joints {list(robot_names)}; give "
                "--joint-names a,b,... (the robot joint of each column)"
            )
        return rename(robot_names), [
            f"warning: the log names no joints: its {n} columns are read as {robot}'s "
            f"joints in order ({', '.join(robot_names)})"
        ]
    # names that differ by one common prefix and/or suffix
    by_affix: dict[tuple, dict[str, list[str]]] = {}
    for r in robot_names:
        for h in have:
            a = _affix(h, r)
            if a is not None:
                by_affix.setdefault(a, {}).setdefault(r, []).append(h)
    fits = []
    for a, match in by_affix.items():
        if len(match) == n and all(len(v) == 1 for v in match.values()):
            used = [v[0] for v in match.values()]
            if len(set(used)) == n:
                fits.append((a, match))
    hint = (
        f"the log has {have}, {robot} has {list(robot_names)}; give --joint-names "
        "a,b,... (the robot joint of each log column) or a YAML mapping"
    )
    if not fits:
        raise LogError(f"{where}joint names do not match the robot: {hint}")
    if len(fits) > 1:
        ways = "; ".join(_affix_text(a) for a, _ in fits)
        raise LogError(
            f"{where}joint names map to the robot's in {len(fits)} ways ({ways}): "
            f"{hint}"
        )
    affix, match = fits[0]
    back = {v[0]: r for r, v in match.items()}
    new = [back.get(h, h) for h in have]
    return rename(new), _table(_affix_text(affix), have, new, robot_names)


def _table(why: str, have, new, robot_names) -> list[str]:
    """The mapping as table lines: log name -> robot name."""
    rows = [(a, b) for a, b in zip(have, new, strict=True) if b in robot_names]
    width = max(len("log"), *(len(a) for a, _ in rows))
    lines = [f"joint names mapped ({why}):", f"  {'log':<{width}}  robot"]
    lines += [f"  {a:<{width}}  {b}" for a, b in rows]
    return lines
