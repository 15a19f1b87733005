"""mimic: LeRobot-style datasets, policies and a recording/replay toolchain for collaborative robots.

MuJoCo (and robosuite, torchrl through it) fixes its GL backend when it is first imported, so the
rendering backend is chosen here, before any of mimic's modules can import them: Mesa's osmesa (CPU
offscreen) unless ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` are already set (set them before importing
mimic to use EGL or GLFW).
"""

from mimic.robots.render_env import setup_rendering

setup_rendering()
