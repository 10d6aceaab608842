"""The measurement protocol of Table 1 and the ablations (issue 14): what every method starts from."""

import dataclasses
import json

import numpy as np
import pytest

from ablations.variants import VARIANTS
from inferact.cli import build_parser
from inferact.errors import InferactError
from inferact.harness.suites import PRESETS, TABLE1_METHODS, expand_suite, procedural_suite
from inferact.layout.config import LayoutConfig, resolve_config, sync_network
from inferact.motion.procedural import synthesize

PROGRAM = ("inferact",)


def _layout_setup(variant="full", motions=None, spec="proc:sit:0.45", slots=None):
    from inferact.layout.dual import setup, setup_motions

    cfg = resolve_config(LayoutConfig(motions=(spec,), variant=variant), 32)
    if slots is not None:
        cfg = sync_network(dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, num_slots=slots)), 32)
    return setup_motions(cfg, motions) if motions is not None else setup(cfg)


def test_initial_placement_ignores_contact_labels_and_ground_truth():
    from inferact.layout.outputs import initial_placement

    motion = synthesize("sit", 0.45)
    rng = np.random.default_rng(0)
    blind = dataclasses.replace(motion, layout=[], contact=rng.random(motion.num_frames) > 0.5, contact_gt=None)
    a, b = _layout_setup(motions=[motion]), _layout_setup(motions=[blind])
    b.kinematic_labels = [~lab for lab in b.kinematic_labels]  # other labels: must not matter either
    ia, ib = initial_placement(a)[0], initial_placement(b)[0]
    assert ia["mean_xy"] == ib["mean_xy"] and ia["std_xy"] == ib["std_xy"]
    assert "mean_to_gt_m" in ia and "mean_to_gt_m" not in ib  # reported where ground truth is known
    # the mean is the centre of the root positions' box, the std spans it (box half extent + margin)
    root = motion.qpos[:, :2]
    assert np.allclose(ia["mean_xy"], (root.min(0) + root.max(0)) / 2, atol=0.02)
    assert min(ia["std_xy"]) >= 0.5 * (root.max(0) - root.min(0)).max() and ia["std_yaw"] > 3.0
    # and every variant starts from the same distribution
    for variant in ("no_pose_prior", "plain_rl", "posa_labels", "prior_paper_eq5"):
        assert initial_placement(_layout_setup(variant, motions=[motion]))[0]["mean_xy"] == ia["mean_xy"]


def _configs_of(cells, tmp_path):
    """The controller config each Table 1 physics cell's command line would train."""
    from baselines.summon.physics import track_args
    from inferact.layout.cli import build_config as layout_config
    from inferact.layout.dual import setup as layout_setup
    from inferact.track.track_cli import build_config as track_config
    from inferact.track.tracker import setup as track_setup

    layout_file = tmp_path / "layout.json"
    layout_file.write_text(json.dumps({"slots": [{"object": "chair_dining", "x": 0.8, "y": 1.9, "yaw": 0.0}]}))
    parser = build_parser()
    out = {}
    for cell in cells:
        if not cell.method.physics:
            continue
        args = parser.parse_args(list(cell.command[len(PROGRAM):]))
        if cell.method.kind == "summon_physics":
            cfg = track_setup(track_config(track_args(args, layout_file))).config
        else:
            cfg = layout_setup(layout_config(args)).config
        out[cell.method.name] = cfg
    return out


@pytest.mark.parametrize("preset", ["smoke", "paper"])
def test_table1_methods_share_the_controller_initialisation(tmp_path, preset):
    cells = expand_suite("table1", preset, root=tmp_path, program=PROGRAM,
                         motions=procedural_suite(PRESETS[preset], tmp_path)[:1])
    configs = _configs_of(cells, tmp_path)
    assert set(configs) == {m.name for m in TABLE1_METHODS if m.physics}
    networks = {name: cfg.ppo.network for name, cfg in configs.items()}
    first = networks["summon_physics"]
    assert len(first.action_bias_init) == 28  # the clips' mean pose, not zeros
    assert all(n == first for n in networks.values()), networks
    assert len({cfg.ppo.seed for cfg in configs.values()}) == 1
    assert len({(cfg.ppo.num_envs, cfg.ppo.learning_rate, cfg.ppo.num_timesteps) for cfg in configs.values()}) == 1
    # and the same warm start onto the reference-PD controller
    assert all(cfg.warm_start == first_cfg.warm_start and cfg.warm_start.enabled
               for first_cfg in [configs["summon_physics"]] for cfg in configs.values())


def test_cpu_preset_gives_every_controller_the_same_starts_and_terminations():
    """Row 7c and row 20: the tracker (and so SUMMON in physics) and every layout variant get ``CPU_ENV``."""
    from inferact.rl.config import CPU_ENV
    from inferact.track.tracker import TrackConfig, resolve_config as track_resolve

    assert CPU_ENV["max_penetration"] == 0.02 and CPU_ENV["first_frame_start_prob"] == 0.25
    envs = {"tracker": track_resolve(TrackConfig(motions=("proc:sit:0.45",), preset="cpu")).env}
    envs.update({v: resolve_config(LayoutConfig(motions=("proc:sit:0.45",), variant=v, preset="cpu"), 32).env
                 for v in VARIANTS})
    for name, env in envs.items():
        assert {k: getattr(env, k) for k in CPU_ENV} == CPU_ENV, name
    for preset in ("smoke", "paper"):  # the other presets keep the paper's rule: no penetration termination
        assert resolve_config(LayoutConfig(motions=("proc:sit:0.45",), preset=preset), 32).env.max_penetration is None
        assert track_resolve(TrackConfig(motions=("proc:sit:0.45",), preset=preset)).env.max_penetration is None


def test_cpu_preset_rests_the_pelvis_prior_behind_a_seats_front_edge():
    """Row 19: every layout variant of the cpu preset compares the pelvis with seats' rest points (0.3 m band);
    smoke and paper keep the support centres."""
    from inferact.layout.config import CPU_SEAT_DEPTH

    assert CPU_SEAT_DEPTH == 0.3
    for v in VARIANTS:
        assert resolve_config(LayoutConfig(motions=("proc:sit:0.45",), variant=v, preset="cpu"), 32).prior.seat_depth == 0.3, v
    for preset in ("smoke", "paper"):
        assert resolve_config(LayoutConfig(motions=("proc:sit:0.45",), preset=preset), 32).prior.seat_depth is None


def test_cpu_preset_compares_the_pelvis_by_pose_not_by_object_class():
    """Row 19: at the cpu preset every layout variant compares a sitting cluster with the rest points of all
    objects, beds included (prior.rest_by_pose); smoke and paper keep the class rule (and support centres)."""
    for v in VARIANTS:
        assert resolve_config(LayoutConfig(motions=("proc:sit:0.45",), variant=v, preset="cpu"), 32).prior.rest_by_pose, v
    for preset in ("smoke", "paper"):
        assert not resolve_config(LayoutConfig(motions=("proc:sit:0.45",), preset=preset), 32).prior.rest_by_pose


def test_cpu_preset_gives_every_object_its_own_placement_std_and_anneals_the_entropy_bonus():
    """Row 21: every layout variant of the cpu preset learns one placement log-std per object and starts the entropy
    bonus at 0.2, down to 0.05 over 5M env steps; smoke and paper keep one shared std and a fixed bonus."""
    for v in VARIANTS:
        g = resolve_config(LayoutConfig(motions=("proc:sit:0.45",), variant=v, preset="cpu"), 32).generator
        assert (g.per_object_std, g.entropy_coef_start, g.entropy_anneal_steps, g.entropy_coef) == (True, 0.2, 5_000_000, 0.05), v
    for preset in ("smoke", "paper"):
        g = resolve_config(LayoutConfig(motions=("proc:sit:0.45",), preset=preset), 32).generator
        assert not g.per_object_std and g.entropy_coef_start is None, preset


def test_cpu_preset_holds_layouts_for_whole_episodes_that_start_as_the_env_resets():
    """Row 15: every layout variant of the cpu preset holds a layout for the paper's 512 steps (a window's start
    resets every env, so shorter windows cut every training episode short of a clip's stand-up) and draws the window
    starts as the env's own resets, its frame-0 share included; smoke and paper keep uniform window starts. With
    window_starts=episode and first_frame_start_prob=1 every env of a new window starts at frame 0."""
    from inferact.layout.config import CPU_HOLD_STEPS, CPU_WINDOW_STARTS
    from inferact.layout.dual import DualLoop, setup

    assert (CPU_HOLD_STEPS, CPU_WINDOW_STARTS) == (512, "episode") and LayoutConfig().hold_steps == 512
    for v in VARIANTS:
        c = resolve_config(LayoutConfig(motions=("proc:sit:0.45",), variant=v, preset="cpu"), 32)
        assert (c.hold_steps, c.window_starts, c.env.first_frame_start_prob) == (512, "episode", 0.25), v
    for preset in ("smoke", "paper"):
        assert resolve_config(LayoutConfig(motions=("proc:sit:0.45",), preset=preset), 32).window_starts == "uniform"
    cfg = resolve_config(LayoutConfig(motions=("proc:sit:0.45",), window_starts="episode"), 32)
    cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, first_frame_start_prob=1.0))
    st = setup(cfg)
    loop = DualLoop(st, st.env())
    _, fresh = loop.start_window(loop.init_state())
    assert np.all(np.asarray(fresh.info["ref_time"]) == 0.0)
    with pytest.raises(InferactError, match="window_starts"):
        dataclasses.replace(cfg, window_starts="random").validate()


def test_multi_object_motion_gets_a_slot_per_pose_cluster():
    from inferact.layout import pose_prior as pp
    from inferact.layout.dual import DualLoop, apply_priors, priors_for
    from inferact.layout.outputs import generator_distribution, most_probable_layouts

    st = _layout_setup("posa_labels", spec="proc:sit_lie:0.45", slots=3)
    motion = st.motions[0]
    assert [o.category for o in motion.layout] == ["chair", "bed"]
    clusters = priors_for(st, st.kinematic_labels)[0]
    assert clusters.count == 2
    S = DualLoop(st, st.env()).init_state()  # kinematic labels: priors (and L) are known from the start
    layout = most_probable_layouts(generator_distribution(S, st))[0]
    assert len(layout.slots) == clusters.count == int(S.active_slots[0])
    # frame-value labels give L the same way once they exist (here: the ground-truth labels as a stand-in)
    S = apply_priors(S, st, [pp.cluster_contact_poses(st.poses[0], st.upright[0], motion.contact_gt, st.config.prior)])
    assert int(S.active_slots[0]) == 2
