"""Physics options live in one place (issue 27): ``env.physics`` (PhysicsOptions), written into the MJCF from there;
runs from before it (flat ``env.timestep`` / ``solver_iterations`` / ``ls_iterations`` / ``friction``) still load,
resume and keep their published digests."""

import dataclasses

import pytest

from inferact.character.mjcf import PhysicsOptions, world_xml
from inferact.errors import InferactError
from inferact.harness.publish import config_digest
from inferact.runs.overrides import apply_overrides, config_to_dict
from inferact.sim.config import EnvConfig, env_config_from_dict, flat_physics, nest_physics
from inferact.track.train_command import identity

LEGACY_ENV = {"timestep": 1 / 60, "solver_iterations": 2, "ls_iterations": 3, "friction": 0.8}


def test_overrides_reach_the_mjcf_option_solver_included():
    env = apply_overrides(EnvConfig(), ["physics.iterations=2", "physics.ls_iterations=3", "physics.solver=CG",
                                        "physics.timestep=0.005", "physics.friction=0.7"])
    xml = world_xml(options=env.physics)
    assert '<option timestep="0.005" iterations="2" ls_iterations="3" solver="CG">' in xml
    assert 'friction="0.7' in xml
    assert env.control_dt == pytest.approx(0.005 * env.substeps)


@pytest.mark.parametrize("override, message", [
    ("physics.solver=Jacobi", "env.physics.solver must be one of Newton, CG, PGS"),
    ("physics.iterations=0", "env.physics.iterations and env.physics.ls_iterations must be >= 1"),
    ("physics.timestep=-1", "env.physics.timestep must be > 0"),
    ("solver_iterations=2", "unknown config key 'solver_iterations'; did you mean .*physics.iterations"),
])
def test_bad_physics_options_are_one_line_errors(override, message):
    with pytest.raises(InferactError, match=message):
        apply_overrides(EnvConfig(), [override])


def test_a_config_json_from_before_env_physics_loads_with_the_same_identity_and_digest():
    legacy = {**config_to_dict(EnvConfig()), **LEGACY_ENV}
    del legacy["physics"]
    env = env_config_from_dict(legacy)
    assert env.physics == PhysicsOptions(timestep=1 / 60, iterations=2, ls_iterations=3, friction=0.8)
    new = config_to_dict(env)
    assert "solver_iterations" not in new and new["physics"]["solver"] == "Newton"
    old_run, new_run = {"ppo": {}, "env": legacy}, {"ppo": {}, "env": new}
    assert identity(old_run) == identity(new_run)
    assert config_digest(old_run) == config_digest(new_run)
    # another solver is another configuration
    cg = {"ppo": {}, "env": {**new, "physics": {**new["physics"], "solver": "CG"}}}
    assert config_digest(cg) != config_digest(new_run) and identity(cg) != identity(new_run)


def test_nest_and_flat_physics_are_inverse():
    nested = nest_physics({"substeps": 4, **LEGACY_ENV})
    assert nested == {"substeps": 4, "physics": {"timestep": 1 / 60, "iterations": 2, "ls_iterations": 3, "friction": 0.8}}
    assert flat_physics(nested) == {"substeps": 4, **LEGACY_ENV}
    assert flat_physics({"substeps": 4, **LEGACY_ENV}) == {"substeps": 4, **LEGACY_ENV}
    assert dataclasses.asdict(PhysicsOptions()).keys() == {"timestep", "solver", "iterations", "ls_iterations", "friction"}
