"""scripts/gpu_source.sh: what a device call sends is HEAD, or HEAD less the paths it omits, and nothing else."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def _git(repo: Path, *args: str, env: dict | None = None) -> str:
    return subprocess.run(["git", *args], cwd=repo, check=True, capture_output=True, text=True, env=env).stdout.strip()


def _source(repo: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "scripts/gpu_source.sh", *args], cwd=repo, capture_output=True, text=True)


def _travelling_tree(repo: Path, tmp_path: Path) -> str:
    """The tree of the files that travel (tracked and untracked-not-ignored), as gpu_env.sh computes it there."""
    env = {"GIT_INDEX_FILE": str(tmp_path / "travel_index"), "PATH": "/usr/bin:/bin"}
    (tmp_path / "travel_index").unlink(missing_ok=True)
    _git(repo, "add", "-A", ".", env=env)
    return _git(repo, "write-tree", env=env)


@pytest.fixture
def repo(tmp_path: Path) -> Path:
    repo = tmp_path / "repo"
    (repo / "scripts").mkdir(parents=True)
    shutil.copy(REPO / "scripts" / "gpu_source.sh", repo / "scripts")
    (repo / ".gitignore").write_text("/.carry/\n")
    for rel in ("code/a.py", "results/keep/cell.json", "results/big/ckpt.npz", "results/other/x.csv"):
        (repo / rel).parent.mkdir(parents=True, exist_ok=True)
        (repo / rel).write_text(rel)
    _git(repo, "init", "-q")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "add", "-A")
    _git(repo, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "init")
    return repo


def test_omit_sends_head_less_the_paths_and_restore_tracks_them_again(repo: Path, tmp_path: Path):
    head, head_tree = _git(repo, "rev-parse", "HEAD"), _git(repo, "rev-parse", "HEAD^{tree}")
    plain = _source(repo)
    assert plain.returncode == 0, plain.stderr
    assert (repo / ".carry/source").read_text().split() == [head, head_tree]
    assert _travelling_tree(repo, tmp_path) == head_tree

    omit = _source(repo, "--omit", "results/big", "results/other")
    assert omit.returncode == 0, omit.stderr
    commit, tree = (repo / ".carry/source").read_text().split()
    assert commit == head and tree != head_tree
    assert _travelling_tree(repo, tmp_path) == tree  # what travels is exactly what the device will verify
    assert sorted(_git(repo, "ls-tree", "-r", "--name-only", tree).split()) == [
        ".gitignore", "code/a.py", "results/keep/cell.json", "scripts/gpu_source.sh"]
    assert (repo / "results/big/ckpt.npz").is_file()  # the files stay on disk
    again = _source(repo, "--omit", "results/big")
    assert again.returncode != 0 and "--restore" in again.stderr

    restore = _source(repo, "--restore")
    assert restore.returncode == 0, restore.stderr
    assert _git(repo, "status", "--porcelain") == ""
    assert _travelling_tree(repo, tmp_path) == head_tree


def test_a_checkout_that_differs_from_head_or_an_unknown_path_is_refused(repo: Path):
    bad = _source(repo, "--omit", "results/nothing_here")
    assert bad.returncode != 0 and "no tracked file" in bad.stderr
    assert _git(repo, "status", "--porcelain") == ""
    (repo / "code/a.py").write_text("changed")
    dirty = _source(repo)
    assert dirty.returncode != 0 and "commit first" in dirty.stderr
