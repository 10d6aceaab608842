"""Generate the humanoid's MJCF from the tables in :mod:`inferact.character.skeleton`.

The humanoid's geoms have contype = conaffinity = 0: every contact the model
computes is listed explicitly in ``<contact><pair>`` (humanoid vs floor here,
humanoid vs object slots added by :mod:`inferact.sim`). MJX has no broad phase,
so an explicit pair list is both the fastest option and the one that rules out
self-collision by construction.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mujoco
import numpy as np

from inferact.character import skeleton as sk
from inferact.errors import InferactError


SOLVERS = ("Newton", "CG", "PGS")


@dataclass(frozen=True)
class PhysicsOptions:
    """Simulation settings shared by every model the project builds: the one place they are declared. A run's
    config holds them as ``env.physics.*`` (``--set env.physics.iterations=2``) and :func:`world_xml` writes them
    into the MJCF's ``<option>`` and contact pairs, so both backends step the same physics."""

    timestep: float = 1.0 / 120.0
    """Physics step in seconds (120 Hz; control runs every ``env.substeps`` steps)."""
    solver: str = "Newton"
    """MuJoCo's constraint solver (``<option solver=...>``): Newton, CG or PGS."""
    iterations: int = 4
    """Solver iterations per physics step (fewer is faster; NaN-safe resets cover the rare blow-up)."""
    ls_iterations: int = 6
    """Line-search iterations per solver iteration."""
    friction: float = 1.0
    """Sliding friction of every contact pair."""

    def __post_init__(self):
        checks = [
            (self.timestep > 0, f"env.physics.timestep must be > 0 seconds, got {self.timestep}"),
            (self.solver in SOLVERS, f"env.physics.solver must be one of {', '.join(SOLVERS)}, got {self.solver!r}"),
            (self.iterations >= 1 and self.ls_iterations >= 1,
             f"env.physics.iterations and env.physics.ls_iterations must be >= 1, got {self.iterations}, {self.ls_iterations}"),
            (self.friction >= 0, f"env.physics.friction must be >= 0, got {self.friction}"),
        ]
        for ok, message in checks:
            if not ok:
                raise InferactError(message)


def _f(v) -> str:
    return " ".join(f"{float(x):.7g}" for x in np.atleast_1d(v))


def _geom_xml(g: sk.GeomSpec) -> str:
    attrs = f'name="{g.name}" type="{g.kind}" size="{_f(g.size)}" density="{g.density:g}" contype="0" conaffinity="0" rgba="0.8 0.6 0.4 1"'
    if g.fromto is not None:
        attrs += f' fromto="{_f(g.fromto)}"'
    else:
        attrs += f' pos="{_f(g.pos)}"'
    return f"<geom {attrs}/>"


def _body_xml(index: int, depth: int) -> str:
    b = sk.BODIES[index]
    pad = "  " * depth
    lines = [f'{pad}<body name="{b.name}" pos="{_f(b.pos)}">']
    if b.parent is None:
        lines.append(f'{pad}  <freejoint name="root"/>')
    for j in b.joints:
        lines.append(
            f'{pad}  <joint name="{j.name}" type="hinge" axis="{_f(j.axis)}" range="{_f(j.range_deg)}" '
            f'damping="{j.kd:g}" armature="{j.armature:g}" limited="true"/>'
        )
    lines += [pad + "  " + _geom_xml(g) for g in b.geoms]
    for ci, child in enumerate(sk.BODIES):
        if child.parent == b.name:
            lines.append(_body_xml(ci, depth + 1))
    lines.append(f"{pad}</body>")
    return "\n".join(lines)


def humanoid_body_xml() -> str:
    """The ``<body>`` tree of the humanoid (pelvis with a free joint), for composing into a world."""
    return _body_xml(0, 2)


def actuators_xml() -> str:
    """PD servos: target = ctrl (rad), stiffness kp per DoF; damping lives on the joint (implicit)."""
    rows = [
        f'    <position name="{j.name}" joint="{j.name}" kp="{j.kp:g}" ctrlrange="{_f(np.deg2rad(j.range_deg))}" '
        f'forcerange="{-j.max_torque:g} {j.max_torque:g}"/>'
        for j in sk.JOINTS
    ]
    return "  <actuator>\n" + "\n".join(rows) + "\n  </actuator>"


def contact_pairs_xml(pairs: list[tuple[str, str]], friction: float) -> str:
    rows = [f'    <pair geom1="{a}" geom2="{b}" condim="3" friction="{friction:g} {friction:g} 0.005 0.0001 0.0001"/>' for a, b in pairs]
    return "  <contact>\n" + "\n".join(rows) + "\n  </contact>" if rows else ""


def world_xml(
    extra_worldbody: str = "",
    extra_pairs: list[tuple[str, str]] | None = None,
    options: PhysicsOptions = PhysicsOptions(),
    floor_geoms: tuple[str, ...] | None = None,
    offscreen_size: tuple[int, int] = (640, 480),
) -> str:
    """A complete MJCF: floor, lights, camera, the humanoid, optional extra bodies and contact pairs.

    ``floor_geoms`` selects which humanoid geoms collide with the floor (all by default); ``offscreen_size`` is the
    off-screen framebuffer (width, height) for rendering, no part of the physics.
    """
    floor_geoms = sk.GEOM_NAMES if floor_geoms is None else floor_geoms
    pairs = [("floor", g) for g in floor_geoms] + list(extra_pairs or [])
    w, h = offscreen_size
    return f"""<mujoco model="inferact_humanoid">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="{options.timestep:.9g}" iterations="{options.iterations}" ls_iterations="{options.ls_iterations}" solver="{options.solver}">
    <flag warmstart="enable"/>
  </option>
  <visual>
    <global offwidth="{w}" offheight="{h}"/>
    <quality shadowsize="2048"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.72 0.74 0.77" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 6" dir="0 0 -1" directional="true" diffuse="0.7 0.7 0.7"/>
    <geom name="floor" type="plane" size="50 50 0.1" material="grid" contype="0" conaffinity="0"/>
    <camera name="fixed" pos="3.2 -3.2 2.2" xyaxes="0.707 0.707 0 -0.3 0.3 0.906"/>
{humanoid_body_xml()}
{extra_worldbody}
  </worldbody>
{actuators_xml()}
{contact_pairs_xml(pairs, options.friction)}
</mujoco>
"""


@functools.lru_cache(maxsize=8)
def humanoid_model(options: PhysicsOptions = PhysicsOptions()) -> mujoco.MjModel:
    """The humanoid alone on a floor (cached; treat as read-only)."""
    return mujoco.MjModel.from_xml_string(world_xml(options=options))


def check_model_structure(model: mujoco.MjModel) -> None:
    """Raise if the compiled model does not have the 28-DoF layout the rest of the code assumes."""
    if model.nq < sk.QPOS_DIM or model.nv < sk.QVEL_DIM:
        raise ValueError(f"model has nq={model.nq}, nv={model.nv}; expected at least {sk.QPOS_DIM}, {sk.QVEL_DIM}")
    for i, name in enumerate(sk.BODY_NAMES):
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) != i + 1:
            raise ValueError(f"body {name!r} is not body {i + 1} of the model")
