"""Config fields added after runs were written, and the value every run had before they existed.

A run folder's ``config.json`` (and a published cell's record) from before such a field lacks it; comparing it
with today's config (which has the field at that old value) must still say "the same run". Both the resume check
(:func:`inferact.track.train_command.identity`) and the published cells' digest
(:func:`inferact.harness.publish.config_digest`) drop each of these fields while it holds its legacy value.
"""

from __future__ import annotations

LEGACY_DEFAULT_KEYS = {("generator", "normalize_advantages"): True, ("prior", "seat_depth"): None,
                       ("env", "max_penetration"): None, ("env", "penetration_grace_steps"): 2,
                       ("window_starts",): "uniform", ("prior", "rest_by_pose"): False,
                       ("prior", "height_scale"): 0.0}
"""(dotted path as a tuple) -> the value every run had before the field was added."""


def drop_legacy_defaults(d: dict) -> dict:
    """``d`` (a config dict, changed in place and returned) without the :data:`LEGACY_DEFAULT_KEYS` fields that hold
    their legacy value."""
    for keys, legacy in LEGACY_DEFAULT_KEYS.items():
        node = d
        for k in keys[:-1]:
            node = node.get(k) if isinstance(node, dict) else None
        if isinstance(node, dict) and keys[-1] in node and node[keys[-1]] == legacy:
            node.pop(keys[-1])
    return d
