"""Every test process renders offscreen: MuJoCo picks its GL backend when first imported."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
