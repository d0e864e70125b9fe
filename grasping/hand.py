"""Hand geometry in GPD's terms, with Robotiq 2F-85 numbers measured from the Menagerie model."""

from __future__ import annotations

from dataclasses import asdict, dataclass

# Measured by assets/kinova_gen3/hand_measurement.py (Menagerie robotiq_2f85, collision geoms,
# gripper `base` frame; fingers driven to ctrl 0 = open and 255 = closed and settled):
# pad collision box thickness along the closing direction (y)
R2F85_FINGER_WIDTH_M = 0.0080
# pad collision box width along the finger axis (x)
R2F85_HAND_HEIGHT_M = 0.0220
# open aperture between the inner pad faces (the nominal 85 mm; closed: 0.0, the pads touch)
R2F85_OPEN_APERTURE_M = 0.0852
# palm plane: lowest height (0.1040 m above `base`) above which rays from the hand axis along +-y
# stay free for the open half-aperture minus 1 mm; pad tips at 0.1495 m -> finger length 0.0455 m
R2F85_HAND_DEPTH_M = 0.0455
# site `pinch` (0.145 m above `base`) minus the palm plane
R2F85_BASE_TO_PINCH_M = 0.0410
# site `pinch` above the gripper `base` body origin, along its z axis (the approach)
R2F85_BASE_BODY_TO_PINCH_M = 0.145


# The rest of the 2F-85 and the Gen3 wrist behind the palm, from the Menagerie collision geoms
# (assets/kinova_gen3/hand_measurement.measure_arm_body, open gripper) in GPD's hand frame: u
# along the approach from the palm plane (negative: behind it), v along the closing direction, w
# along the hand axis.
# The linkage (drivers and couplers) spreads wider than the fingers when open:
R2F85_LINKAGE_BOX_M = ((-0.0592, -0.0742, -0.0135), (-0.0001, 0.0742, 0.0135))
# The 2F-85 housing and the Gen3 bracelet (rigid to the gripper); the bracelet's connector bump
# is on one side of w, and the executor may turn the hand by 180 deg, so w is symmetric:
R2F85_BODY_BOX_M = ((-0.1630, -0.0455, -0.0747), (-0.0140, 0.0455, 0.0747))
# spherical_wrist_2 turns about the approach axis with joint 7, so it sweeps a cylinder:
# (u from, u to, radius)
GEN3_WRIST_CYLINDER_M = (-0.3065, -0.1530, 0.0532)


@dataclass(frozen=True)
class ArmBody:
    """What of the robot is behind the palm, for the table rule: boxes rigid to the hand (hand
    frame (u, v, w) lower and upper corners, m) and a cylinder about the approach axis (u from,
    u to, radius) for the last wrist link, which turns about it."""

    boxes: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...]
    wrist_cylinder: tuple[float, float, float]

    @classmethod
    def kinova_gen3_2f85(cls) -> ArmBody:
        return cls((R2F85_LINKAGE_BOX_M, R2F85_BODY_BOX_M), GEN3_WRIST_CYLINDER_M)


@dataclass(frozen=True)
class HandGeometry:
    """A parallel-jaw hand as GPD models it (metres, hand frame).

    The hand frame has its origin at the centre of the hand base (the palm plane, between the finger
    roots); `approach` points from the palm to the fingertips, the fingers close along `closing`
    and are `hand_height` thick along `finger_axis`. Each finger is a box of
    `finger_width` (closing) x `hand_depth` (approach) x `hand_height` (finger axis); their outer
    faces are `outer_diameter` apart. The palm is a box of `palm_depth` behind the palm plane
    spanning the outer diameter. `base_to_pinch` is the distance along the approach from the hand
    base to the point where the pads pinch the object (the Grasp position).
    """

    finger_width: float
    outer_diameter: float
    hand_depth: float
    hand_height: float
    init_bite: float
    max_aperture: float
    base_to_pinch: float
    palm_depth: float

    def __post_init__(self) -> None:
        if self.outer_diameter <= 2 * self.finger_width:
            raise ValueError(
                f"outer_diameter {self.outer_diameter} m must exceed two finger widths "
                f"({2 * self.finger_width} m)"
            )
        for name in ("finger_width", "hand_depth", "hand_height", "max_aperture", "palm_depth"):
            if getattr(self, name) <= 0:
                raise ValueError(f"HandGeometry.{name} must be positive, got {getattr(self, name)}")
        if not 0 <= self.init_bite < self.hand_depth:
            raise ValueError(f"init_bite {self.init_bite} m must lie in [0, hand_depth)")

    @property
    def aperture(self) -> float:
        """Gap between the inner finger faces when fully open (m)."""
        return self.outer_diameter - 2 * self.finger_width

    @classmethod
    def robotiq_2f85(cls) -> HandGeometry:
        """The Robotiq 2F-85 as measured from the Menagerie model (see the constants above).

        init_bite is GPD's default (it is a search parameter, not a hand dimension); palm_depth is
        the slab behind the palm plane that is tested for collisions (GPD tests the hand base only
        locally; the approach filter keeps the rest of the gripper off the table).
        """
        return cls(
            finger_width=R2F85_FINGER_WIDTH_M,
            outer_diameter=R2F85_OPEN_APERTURE_M + 2 * R2F85_FINGER_WIDTH_M,
            hand_depth=R2F85_HAND_DEPTH_M,
            hand_height=R2F85_HAND_HEIGHT_M,
            init_bite=0.01,
            max_aperture=0.085,
            base_to_pinch=R2F85_BASE_TO_PINCH_M,
            palm_depth=0.02,
        )

    def to_dict(self) -> dict[str, float]:
        return asdict(self)
