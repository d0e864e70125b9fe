"""Measure the Robotiq 2F-85 hand geometry (GPD parameters) from the MuJoCo Menagerie model.

Printed by `python scripts/tools/measure_2f85_hand.py`; tests/test_grasping_hand.py checks the
constants of grasping/hand.py against `measure()`.

All numbers are in metres, in the gripper `base` body frame (z = approach, from the base toward the
fingertips; y = closing direction, the fingers sit at +-y; x = along the pad width). The printed
constants are copied into grasping/hand.py.

Method:
- compile `mujoco_menagerie.get('robotiq_2f85').spec('2f85')`, gravity off, drive the finger
  actuator to ctrl 0 (open) and 255 (closed) and step until the joint velocities vanish;
- pads = the collision boxes `{left,right}_pad{1,2}`: their corners in the base frame give the pad
  thickness along y (finger_width), the pad width along x (hand_height), the pad tip height, and the
  aperture between the inner pad faces;
- palm plane = the lowest height above which a ray cast from the hand axis along +-y (at three x
  across the pad width, collision geoms only) stays free for at least the open half-aperture minus
  1 mm, i.e. where an object as wide as the opening can go no deeper into the open hand;
- hand_depth = pad tip - palm plane; base_to_pinch = site `pinch` - palm plane.
"""

from __future__ import annotations

import mujoco
import mujoco_menagerie
import numpy as np

PAD_GEOMS = ("left_pad1", "left_pad2", "right_pad1", "right_pad2")
SETTLE_STEPS = 3000
PROFILE_STEP_M = 0.0005
APERTURE_TOLERANCE_M = 0.001


def _settled(model: mujoco.MjModel, ctrl: float) -> mujoco.MjData:
    data = mujoco.MjData(model)
    data.ctrl[0] = ctrl
    for _ in range(SETTLE_STEPS):
        mujoco.mj_step(model, data)
    if np.abs(data.qvel).max() > 1e-6:
        raise RuntimeError(
            f"gripper did not settle at ctrl {ctrl}: max |qvel| {np.abs(data.qvel).max()}"
        )
    return data


def _base_frame(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
    return data.xpos[body].copy(), data.xmat[body].reshape(3, 3).copy()


def _pad_corners_base(model: mujoco.MjModel, data: mujoco.MjData, side: str) -> np.ndarray:
    """Corners (16, 3) of one side's two pad collision boxes in the base frame."""
    p_base, r_base = _base_frame(model, data)
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], dtype=float)
    corners = []
    for name in PAD_GEOMS:
        if not name.startswith(side):
            continue
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        local = signs * model.geom_size[g]
        world = data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T
        corners.append((world - p_base) @ r_base)
    return np.concatenate(corners)


def _free_half_width(model: mujoco.MjModel, data: mujoco.MjData, x: float, z: float) -> float:
    """Smallest distance from the hand axis point (x, 0, z) to a collision geom along +-y."""
    p_base, r_base = _base_frame(model, data)
    groups = np.zeros(6, dtype=np.uint8)
    groups[3] = 1  # the 2F-85 collision geoms
    hit = np.zeros(1, dtype=np.int32)
    dists = []
    for sign in (1.0, -1.0):
        origin = p_base + r_base @ np.array([x, 0.0, z])
        direction = r_base @ np.array([0.0, sign, 0.0])
        d = mujoco.mj_ray(model, data, origin, direction, groups, 1, -1, hit)
        dists.append(np.inf if d < 0 else d)
    return min(dists)


def measure() -> dict[str, float]:
    """The hand's dimensions (m) in the gripper `base` frame, keyed like HandGeometry."""
    spec = mujoco_menagerie.get("robotiq_2f85").spec("2f85")
    model = spec.compile()
    model.opt.gravity[:] = 0.0
    out: dict[str, float] = {}
    for label, ctrl in (("open", 0.0), ("closed", 255.0)):
        data = _settled(model, ctrl)
        right = _pad_corners_base(model, data, "right")
        left = _pad_corners_base(model, data, "left")
        out[f"aperture_{label}"] = right[:, 1].min() - left[:, 1].max()
        if label == "open":
            out["finger_width"] = right[:, 1].max() - right[:, 1].min()
            out["hand_height"] = right[:, 0].max() - right[:, 0].min()
            out["pad_tip_z"] = right[:, 2].max()
            out["pad_bottom_z"] = right[:, 2].min()
            open_data = data
    half_gap = out["aperture_open"] / 2 - APERTURE_TOLERANCE_M
    xs = np.array([-1.0, 0.0, 1.0]) * (out["hand_height"] / 2 - 0.0005)
    z = out["pad_bottom_z"]
    while min(_free_half_width(model, open_data, x, z - PROFILE_STEP_M) for x in xs) >= half_gap:
        z -= PROFILE_STEP_M
    out["palm_z"] = z
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "pinch")
    p_base, r_base = _base_frame(model, open_data)
    out["pinch_z"] = float((open_data.site_xpos[site] - p_base) @ r_base[:, 2])
    out["hand_depth"] = out["pad_tip_z"] - out["palm_z"]
    out["base_to_pinch"] = out["pinch_z"] - out["palm_z"]
    out["outer_diameter"] = out["aperture_open"] + 2 * out["finger_width"]
    return out


# Bodies behind the palm, by what they are to the table rule (grasping.hand.ArmBody).
LINKAGE_BODIES = ("left_driver", "right_driver", "left_coupler", "right_coupler")
BODY_BODIES = ("base", "bracelet_link")
WRIST_BODY = "spherical_wrist_2_link"


def _geom_points(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> np.ndarray:
    """World points bounding a geom: a mesh's vertices, else the corners of its bounding box."""
    if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        local = model.mesh_vert[start : start + count]
    else:
        centre, half = model.geom_aabb[geom, :3], model.geom_aabb[geom, 3:]
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        local = centre + signs * half
    return local @ data.geom_xmat[geom].reshape(3, 3).T + data.geom_xpos[geom]


def measure_arm_body() -> dict[str, tuple[float, ...]]:
    """The robot behind the palm in GPD's hand frame (u along the approach from the palm plane,
    v closing, w hand axis; m) with the gripper open: the (lower, upper) corners of the linkage's
    and of the housing + bracelet's collision geoms (w made symmetric: the hand may be turned by
    180 deg), and the u range and radius about the approach axis of the last wrist link."""
    from assets.kinova_gen3 import robot

    model = robot.build_robot_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    tcp = model.site(robot.TCP_SITE).id
    rot, pinch = data.site_xmat[tcp].reshape(3, 3), data.site_xpos[tcp]
    palm_to_pinch = measure()["base_to_pinch"]

    def hand_frame(bodies: tuple[str, ...]) -> np.ndarray:
        ids = {model.body(n).id for n in bodies}
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in ids]
        geoms = [g for g in geoms if model.geom_contype[g] or model.geom_conaffinity[g]]
        local = (np.vstack([_geom_points(model, data, g) for g in geoms]) - pinch) @ rot
        # site axes: z approach, y closing, x = -(approach x closing) along the pad width
        return np.column_stack([local[:, 2] + palm_to_pinch, local[:, 1], -local[:, 0]])

    out: dict[str, tuple[float, ...]] = {}
    for name, bodies in (("linkage", LINKAGE_BODIES), ("body", BODY_BODIES)):
        uvw = hand_frame(tuple(robot.GRIPPER_PREFIX + b for b in bodies if b != "bracelet_link"))
        if "bracelet_link" in bodies:
            uvw = np.vstack([uvw, hand_frame(("bracelet_link",))])
        w = float(np.abs(uvw[:, 2]).max())
        out[name] = (*uvw[:, :2].min(axis=0), -w, *uvw[:, :2].max(axis=0), w)
    wrist = hand_frame((WRIST_BODY,))
    out["wrist"] = (wrist[:, 0].min(), wrist[:, 0].max(), np.hypot(wrist[:, 1], wrist[:, 2]).max())
    return {k: tuple(float(x) for x in v) for k, v in out.items()}
