"""Builders for the 32 built-in objects: box proxies plus nicer render meshes.

Each builder returns an :class:`ObjectSpec` whose proxy boxes are axis-aligned in the
object frame (origin on the floor at the footprint centre, z up, front towards +y).
A sit/lie/lean surface is always the top face of one box at exactly
``support_height``, directly under ``support_center``, because the simulator
rests the pelvis on it. Render meshes are built lazily (trimesh is imported only
when a mesh is asked for).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from inferact.scene.types import Box, ObjectSpec

LEG = 0.04
"""Side of a square chair/table leg (metres)."""


def slab(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> Box:
    """The box spanning [x0, x1] x [y0, y1] x [z0, z1]."""
    return Box(((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2), ((x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2))


def _box_meshes(boxes) -> list:
    import trimesh

    out = []
    for b in boxes:
        m = trimesh.creation.box(extents=[2 * h for h in b.half_size])
        m.apply_translation(b.center)
        out.append(m)
    return out


def _cylinder(x: float, y: float, z0: float, z1: float, radius: float):
    import trimesh

    m = trimesh.creation.cylinder(radius=radius, height=z1 - z0, sections=20)
    m.apply_translation((x, y, (z0 + z1) / 2))
    return m


def _render(boxes, replace_legs: list[int] = (), extra: Callable[[], list] | None = None, round_legs: bool = True):
    """A mesh factory: the boxes, with the listed leg boxes drawn as cylinders, plus ``extra()`` shapes."""

    def factory():
        import trimesh

        parts = []
        for i, b in enumerate(boxes):
            if i in replace_legs and round_legs:
                r = min(b.half_size[0], b.half_size[1])
                parts.append(_cylinder(b.center[0], b.center[1], b.center[2] - b.half_size[2], b.center[2] + b.half_size[2], r))
            else:
                parts.extend(_box_meshes([b]))
        if extra is not None:
            parts.extend(extra())
        return trimesh.util.concatenate(parts)

    return factory


def _legs(x_half: float, y0: float, y1: float, z1: float, side: float = LEG) -> list[Box]:
    """Four legs from the floor to ``z1`` at the corners of [-x_half, x_half] x [y0, y1]."""
    return [
        slab(sx * x_half - (side if sx > 0 else 0), sx * x_half + (0 if sx > 0 else side), y, y + side, 0.0, z1)
        for sx in (-1, 1)
        for y in (y0, y1 - side)
    ]


def chair(name: str, seat: float, width: float = 0.46, depth: float = 0.5, back: float = 0.42, thick: float = 0.05) -> ObjectSpec:
    """Four-legged chair: seat slab, backrest panel at -y (``back`` above the seat), four legs."""
    back_t = 0.05
    y0, y1 = -depth / 2, depth / 2
    seat_box = slab(-width / 2, width / 2, y0 + back_t, y1, seat - thick, seat)
    backrest = slab(-width / 2, width / 2, y0, y0 + back_t, seat - thick, seat + back)
    boxes = [seat_box, backrest] + _legs(width / 2, y0, y1, seat - thick)
    return ObjectSpec(name, "chair", tuple(boxes), seat, _render(boxes, replace_legs=[2, 3, 4, 5]), support_center=(0.0, (y0 + back_t + y1) / 2))


def armchair(
    name: str, seat: float, width: float = 0.75, depth: float = 0.75, back: float = 0.4, arm: float = 0.2, arm_w: float = 0.12
) -> ObjectSpec:
    """Upholstered armchair: seat block, backrest at -y, two arm blocks reaching ``arm`` above the seat, short feet."""
    back_t, foot = 0.15, 0.06
    x0, x1, y0, y1 = -width / 2, width / 2, -depth / 2, depth / 2
    boxes = [
        slab(x0 + arm_w, x1 - arm_w, y0 + back_t, y1, foot, seat),
        slab(x0, x1, y0, y0 + back_t, foot, seat + back),
        slab(x0, x0 + arm_w, y0 + back_t, y1, foot, seat + arm),
        slab(x1 - arm_w, x1, y0 + back_t, y1, foot, seat + arm),
    ] + _legs(width / 2 - 0.02, y0 + 0.02, y1 - 0.02, foot, side=0.05)
    return ObjectSpec(
        name, "chair", tuple(boxes), seat, _render(boxes, replace_legs=[4, 5, 6, 7]), support_center=(0.0, (y0 + back_t + y1) / 2)
    )


def stool(name: str, seat: float, width: float = 0.38, round_top: bool = True, padded: bool = False) -> ObjectSpec:
    """Backless stool (four legs, or a padded block for a footstool/ottoman) with a seat at ``seat``."""
    h = width / 2
    if padded:
        boxes = [slab(-h, h, -h, h, 0.04, seat)] + _legs(h - 0.01, -h + 0.01, h - 0.01, 0.04, side=0.04)
        return ObjectSpec(name, "stool", tuple(boxes), seat, _render(boxes, replace_legs=[1, 2, 3, 4]))
    thick = 0.04
    boxes = [slab(-h, h, -h, h, seat - thick, seat)] + _legs(h - 0.02, -h + 0.02, h - 0.02, seat - thick, side=0.035)
    if seat > 0.6:  # a footrest ring on tall stools
        boxes.append(slab(-h + 0.02, h - 0.02, -h + 0.02, h - 0.02, 0.28, 0.30))

    def top():
        return [_cylinder(0.0, 0.0, seat - thick, seat, h)] if round_top else []

    # The square top box stays the proxy; the render swaps it for a disc of the same height.
    def factory():
        import trimesh

        parts = []
        for i, b in enumerate(boxes):
            if i == 0 and round_top:
                continue
            if 1 <= i <= 4:
                parts.append(_cylinder(b.center[0], b.center[1], 0.0, b.center[2] + b.half_size[2], 0.0175))
            else:
                parts.extend(_box_meshes([b]))
        return trimesh.util.concatenate(parts + top())

    return ObjectSpec(name, "stool", tuple(boxes), seat, factory)


def sofa(name: str, seat: float, width: float = 2.0, depth: float = 0.9, back: float = 0.42, arm: float = 0.2) -> ObjectSpec:
    """Sofa: seat cushion block, backrest at -y, two arms, four short feet."""
    back_t, arm_w, foot = 0.2, 0.18, 0.08
    x0, x1, y0, y1 = -width / 2, width / 2, -depth / 2, depth / 2
    boxes = [
        slab(x0 + arm_w, x1 - arm_w, y0 + back_t, y1, foot, seat),
        slab(x0, x1, y0, y0 + back_t, foot, seat + back),
        slab(x0, x0 + arm_w, y0 + back_t, y1, foot, seat + arm),
        slab(x1 - arm_w, x1, y0 + back_t, y1, foot, seat + arm),
    ] + _legs(width / 2 - 0.04, y0 + 0.04, y1 - 0.04, foot, side=0.06)
    return ObjectSpec(
        name, "sofa", tuple(boxes), seat, _render(boxes, replace_legs=[4, 5, 6, 7]), support_center=(0.0, (y0 + back_t + y1) / 2)
    )


def table(name: str, top: float, width: float = 1.4, depth: float = 0.8, thick: float = 0.04, pedestal: bool = False) -> ObjectSpec:
    """Table: top slab at ``top`` on four legs (or one pedestal with a foot plate)."""
    w, d = width / 2, depth / 2
    top_box = slab(-w, w, -d, d, top - thick, top)
    if pedestal:
        boxes = [top_box, slab(-0.04, 0.04, -0.04, 0.04, 0.03, top - thick), slab(-0.2, 0.2, -0.2, 0.2, 0.0, 0.03)]
        return ObjectSpec(name, "table", tuple(boxes), top, _render(boxes, replace_legs=[1]))
    boxes = [top_box] + _legs(w - 0.03, -d + 0.03, d - 0.03, top - thick, side=0.05)
    return ObjectSpec(name, "table", tuple(boxes), top, _render(boxes, replace_legs=[1, 2, 3, 4]))


def bed(
    name: str, mattress: float, length: float = 2.05, width: float = 1.0, headboard: float = 0.45, along_x: bool = False
) -> ObjectSpec:
    """Bed: base frame, mattress on it (top at ``mattress``), headboard at the -y end (the -x end when ``along_x``)."""
    frame_top = max(0.06, mattress - 0.2)
    if along_x:  # a bare mattress or a daybed lying along x
        lx, ly = length / 2, width / 2
        boxes = [slab(-lx, lx, -ly, ly, 0.0, mattress)] if headboard <= 0 else [
            slab(-lx, lx, -ly, ly, 0.0, frame_top),
            slab(-lx, lx, -ly, ly, frame_top, mattress),
            slab(-lx, lx, -ly, -ly + 0.12, mattress, mattress + headboard),
        ]
        return ObjectSpec(name, "bed", tuple(boxes), mattress, _render(boxes), support_center=(0.0, 0.06 if headboard > 0 else 0.0))
    lx, ly = width / 2, length / 2
    head_t = 0.06
    boxes = [
        slab(-lx, lx, -ly + head_t, ly, 0.0, frame_top),
        slab(-lx + 0.02, lx - 0.02, -ly + head_t, ly - 0.02, frame_top, mattress),
        slab(-lx, lx, -ly, -ly + head_t, 0.0, mattress + headboard),
    ]
    return ObjectSpec(name, "bed", tuple(boxes), mattress, _render(boxes), support_center=(0.0, head_t / 2))


def crate(name: str, height: float, width: float = 0.5, depth: float = 0.5) -> ObjectSpec:
    """A closed box for stepping on, sitting on or vaulting over."""
    boxes = (slab(-width / 2, width / 2, -depth / 2, depth / 2, 0.0, height),)
    return ObjectSpec(name, "other", boxes, height, _render(boxes))


def vault_box(name: str, height: float = 0.6) -> ObjectSpec:
    """A gym vaulting box: a wide base with a slightly narrower padded top."""
    boxes = (slab(-0.55, 0.55, -0.25, 0.25, 0.0, height - 0.1), slab(-0.5, 0.5, -0.2, 0.2, height - 0.1, height))
    return ObjectSpec(name, "other", boxes, height, _render(boxes))


def rock(name: str, height: float = 0.42) -> ObjectSpec:
    """A boulder: three stacked boxes under an irregular icosphere."""
    boxes = (
        slab(-0.45, 0.45, -0.35, 0.35, 0.0, 0.6 * height),
        slab(-0.35, 0.35, -0.28, 0.28, 0.6 * height, 0.85 * height),
        slab(-0.22, 0.22, -0.18, 0.18, 0.85 * height, height),
    )

    def factory():
        import trimesh

        m = trimesh.creation.icosphere(subdivisions=3)
        rng = np.random.default_rng(7)  # fixed seed: the same rock every time
        v = m.vertices * (1.0 + 0.08 * rng.standard_normal((len(m.vertices), 1))) * (0.47, 0.37, 1.0)
        v[:, 2] = np.maximum(v[:, 2], -0.3)  # flat underside resting on the ground
        v[:, 2] = (v[:, 2] + 0.3) * height / (v[:, 2].max() + 0.3)
        return trimesh.Trimesh(v, m.faces, process=False)

    return ObjectSpec(name, "other", boxes, height, factory)


def fountain_rim(name: str, height: float = 0.45, radius: float = 1.1, rim: float = 0.3) -> ObjectSpec:
    """A round fountain's rim (proxy: four boxes forming a square ring) around a low basin and a spout column."""
    r, t = radius, rim
    boxes = (
        slab(-r, r, r - t, r, 0.0, height),
        slab(-r, r, -r, -r + t, 0.0, height),
        slab(-r, -r + t, -r + t, r - t, 0.0, height),
        slab(r - t, r, -r + t, r - t, 0.0, height),
        slab(-r + t, r - t, -r + t, r - t, 0.0, 0.15),
        slab(-0.12, 0.12, -0.12, 0.12, 0.15, 0.9),
    )

    def factory():
        import trimesh

        ring = trimesh.creation.annulus(r_min=r - t, r_max=r, height=height, sections=48)
        ring.apply_translation((0, 0, height / 2))
        basin = _cylinder(0.0, 0.0, 0.0, 0.15, r - t)
        spout = _cylinder(0.0, 0.0, 0.15, 0.9, 0.12)
        return trimesh.util.concatenate([ring, basin, spout])

    return ObjectSpec(name, "other", boxes, height, factory, support_center=(0.0, r - t / 2))


def planter(name: str, height: float = 0.5, side: float = 0.9, wall: float = 0.08) -> ObjectSpec:
    """A square planter: four walls (rim at ``height``), soil just below the rim, a shrub drawn on top."""
    h = side / 2
    boxes = (
        slab(-h, h, h - wall, h, 0.0, height),
        slab(-h, h, -h, -h + wall, 0.0, height),
        slab(-h, -h + wall, -h + wall, h - wall, 0.0, height),
        slab(h - wall, h, -h + wall, h - wall, 0.0, height),
        slab(-h + wall, h - wall, -h + wall, h - wall, 0.0, height - 0.05),
    )

    def shrub():
        import trimesh

        m = trimesh.creation.icosphere(subdivisions=2, radius=0.3)
        m.apply_scale((1.0, 1.0, 1.3))
        m.apply_translation((0, 0, height + 0.25))
        return [m]

    return ObjectSpec(name, "other", boxes, height, _render(boxes, extra=shrub), support_center=(0.0, h - wall / 2))


def low_wall(name: str, height: float = 0.6, length: float = 2.4, thick: float = 0.25) -> ObjectSpec:
    """A garden wall along x with a slightly wider coping stone on top."""
    boxes = (
        slab(-length / 2, length / 2, -thick / 2, thick / 2, 0.0, height - 0.05),
        slab(-length / 2 - 0.02, length / 2 + 0.02, -thick / 2 - 0.02, thick / 2 + 0.02, height - 0.05, height),
    )
    return ObjectSpec(name, "other", boxes, height, _render(boxes))


def build_all() -> tuple[ObjectSpec, ...]:
    """The 32 built-in objects in their fixed order (the order is the policies' object index)."""
    return (
        # chairs: seats 0.38-0.52 m, backrests 0.3-0.5 m above the seat
        chair("chair_low", 0.38, back=0.40),
        chair("chair_dining", 0.45, back=0.45),
        chair("chair_kitchen", 0.48, width=0.42, depth=0.46, back=0.35),
        chair("chair_high_seat", 0.52, back=0.50),
        armchair("armchair_lounge", 0.38, width=0.85, depth=0.85, back=0.45),
        armchair("armchair", 0.42, back=0.40),
        armchair("armchair_club", 0.45, width=0.9, depth=0.8, back=0.35, arm=0.22, arm_w=0.18),
        armchair("armchair_office", 0.50, width=0.66, depth=0.66, back=0.48, arm=0.2, arm_w=0.08),
        # stools
        stool("footstool", 0.25, width=0.45, padded=True),
        stool("ottoman", 0.40, width=0.55, padded=True),
        stool("stool", 0.45),
        stool("bar_stool", 0.75, width=0.36),
        # sofas: seats 0.34-0.45 m
        sofa("sofa_low", 0.34, width=2.4, depth=0.95, back=0.38),
        sofa("sofa", 0.40),
        sofa("sofa_three_seat", 0.42, width=2.3),
        sofa("loveseat", 0.45, width=1.5, depth=0.85),
        # tables
        table("table", 0.625, width=1.5, depth=1.0),
        table("table_dining", 0.725, width=1.6, depth=0.9),
        table("coffee_table", 0.45, width=1.1, depth=0.6),
        table("side_table", 0.55, width=0.5, depth=0.5, pedestal=True),
        table("counter_table", 0.90, width=1.2, depth=0.6),
        # beds
        bed("mattress_floor", 0.18, length=2.0, width=0.9, headboard=0.0, along_x=True),
        bed("bed_single", 0.50, width=1.0),
        bed("bed_double", 0.55, width=1.6, headboard=0.55),
        bed("daybed", 0.45, length=1.95, width=0.85, headboard=0.35, along_x=True),
        # objects without an obvious affordance
        crate("crate_low", 0.30, width=0.6, depth=0.4),
        crate("crate", 0.45),
        vault_box("vault_box", 0.60),
        rock("rock", 0.42),
        fountain_rim("fountain_rim", 0.45),
        planter("planter", 0.50),
        low_wall("low_wall", 0.60),
    )
