"""The one change of axes every export makes: inferact's world is z-up, glTF and BVH are y-up.

``ZUP_TO_YUP`` maps (x, y, z) to (x, z, -y): up stays up, the world's +y (the direction
motions face by default) becomes -z, the viewer's "into the screen". Blender's glTF and BVH
importers undo it (their defaults assume y-up), so a scene and a motion land as in inferact.
"""

import numpy as np

ZUP_TO_YUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def homogeneous(rotation: np.ndarray) -> np.ndarray:
    """The 4x4 transform of a 3x3 rotation."""
    out = np.eye(4)
    out[:3, :3] = rotation
    return out
