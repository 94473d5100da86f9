"""Recorded joint logs: one typed :class:`JointLog` and its readers and writers.

Layer: numerics (no pydrake systems). The package: ``joint_log`` (JointLog,
LogError), ``names`` (the joint-name mapping), ``rows`` (the strict parsing and
bounds), ``npz``, ``csv_log``, ``bag`` (the formats) and ``read`` (read_log).
Formats:

- NPZ: keys ``t`` (K,), ``q`` (K, N), optional ``v`` (K, N), ``tau`` (K, N),
  optional ``joint_names`` (N,) and ``x`` (K, 3) (end-effector position).
  Real numbers only: complex, object (pickled) and text arrays are refused.
- CSV: UTF-8 text (a byte-order mark is skipped), a header
  ``t, q_<joint>..., [v_<joint>...], tau_<joint>...`` (any column order), or any
  header with a column-mapping YAML (:class:`CsvColumns`).
- ROS bags with ``sensor_msgs/JointState`` messages (ROS 1 ``.bag``, ROS 2 sqlite3
  ``.db3`` and MCAP, or a ROS 2 bag folder), through the pure-Python ``rosbags``
  package (optional extra ``drakeft[logs]``). Stamps are the message headers'
  (the bag's receive time where a header stamp is zero).

Units: t in s, q in rad (m for prismatic joints), v in rad/s, tau in N m (N).
Irregular time steps are normal and kept as they are. Bad rows are removed and
counted (``JointLog.removed_rows``, one line per kind in ``JointLog.issues``):
nothing is dropped silently, and nothing is read shifted.

- A CSV row whose cell count differs from the header's (e.g. a decimal comma);
  blank lines are skipped.
- A row with a non-finite entry (a CSV cell that is not a number reads as NaN).
- A duplicate stamp, or one out of order: the rows kept are the longest strictly
  increasing run of stamps (the earliest rows where there is a tie), so one
  stamp in the future removes that row, not every row after it.
- With a robot (:func:`remove_out_of_range`, which ``drakeft identify`` applies):
  q outside the joint range widened by ``POSITION_MARGIN`` (10 %) of its width
  on each side, |v| above ``VELOCITY_FACTOR`` (2) times the velocity limit,
  |tau| above ``EFFORT_FACTOR`` (3) times the effort limit. A joint without a
  limit (infinite) gets no bound. More than half of the rows out of range is
  refused (``MAX_OUT_OF_RANGE_FRACTION``): another robot's log, or degrees.

Refused with a LogError naming the file (and the key or line): an empty,
truncated or corrupt NPZ, a file that is not one, non-UTF-8 text, a CSV cell
longer than the csv module's limit (131,072 characters), and stamps whose median
step is above ``MAX_MEDIAN_STEP`` (0.5 s): they look like ms, us or ns
(:func:`check_time_unit`; give seconds, e.g. ``time_scale: 1e-9`` in a CSV
column map). Nothing is converted behind the user's back.
"""

from drakeft.logs.bag import read_bag, write_bag
from drakeft.logs.csv_log import CsvColumns, read_csv, write_csv
from drakeft.logs.joint_log import JointLog, LogError
from drakeft.logs.names import map_joint_names, parse_joint_names
from drakeft.logs.npz import read_npz, write_npz
from drakeft.logs.read import LOG_FORMATS, read_log
from drakeft.logs.rows import (
    EFFORT_FACTOR,
    MAX_MEDIAN_STEP,
    MAX_OUT_OF_RANGE_FRACTION,
    POSITION_MARGIN,
    VELOCITY_FACTOR,
    check_time_unit,
    clean_rows,
    remove_out_of_range,
)

__all__ = [
    "CsvColumns",
    "JointLog",
    "LogError",
    "clean_rows",
    "read_log",
    "read_npz",
    "read_csv",
    "read_bag",
    "write_npz",
    "write_csv",
    "write_bag",
    "LOG_FORMATS",
    "POSITION_MARGIN",
    "VELOCITY_FACTOR",
    "EFFORT_FACTOR",
    "MAX_MEDIAN_STEP",
    "MAX_OUT_OF_RANGE_FRACTION",
    "check_time_unit",
    "remove_out_of_range",
    "map_joint_names",
    "parse_joint_names",
]
