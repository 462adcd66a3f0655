"""The tendon-driven leg: one MJCF, three variants derived with mujoco.MjSpec."""

from g2p.plant.model import (
    JOINTS,
    MUSCLES,
    TENDONS,
    Leg,
    build_model,
    chassis_position,
    joint_angles,
    tendon_lengths,
    tendon_wrap_points,
    variant_names,
)

__all__ = [
    "JOINTS",
    "MUSCLES",
    "TENDONS",
    "Leg",
    "build_model",
    "chassis_position",
    "joint_angles",
    "tendon_lengths",
    "tendon_wrap_points",
    "variant_names",
]
