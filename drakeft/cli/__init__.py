"""The ``drakeft`` command: reproduce the paper, run one experiment, describe the model.

drakeft reproduce [--out DIR] [--force] [--quick] [--jobs N] [--meshcat] [--html FILE]
drakeft run CONFIG.yaml [--out DIR] [--force] [--duration S] [--seeds N]
            [--meshcat] [--html FILE]
drakeft model [--robot NAME|FILE.yaml|FILE.urdf]
drakeft design-excitation --robot NAME|FILE.yaml --out FILE.yaml [--force]
            [--time-step S] ...
drakeft benchmark BENCH.yaml --out DIR [--force] [--workers N | --scheduler ADDRESS]
            [--resume]
drakeft identify LOG --robot NAME|ROBOT.yaml --out DIR [--force] [--method ...]
    (see drakeft.identification.command)
drakeft drive / sim-driver (see drakeft.drive.command)

Every file or folder a command writes follows one discipline (drakeft.io): an
output folder is replaced only if drakeft wrote it (its manifest), a single file
(--html, design-excitation --out) only with --force; both are checked before the
work starts and written atomically, and no signal leaves half-written results.
No output is, or replaces a folder holding, one of the command's inputs (even
with --force).

Exit status: 0 success; 2 bad config, bad flag, bad log or robot, or an output
that drakeft will not replace; 3 a run diverged (results so far are written,
metrics.json says when and why); 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP (nothing is
written). drakeft benchmark: 2 bad grid, a foreign or damaged results.csv, an
existing results.csv without --resume, or a campaign already running on --out;
1 an unreachable scheduler; 130/143/129 on a signal (the finished cells stay in
results.csv; continue with --resume).

The package: ``entry`` (main: the parser and the dispatch), ``model``,
``excitation`` (design-excitation), ``experiments`` (reproduce, run) and
``meshcat`` (--meshcat, --html); identify, validate, benchmark, drive and
sim-driver register their parsers from their own packages.
"""

from drakeft.cli.entry import main

__all__ = ["main"]
