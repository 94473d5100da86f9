"""Writing results so that a run never loses a user's files or half-writes output.

:func:`atomic_output_dir` gives a run a fresh hidden folder beside the output
folder and renames it into place only when the run succeeded. drakeft marks the
folders it writes with a manifest, :data:`MANIFEST` (written last, listing every
file), and replaces an existing output folder only if it holds that manifest and
nothing else than the files it lists (or is empty), unless ``force`` is given.
Anything else is refused with :class:`OutputError` before any work starts.

A run killed by SIGKILL leaves its hidden ``.NAME.partial-XXXX`` folder behind;
each holds :data:`PARTIAL_MARKER` with the owner's pid, and the next run into the
same place removes those whose owner is gone. :func:`install_signal_handlers`
makes SIGTERM and SIGHUP clean up the way Ctrl-C does.

The package: ``signals``, ``inputs`` (protect_inputs, OutputError), ``folders``
(output folders and their manifest), ``files`` (single output files) and
``json_files`` (write_json).
"""

from drakeft.io.files import atomic_output_file, check_output_file
from drakeft.io.folders import (
    MANIFEST,
    PARTIAL_MARKER,
    atomic_output_dir,
    check_output_dir,
    current_umask,
    partial_file_prefix,
    read_manifest,
    remove_stale_partial_files,
    remove_stale_partials,
    write_manifest,
)
from drakeft.io.inputs import OutputError, check_not_an_input, protect_inputs
from drakeft.io.json_files import write_json
from drakeft.io.signals import (
    Terminated,
    deferred_signals,
    install_signal_handlers,
    raise_if_terminated,
    restore_signal_handlers,
    termination_requested,
)

__all__ = [
    "MANIFEST",
    "PARTIAL_MARKER",
    "OutputError",
    "Terminated",
    "atomic_output_dir",
    "atomic_output_file",
    "check_not_an_input",
    "check_output_dir",
    "check_output_file",
    "current_umask",
    "deferred_signals",
    "install_signal_handlers",
    "partial_file_prefix",
    "protect_inputs",
    "raise_if_terminated",
    "read_manifest",
    "remove_stale_partial_files",
    "remove_stale_partials",
    "restore_signal_handlers",
    "termination_requested",
    "write_json",
    "write_manifest",
]
