"""Helpers of the interrupt tests: a watcher that no output is ever incomplete, and run comparisons without timings."""

from __future__ import annotations

import csv
import io
import json
import os
import threading
from pathlib import Path

from inferact.runs.atomic import TMP_MARK

LAYOUT_SMOKE_ARGS = ("layout", "train", "--motion", "proc:sit:0.45", "--variant", "full", "--quiet", "--set",
                     "eval.num_rollouts=2")
"""The smoke layout run; its config equals the smoke Table 1 suite's INFERACT cell (tests check config.json)."""

TIMING_KEYS = frozenset({"train_seconds", "wall_s", "samples_per_s", "compile_s", "train_minutes", "seconds"})


def timeless(value):
    """``value`` (JSON data) without its wall-clock fields, at any depth."""
    if isinstance(value, dict):
        return {k: timeless(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [timeless(v) for v in value]
    return value


def records(path: Path) -> list[dict]:
    """A ``metrics.jsonl`` without timings."""
    return [timeless(json.loads(line)) for line in path.read_text().splitlines()]


def csv_rows(path: Path) -> list[dict]:
    """A CSV's rows without timing columns."""
    return [timeless(row) for row in csv.DictReader(io.StringIO(path.read_text()))]


def no_temporaries(folder: Path) -> None:
    left = [p for p in folder.rglob("*") if TMP_MARK in p.name]
    assert not left, f"temporary files left behind: {left}"


def _check(path: Path) -> None:
    """Raise if ``path`` (under its final name) is not a complete output."""
    if path.is_dir():
        if path.name.startswith("ckpt_"):  # a checkpoint folder appears (and goes) whole
            from inferact.rl import checkpoint as ckpt

            ckpt.verify_checkpoint(path)
            for name in ("config.json", "manifest.json", "state.npz"):
                if not (path / name).is_file():
                    raise AssertionError(f"checkpoint without {name}")
        return
    text = path.read_bytes()
    if path.suffix == ".json":
        json.loads(text)
    elif path.suffix == ".jsonl":  # an append log: every line that has its newline is a whole record
        for line in text.decode().split("\n")[:-1]:
            json.loads(line)
    elif path.suffix in (".csv", ".md", ".tex") and text and not text.endswith(b"\n"):
        raise AssertionError("does not end with a newline")
    elif path.name.startswith("events.out.tfevents"):
        from readers import read_events

        read_events(path)


class OutputWatcher:
    """Polls a folder in a thread while commands run; ``problems`` lists every incomplete output it saw.

    Each file is checked once per (size, mtime); files that vanish or are replaced while being read are
    skipped (the next poll sees the new version), temporaries (``.tmp`` names) are not outputs.
    """

    def __init__(self, folder: Path, interval_s: float = 0.1):
        self.folder, self.interval_s = Path(folder), interval_s
        self.problems: list[str] = []
        self.checked = 0
        self._seen: dict[Path, tuple] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> "OutputWatcher":
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._poll()  # the final state too

    def _run(self) -> None:
        while not self._stop.wait(self.interval_s):
            try:
                self._poll()
            except Exception as exc:  # noqa: BLE001 - a watcher that stops watching must fail the test
                self.problems.append(f"the watcher stopped: {type(exc).__name__}: {exc}")
                return

    def _paths(self) -> list[Path]:
        """Every file and folder under the watched one, temporaries left out (os.walk skips what vanishes)."""
        found = []
        for top, dirs, files in os.walk(self.folder):
            dirs[:] = [d for d in dirs if TMP_MARK not in d]
            found += [Path(top) / name for name in dirs + files if TMP_MARK not in name]
        return found

    def _poll(self) -> None:
        for path in self._paths():
            try:
                st = path.stat()
                stamp = (st.st_size, st.st_mtime_ns, path.is_dir())
                if self._seen.get(path) == stamp or (path.is_dir() and not path.name.startswith("ckpt_")):
                    continue
                _check(path)
                self._seen[path] = stamp
                self.checked += 1
            except FileNotFoundError:
                continue
            except Exception as exc:  # noqa: BLE001 - every kind of unreadable output is a finding
                try:
                    replaced = path.stat().st_mtime_ns != st.st_mtime_ns
                except FileNotFoundError:
                    replaced = True
                if not replaced:  # the very file that was checked is incomplete
                    self.problems.append(f"{path.relative_to(self.folder)}: {type(exc).__name__}: {exc}")
                    self._seen[path] = stamp
