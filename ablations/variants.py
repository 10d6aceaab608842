"""The method's ablation switches as data: variant name -> which guidance terms are on.

``full`` is the paper's method. ``no_contact_gate`` drops Eq. (2)'s multiplier,
``no_pose_prior`` drops Eq. (5)'s prior term, ``plain_rl`` drops both (the generator
sees the plain discounted tracking return), and ``posa_labels`` derives the pose priors
from the kinematic contact estimate (:func:`inferact.motion.contact.estimate_contacts`,
our stand-in for POSA's per-vertex contacts, whose pretrained model is not public)
instead of the frame value network's pseudo labels. ``prior_paper_eq5`` is the full method with
Eq. (5)'s distance taken literally: ||q - q_bar||^2 between the object's placement (origin x, y, yaw)
and the cluster centre (pelvis x, y, heading), instead of our support-point / front-direction distance
(:func:`inferact.layout.pose_prior.prior_sq_distance`); it shows whether that departure matters.
"""

from __future__ import annotations

from dataclasses import dataclass

from inferact.errors import InferactError

LABEL_SOURCES = ("frame_value", "kinematic")
PRIOR_DISTANCES = ("support_front", "paper_eq5")


@dataclass(frozen=True)
class Variant:
    """Which guidance terms the scene layout generator's reward uses."""

    name: str
    use_contact_gate: bool
    """Multiply each episode's return by 1(sum_t c_t > 0) (Eq. 2)."""
    use_pose_prior: bool
    """Subtract alpha * ||q - q_bar||^2 (Eq. 5) and let the number of pose clusters set L."""
    label_source: str
    """Contact labels the pose priors are clustered from: 'frame_value' (Eq. 4) or 'kinematic'."""
    prior_distance: str = "support_front"
    """'support_front': object support centre vs pelvis, object front vs heading (ours); 'paper_eq5':
    ||q - q_bar||^2 on the placement (origin x, y, yaw) itself, yaw in radians."""


VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        Variant("full", use_contact_gate=True, use_pose_prior=True, label_source="frame_value"),
        Variant("no_contact_gate", use_contact_gate=False, use_pose_prior=True, label_source="frame_value"),
        Variant("no_pose_prior", use_contact_gate=True, use_pose_prior=False, label_source="frame_value"),
        Variant("plain_rl", use_contact_gate=False, use_pose_prior=False, label_source="frame_value"),
        Variant("posa_labels", use_contact_gate=True, use_pose_prior=True, label_source="kinematic"),
        Variant("prior_paper_eq5", use_contact_gate=True, use_pose_prior=True, label_source="frame_value",
                prior_distance="paper_eq5"),
    )
}


def get_variant(name: str) -> Variant:
    """The named variant; an unknown name is a one-line error listing the valid ones."""
    if name not in VARIANTS:
        raise InferactError(f"unknown variant {name!r}; use one of {', '.join(VARIANTS)}")
    return VARIANTS[name]
