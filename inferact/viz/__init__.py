"""Off-screen rendering, H.264 videos and Rerun recordings.

MuJoCo picks its OpenGL backend when it is first imported, so this package
defaults it to EGL (headless; Mesa's software renderer on CPU machines) before
anything below imports mujoco. An explicit ``MUJOCO_GL`` from the caller wins;
:func:`inferact.viz.render.ensure_offscreen_gl` handles the case where mujoco
was imported earlier without it.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("MESA_SHADER_CACHE_DISABLE", "true")
