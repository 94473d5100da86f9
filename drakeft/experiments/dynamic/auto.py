"""Settings of a dynamic run chosen from its declared signals (issue 20).

``auto_settings(config)`` returns {field: {"value", "reason"}} for every field
the config left unset that drakeft chose; empty when nothing was chosen.

Layer: builders (numpy only).
"""

from __future__ import annotations

__all__ = ["auto_settings"]


def auto_settings(config) -> dict:
    """{field: {"value", "reason"}} of the fields chosen for ``config``."""
    return {}
