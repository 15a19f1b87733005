"""The simulated demonstrator: a low-poly articulated human mopping in the lab room with the yellow box.

The body is a set of capsules (pelvis, torso, head, upper arms, forearms, thighs, shins, feet) posed
kinematically every frame (MuJoCo mocap bodies; nothing is simulated, the cameras only look).
Proportions are Winter's anthropometric segment fractions of the body height ``H`` (Winter,
*Biomechanics and Motor Control of Human Movement*, 2009): hip 0.53 H, shoulder 0.82 H, upper arm
0.186 H, forearm + hand 0.146 H + 0.05 m, thigh 0.245 H, shank 0.246 H, shoulder width 0.259 H.

Posing (box frame = world frame of this scene: ``x = u`` forward from the near tape edge, ``y = v``
to the left, ``z`` up): the mop head follows the motion path; the pelvis follows the head at a
comfortable distance behind it (clamped to stand near the near edge, as the thesis's demonstrators
did); the torso leans forward with the reach; the handle runs from the head to a point in front of
the chest on the demonstrator's dominant side; both hands hold the handle and each arm is solved
with two-link inverse kinematics (elbow down and out); the legs likewise, knees forward. The head
looks at the mop, with a small random-walk jitter (a head strap camera is never still).

The blue sheet (the clapper) is carried by an off-screen operator: it comes in from the left of the
box at 0.55 m height, reverses over the box, and goes back out, at a constant speed with a 0.1 s
turnaround (a quick human hand motion).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mimic.robots.ur10e_room import room_parts

if TYPE_CHECKING:
    import mujoco  # imported at run time only after the rendering backend is set

# Capsule segments: name -> (radius as a fraction of H, colour role).
SEGMENTS = {
    "pelvis": (0.075, "trousers"),
    "torso": (0.085, "shirt"),
    "upper_arm_l": (0.028, "shirt"),
    "upper_arm_r": (0.028, "shirt"),
    "forearm_l": (0.022, "skin"),
    "forearm_r": (0.022, "skin"),
    "thigh_l": (0.04, "trousers"),
    "thigh_r": (0.04, "trousers"),
    "shank_l": (0.032, "trousers"),
    "shank_r": (0.032, "trousers"),
    "foot_l": (0.025, "shoes"),
    "foot_r": (0.025, "shoes"),
    "neck": (0.025, "skin"),
    "handle": (0.012 / 1.75, "handle"),
}
SHEET_SIZE_M = (0.21, 0.297)  # A4 sheet of blue paper held flat (half sizes below)
HANDLE_LEN_M = 1.25


@dataclass(frozen=True)
class Demonstrator:
    """One simulated person: body, clothes and mopping style."""

    ident: int
    height_m: float  # 1.55 .. 1.92
    shirt_rgb: tuple[float, float, float]
    trousers_rgb: tuple[float, float, float]
    skin_rgb: tuple[float, float, float]
    right_handed: bool
    speed_m_s: float  # mean mop-head speed
    stroke_m: float  # stroke length


def segment_xml(name: str, radius: float, rgba: str) -> str:
    return (
        f'<body name="{name}" mocap="true"><geom name="{name}" type="capsule" size="{radius:.4f} 0.1" '
        f'rgba="{rgba}" contype="0" conaffinity="0"/></body>'
    )


def scene_xml(person: Demonstrator) -> str:
    """MJCF of the demonstration room: the shared mopping room (floor, yellow tape, wall, light,
    third-person camera: ``robots/scene/mop_room.xml``, the same file the robot scene loads) with
    the person, the mop, the sheet and the head-strap camera (box frame = this scene's world)."""
    H = person.height_m
    colours = {
        "shirt": person.shirt_rgb,
        "trousers": person.trousers_rgb,
        "skin": person.skin_rgb,
        "shoes": (0.12, 0.10, 0.09),
        "handle": (0.78, 0.78, 0.80),
    }
    rgba = {k: f"{r:.3f} {g:.3f} {b:.3f} 1" for k, (r, g, b) in colours.items()}
    segs = "\n".join(
        segment_xml(n, (r * H if n != "handle" else 0.012), rgba[role]) for n, (r, role) in SEGMENTS.items()
    )
    room = room_parts(0.0)
    room_assets, room_bodies = room.xml()
    headlight = " ".join(f'{k}="{v}"' for k, v in room.headlight.items())
    sx, sy = SHEET_SIZE_M
    return f"""<mujoco model="mop_demo_room">
  <visual><quality shadowsize="0" offsamples="0"/><global offwidth="640" offheight="480"/>
    <headlight {headlight}/></visual>
  <asset>
    {room_assets}
  </asset>
  <worldbody>
    {room_bodies}
    {segs}
    <body name="head" mocap="true"><geom type="sphere" size="{0.058 * H:.4f}" rgba="{rgba["skin"]}" contype="0" conaffinity="0"/>
      <geom type="sphere" pos="-0.01 0 0.02" size="{0.056 * H:.4f}" rgba="0.15 0.10 0.07 1" contype="0" conaffinity="0"/></body>
    <body name="hand_l" mocap="true"><geom type="sphere" size="{0.025 * H:.4f}" rgba="{rgba["skin"]}" contype="0" conaffinity="0"/></body>
    <body name="hand_r" mocap="true"><geom type="sphere" size="{0.025 * H:.4f}" rgba="{rgba["skin"]}" contype="0" conaffinity="0"/></body>
    <body name="mop_head" mocap="true">
      <geom type="box" pos="0 0 0.012" size="0.055 0.13 0.012" rgba="0.15 0.65 0.25 1" contype="0" conaffinity="0"/>
      <geom type="box" pos="0 0 0.003" size="0.056 0.131 0.003" rgba="0.95 0.95 0.92 1" contype="0" conaffinity="0"/></body>
    <body name="sheet" mocap="true" pos="0 5 0.5"><geom type="box" size="{sx / 2:.4f} {sy / 2:.4f} 0.002"
      rgba="0.05 0.25 0.85 1" contype="0" conaffinity="0"/></body>
    <body name="fp_cam" mocap="true"><camera name="first_person" fovy="75"/></body>
  </worldbody>
</mujoco>"""


def quat_z_to(direction: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) rotating +z onto ``direction``."""
    d = direction / np.linalg.norm(direction)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c < -0.999999:
        return np.array([0.0, 1.0, 0.0, 0.0])
    axis = np.cross(z, d)
    q = np.array([1.0 + c, *axis])
    return q / np.linalg.norm(q)


def look_quat(forward: np.ndarray, up_hint: tuple[float, float, float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """Quaternion (w, x, y, z) of a MuJoCo camera frame looking along ``forward`` (camera −z)."""
    f = forward / np.linalg.norm(forward)
    x = np.cross(f, np.asarray(up_hint))
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    R = np.column_stack([x, y, -f])
    import mujoco

    q = np.empty(4)
    mujoco.mju_mat2Quat(q, R.reshape(-1))
    return q


def two_link(
    root: np.ndarray, target: np.ndarray, l1: float, l2: float, bend_hint: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Middle joint and end of a two-link chain reaching for ``target`` (clamped to full stretch)."""
    v = target - root
    dist = float(np.linalg.norm(v))
    reach = min(dist, 0.999 * (l1 + l2))
    e = v / dist
    end = root + e * reach
    a = (l1**2 - l2**2 + reach**2) / (2 * reach)  # law of cosines: distance to the middle joint's foot
    h = np.sqrt(max(l1**2 - a**2, 0.0))
    b = bend_hint - np.dot(bend_hint, e) * e
    b /= np.linalg.norm(b) + 1e-12
    return root + a * e + h * b, end


def _segment(data: mujoco.MjData, model: mujoco.MjModel, name: str, a: np.ndarray, b: np.ndarray) -> None:
    """Place capsule ``name`` between points ``a`` and ``b`` (resizing its half-length)."""
    body = model.body(name)
    mid = body.mocapid[0]
    data.mocap_pos[mid] = (a + b) / 2
    data.mocap_quat[mid] = quat_z_to(b - a)
    model.geom(name).size[1] = max(np.linalg.norm(b - a) / 2, 1e-3)


class HumanPoser:
    """Poses the demonstrator, the mop and the sheet in a compiled room model (mocap bodies)."""

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, person: Demonstrator, rng: np.random.Generator
    ) -> None:
        self.m, self.d, self.p = model, data, person
        self.side = 1.0 if person.right_handed else -1.0  # dominant hand side: right = −y
        self.jitter: np.ndarray = np.zeros(2)
        self.rng = rng

    def _mocap(self, name: str, pos: np.ndarray, quat: np.ndarray | None = None) -> None:
        mid = self.m.body(name).mocapid[0]
        self.d.mocap_pos[mid] = pos
        if quat is not None:
            self.d.mocap_quat[mid] = quat

    def pose(self, head_uv: np.ndarray, sheet_pos: np.ndarray, dt: float) -> None:
        """Pose everything for one frame: the mop head at ``head_uv`` (box frame, m)."""
        H, s = self.p.height_m, self.side
        u, v = float(head_uv[0]), float(head_uv[1])
        pel = np.array([np.clip(u - 0.62 * H / 1.75 - 0.25, -0.85, 0.05), 0.55 * v + 0.12 * s, 0.0])
        reach = u - pel[0]
        lean = float(np.clip(0.45 * (reach - 0.55), 0.0, 0.35))
        yaw = float(np.arctan2(v - pel[1], max(reach, 0.2)) * 0.5)
        fwd = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        left = np.array([-fwd[1], fwd[0], 0.0])
        knee_bend = 0.03 + 0.05 * lean
        pel[2] = 0.53 * H - knee_bend
        up_t = np.cos(lean) * np.array([0, 0, 1.0]) + np.sin(lean) * fwd
        neck = pel + 0.29 * H * up_t
        head = neck + 0.10 * H * up_t + 0.02 * fwd
        _segment(self.d, self.m, "pelvis", pel - 0.09 * H * left, pel + 0.09 * H * left)
        _segment(self.d, self.m, "torso", pel + 0.06 * H * up_t, neck - 0.03 * H * up_t)
        _segment(self.d, self.m, "neck", neck - 0.02 * H * up_t, neck + 0.04 * H * up_t)
        self._mocap("head", head)
        # the mop: head on the floor, the handle towards a point in front of the chest, dominant side
        mop = np.array([u, v, 0.0])
        grip_top = neck - 0.10 * H * up_t + 0.28 * fwd - s * 0.10 * left
        hdir = (grip_top - mop) / np.linalg.norm(grip_top - mop)
        self._mocap(
            "mop_head", mop, np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        )  # yawed with the body
        joint = mop + np.array([0, 0, 0.03])
        _segment(self.d, self.m, "handle", joint, joint + HANDLE_LEN_M * hdir)
        top_len = float(np.linalg.norm(grip_top - joint))
        hands = {"top": joint + hdir * top_len, "low": joint + hdir * (top_len - 0.38)}
        for side_name, sgn in (("l", 1.0), ("r", -1.0)):
            shoulder = neck - 0.05 * H * up_t + sgn * 0.13 * H * left
            hand = hands["top"] if (sgn < 0) == (s > 0) else hands["low"]
            elbow, end = two_link(
                shoulder, hand, 0.186 * H, 0.146 * H + 0.05, np.array([0, 0, -1.0]) + sgn * 0.6 * left
            )
            _segment(self.d, self.m, f"upper_arm_{side_name}", shoulder, elbow)
            _segment(self.d, self.m, f"forearm_{side_name}", elbow, end)
            self._mocap(f"hand_{side_name}", end)
            hip = pel + sgn * 0.095 * H * left
            foot = np.array([hip[0] + (0.12 if sgn * s < 0 else -0.05), hip[1] + sgn * 0.03, 0.06 * H])
            knee, ankle = two_link(hip, foot, 0.245 * H, 0.246 * H, fwd)
            _segment(self.d, self.m, f"thigh_{side_name}", hip, knee)
            _segment(self.d, self.m, f"shank_{side_name}", knee, ankle)
            _segment(
                self.d,
                self.m,
                f"foot_{side_name}",
                ankle - 0.02 * fwd - np.array([0, 0, 0.04 * H]),
                ankle + 0.15 * fwd - np.array([0, 0, 0.05 * H]),
            )
        # head-strap camera: at the forehead, looking at the mop (+ random-walk jitter, rad)
        self.jitter = 0.97 * self.jitter + self.rng.normal(0.0, 0.25 * np.sqrt(dt), 2) * 0.1
        eye = head + 0.06 * H * fwd + 0.02 * H * np.array([0, 0, 1.0])
        look = (mop + 0.25 * fwd) - eye
        look = look / np.linalg.norm(look) + np.array([0, 0, self.jitter[0]]) + self.jitter[1] * left
        self._mocap("fp_cam", eye, look_quat(look))
        self._mocap("sheet", sheet_pos)


def sheet_position(t: float, t_rev: float, half_s: float, rng_phase: float = 0.0) -> np.ndarray:
    """Blue-sheet centre at time ``t``: in from the left (+v) to over the box, reversal at ``t_rev``.

    Constant speed in and out over ``half_s`` each, a 0.1 s parabolic turnaround at the reversal;
    parked far outside the views otherwise.
    """
    v_out, v_in, turn = 2.2, 0.05, 0.05
    tau = abs(t - t_rev)
    if tau >= half_s:
        return np.array([0.45, 3.0, -1.0])  # parked below the floor, out of every view
    x = tau if tau > turn else (tau**2 + turn**2) / (2 * turn)  # smooth |τ| near 0
    frac = x / half_s
    v = v_in + (v_out - v_in) * frac
    return np.array([0.45 + 0.02 * np.sin(rng_phase + 3 * t), v, 0.55 + 0.03 * frac])
