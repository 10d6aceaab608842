"""Per-object window statistics of the layout loop (a diagnostic of which objects the controller does well on)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from inferact.layout.dual import _host, object_means
from script_module import load_script


def test_object_means_counts_and_averages_per_motion_and_object():
    motion = jax.nn.one_hot(jnp.array([0, 0, 1, 0]), 2)
    ids = jnp.array([2, 2, 0, -1])  # the last env's first slot is empty: it counts nowhere
    out = object_means(motion, ids, 3, {"r": jnp.array([0.2, 0.6, 0.9, 5.0])})
    np.testing.assert_allclose(out["object_windows"], [[0, 0, 2], [1, 0, 0]])
    np.testing.assert_allclose(out["r"], [[0, 0, 0.4], [0.9, 0, 0]], atol=1e-6)


def test_host_writes_per_object_entries_only_for_drawn_objects():
    record = {"object_windows": np.array([[0.0, 3.0]]), "object_track_return": np.array([[0.0, 0.5]]),
              "contact_rate": np.array([0.25]), "generator/entropy": np.array(1.5)}
    out = _host(record, ["clip"], ["stool", "sofa"])
    assert out["object_track_return"] == {"clip": {"sofa": 0.5}}
    assert out["contact_rate"] == {"clip": 0.25} and out["generator/entropy"] == 1.5


def test_layout_progress_ranks_objects_by_draw_weighted_return():
    module = load_script("layout_progress")
    block = [{"object_windows": {"c": {"a": 6, "b": 2}}, "object_track_return": {"c": {"a": 0.1, "b": 0.9}}},
             {"object_windows": {"c": {"a": 2, "b": 2}}, "object_track_return": {"c": {"a": 0.5, "b": 0.7}}}]
    line = module._best_objects(block, "c", 2, min_draws=4)
    assert line == "  best: b 0.800 (4), a 0.200 (8)"
    assert module._best_objects(block, "c", 2, min_draws=5) == "  best: a 0.200 (8)"


def test_entropy_bonus_anneals_linearly_then_holds():
    from inferact.layout.config import GeneratorConfig
    from inferact.layout.generator import entropy_coef_at

    cfg = GeneratorConfig(entropy_coef=0.05, entropy_coef_start=0.25, entropy_anneal_steps=1000)
    got = [float(entropy_coef_at(cfg, s)) for s in (0, 500, 1000, 5000)]
    np.testing.assert_allclose(got, [0.25, 0.15, 0.05, 0.05], rtol=1e-6)
    assert float(entropy_coef_at(GeneratorConfig(entropy_coef=0.05), 10**9)) == np.float32(0.05)


def test_entropy_anneal_settings_are_checked_before_anything_compiles():
    import dataclasses

    from inferact.errors import InferactError
    from inferact.layout.config import GeneratorConfig, LayoutConfig

    for bad in ({"entropy_coef_start": -0.1}, {"entropy_anneal_steps": -5}, {"entropy_anneal_steps": 2.5}):
        cfg = dataclasses.replace(LayoutConfig(), generator=GeneratorConfig(**bad))
        with pytest.raises(InferactError, match="entropy"):
            cfg.validate()
