"""What kind of run a folder holds, recorded in its ``config.json`` under ``"kind"``.

Every training command writes it beside its configuration (``track``, ``layout``; the SUMMON commands write
``summon`` and ``summon_physics`` in their own folder's ``config.json`` and ``track`` in ``tracker/``), so readers
(playback, the run index, suite labels) look it up instead of guessing from which keys a config happens to have.
Folders written before the kind was recorded are still read: :func:`run_kind` falls back to the old guess.
The kind is not part of a run's configuration: :func:`without_kind` strips it before a config is compared or
rebuilt, so adding it changed no run's identity or digest.
"""

from __future__ import annotations

from inferact.errors import InferactError

KIND_KEY = "kind"
RUN_KINDS = ("track", "layout", "summon", "summon_physics")
"""track: ``inferact track train``; layout: ``inferact layout train``; summon / summon_physics: the baselines."""


def with_kind(config: dict, kind: str) -> dict:
    """``config`` (a run's resolved configuration as a dict) with its run kind first."""
    if kind not in RUN_KINDS:
        raise InferactError(f"unknown run kind {kind!r}; use one of {', '.join(RUN_KINDS)}")
    return {KIND_KEY: kind, **without_kind(config)}


def without_kind(config: dict) -> dict:
    """A copy of ``config`` without the run kind (what identifies and rebuilds the run)."""
    return {k: v for k, v in config.items() if k != KIND_KEY}


def run_kind(config: dict) -> str:
    """The kind a ``config.json`` records; for a folder from before it was recorded, the kind its keys imply
    (a layout run's config has ``variant`` and ``generator``; a tracker's has neither)."""
    kind = config.get(KIND_KEY)
    if kind is None:
        return "layout" if "variant" in config and "generator" in config else "track"
    if kind not in RUN_KINDS:
        raise InferactError(f"config.json names an unknown run kind {kind!r} (known: {', '.join(RUN_KINDS)}); "
                            "it was not written by this version of inferact")
    return kind
