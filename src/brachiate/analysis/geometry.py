"""Where the bodies are (docs/model.md, Coordinates): support hand, shoulder, free hand and hip from the angles."""

from __future__ import annotations

import numpy as np


def stick_points(hold, phi_s, theta, phi_f, arm_length: float, torso_length: float) -> dict[str, np.ndarray]:
    """Points (x, y) of the support hand, shoulder, free hand and hip; y is 0 at the ceiling, negative below.

    Arrays broadcast: pass scalars for one frame or trajectory columns for all.
    """
    hold, phi_s, theta, phi_f = (np.asarray(v, dtype=float) for v in (hold, phi_s, theta, phi_f))
    L, l = arm_length, torso_length  # noqa: E741 - the paper's L and l
    sx = hold + L * np.sin(phi_s)
    sy = -L * np.cos(phi_s)
    return {
        "hand": np.stack([hold, np.zeros_like(sx)], axis=-1),
        "shoulder": np.stack([sx, sy], axis=-1),
        "free_hand": np.stack([sx - L * np.sin(phi_f), sy + L * np.cos(phi_f)], axis=-1),
        "hip": np.stack([sx + l * np.sin(theta), sy - l * np.cos(theta)], axis=-1),
    }
