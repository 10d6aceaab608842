"""The run kind recorded in config.json (issue 27): written by every training command, read instead of guessed,
and no part of a run's identity, so folders from before it was recorded still resume, publish and play back."""

import json
import shutil

import pytest

from inferact.errors import InferactError
from inferact.harness.publish import config_digest
from inferact.runs.run_kind import RUN_KINDS, run_kind, with_kind, without_kind
from inferact.track.train_command import identity


def test_recorded_kind_is_read_and_an_unknown_one_refused():
    config = {"variant": "full", "generator": {}, "ppo": {}}
    assert run_kind(with_kind(config, "track")) == "track"  # recorded wins over what the keys suggest
    assert list(with_kind(config, "layout"))[0] == "kind" and without_kind(with_kind(config, "layout")) == config
    with pytest.raises(InferactError, match="unknown run kind 'bogus'"):
        run_kind({"kind": "bogus"})
    with pytest.raises(InferactError, match="unknown run kind"):
        with_kind(config, "tracker")
    assert set(RUN_KINDS) == {"track", "layout", "summon", "summon_physics"}


def test_folders_from_before_the_kind_still_read_as_their_kind():
    assert run_kind({"variant": "full", "generator": {"epochs": 8}, "ppo": {}}) == "layout"
    assert run_kind({"ppo": {}, "env": {}}) == "track"


def test_the_kind_changes_neither_identity_nor_digest():
    config = {"motions": ["/x/armchair.npy"], "ppo": {"num_envs": 8, "max_train_seconds": 60.0}, "env": {"threads": 2}}
    assert identity(with_kind(config, "track")) == identity(config)
    assert config_digest(with_kind(config, "track")) == config_digest(config)


def test_playback_reads_a_layout_folder_with_and_without_its_kind(layout_smoke_run, tmp_path):
    from inferact.viz.trajectory import load_controller

    legacy = tmp_path / "legacy"
    shutil.copytree(layout_smoke_run, legacy, ignore=shutil.ignore_patterns("*.lock", ".inferact.lock"))
    config = json.loads((legacy / "config.json").read_text())
    assert config["kind"] == "layout"
    (legacy / "config.json").write_text(json.dumps(without_kind(config)))
    new, old = load_controller(layout_smoke_run), load_controller(legacy)
    assert new[3] == old[3] and [l.slots[0].object for l in new[5]] == [l.slots[0].object for l in old[5]]
