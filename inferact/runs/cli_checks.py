"""Checks of command-line arguments and output paths, run before any work starts.

Every command validates its numbers and its outputs with these, so bad input ends in one
``error: ...`` line (exit 2) before a motion is loaded or anything compiles, and never after
minutes of work. The overwrite rule of every command lives here too: an existing output is
refused unless ``--force`` is given (training commands resume instead; see README).
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import Iterable, Sequence

__all__ = ["check_int", "check_number", "check_output_file", "check_output_folder",
           "parse_int_list", "add_force_option"]

from inferact.errors import InferactError


def parse_int_list(text: str | Sequence, name: str, minimum: int = 1) -> list[int]:
    """Integers from ``"4,8,16"`` (or a list of strings / ints), each >= ``minimum``."""
    items = text.replace(",", " ").split() if isinstance(text, str) else [str(t) for t in text]
    if not items:
        raise InferactError(f"{name} is empty; give integers, e.g. {name} 4,8,16")
    out = []
    for item in items:
        try:
            value = int(item)
        except ValueError:
            raise InferactError(f"{name}: {item!r} is not an integer; give e.g. {name} 4,8,16") from None
        if value < minimum:
            raise InferactError(f"{name}: {value} is below {minimum}; give integers >= {minimum}")
        out.append(value)
    return out


def check_int(value, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    """An integer within [minimum, maximum]."""
    if isinstance(value, bool) or int(value) != value:
        raise InferactError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if value < minimum or (maximum is not None and value > maximum):
        bound = f">= {minimum}" if maximum is None else f"between {minimum} and {maximum}"
        raise InferactError(f"{name} must be {bound}, got {value}")
    return value


def check_number(value, name: str, low: float | None = None, high: float | None = None, unit: str = "") -> float:
    """A finite float within [low, high] (either bound may be open-ended)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InferactError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise InferactError(f"{name} must be a finite number, got {value}")
    if (low is not None and value < low) or (high is not None and value > high):
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise InferactError(f"{name} {value:g}{unit} is outside [{lo}, {hi}]{unit}")
    return value


def _existing_ancestor(path: Path) -> Path:
    p = path.absolute()
    while not p.exists():
        p = p.parent
    return p


def check_writable_folder_for(path: Path, name: str, shown: Path | None = None) -> None:
    """``path`` could be created: its nearest existing ancestor is a folder we can write in (probed, not guessed).

    Errors name ``shown`` (default ``path``): what the user typed, not a file inside it.
    """
    shown = path if shown is None else shown
    base = _existing_ancestor(path.parent if path.parent != path else path)
    if not base.is_dir():
        raise InferactError(f"{name} {shown}: {base} is a file, not a folder; pick another path")
    try:
        fd, probe = tempfile.mkstemp(dir=base, prefix=".inferact_probe_")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InferactError(f"{name} {shown}: cannot write in {base} ({exc.strerror}); pick a writable folder") from None


def check_output_file(path: str | Path, name: str = "--out", suffixes: Iterable[str] | None = None,
                      force: bool = False) -> Path:
    """An output file path: right suffix, not a folder, writable, and not there yet unless ``force``."""
    if str(path).endswith(("/", os.sep)):  # Path() would drop the slash, and write a file the user named as a folder
        raise InferactError(f"{name} {path} ends in '/', which names a folder; give a file name, e.g. {name} {str(path).rstrip('/' + os.sep)}")
    path = Path(path)
    suffixes = tuple(suffixes or ())
    if suffixes and path.suffix.lower() not in suffixes:
        raise InferactError(f"{name} {path} must end in {' or '.join(suffixes)}; e.g. {name} {path.with_suffix(suffixes[0]).name}")
    if path.is_dir():
        raise InferactError(f"{name} {path} is a folder; give a file name" + (f" ending in {suffixes[0]}" if suffixes else ""))
    check_writable_folder_for(path, name)
    if path.exists() and not force:
        raise InferactError(f"{name} {path} already exists; pass --force to overwrite it or pick another path")
    return path


def check_output_folder(path: str | Path, name: str = "--out", outputs: Iterable[str] = (), force: bool = False) -> Path:
    """An output folder: not a file, writable, and holding none of ``outputs`` (file names) unless ``force``.

    Outputs of a run that did not finish (its status is stopped or failed) are not results: they
    are replaced without ``--force``.
    """
    from inferact.runs.run_dir import RunStatus, read_status

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InferactError(f"{name} {path} is a file; pass a folder")
    check_writable_folder_for(path / "x", name, shown=path)
    if not force and read_status(path) not in (RunStatus.STOPPED, RunStatus.FAILED):
        present = [o for o in outputs if (path / o).exists()]
        if present:
            raise InferactError(f"{name} {path} already holds {present[0]}; pass --force to overwrite it or pick another folder")
    return path


def add_force_option(parser, what: str = "existing outputs", default: str = "refuse") -> None:
    """The one ``--force`` flag every writing command has: "overwrite <what> (default: <default>)"."""
    parser.add_argument("--force", action="store_true", help=f"overwrite {what} (default: {default})")


MOTION_SPEC_HELP = "motion files (.npy ASE, .npz) or procedural specs proc:KIND:HEIGHT[:SEED], e.g. proc:sit:0.45"


def add_motion_option(parser) -> None:
    """The one ``--motion`` option of every training command (tracker, layout runs)."""
    parser.add_argument("--motion", nargs="+", required=True, metavar="FILE", help=MOTION_SPEC_HELP)
