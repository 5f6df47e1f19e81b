"""The typed mechanism: every part, link, joint and limb of the automaton as frozen dataclasses.

This is what the solver hands the CAD layer and what ``mechanism.json``
serialises. A part's class is its kind (:class:`SpurGear`, :class:`Axle`,
:class:`Pulley` ...); a joint's class is the edge's kind in the kinematic
graph (:class:`Mesh`, :class:`FourBar`, :class:`Fixed` ...). Consumers
dispatch on these types (``isinstance`` or ``match``), never on strings.

JSON: :meth:`Mechanism.to_json` writes the canonical document (keys sorted,
floats rounded to 1e-9, ``kind`` and ``source`` from the class) and
:meth:`Mechanism.from_json` reads it back, so a document round-trips to the
same bytes. A field whose key is optional in the document is ``None`` when
the key is absent (``Optional`` below); ``mechanism.schema.json`` in
``cadgen/schemas`` is the document's published schema.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, ClassVar, TypeVar

SCHEMA = "cadgen.mechanism"
SCHEMA_VERSION = 1
UNITS = {"angle": "rad", "length": "mm"}

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Span = tuple[float, float]

# How a field is written: "always" (the default), "optional" (omitted when None) or "never" (a typed
# default some kinds do not carry in the document).
_OPTIONAL = {"json": "optional"}
_NEVER = {"json": "never"}


def _round(x: float) -> float:
    return float(round(float(x), 9)) + 0.0


# ----------------------------------------------------------------------------------------------- parts


@dataclass(frozen=True, kw_only=True)
class Part:
    """A physical part.

    Attributes:
        id: Unique id, ``limb/module/name`` (``crank/...`` for the crank's own parts).
        limb: Its limb, or None (the crank's parts).
        module: Its module (``m1``, ``m2``) or None.
        carrier: The link its axle (or, for a plate, itself) is fixed in.
        axle: The axle part it sits on, if any.
        position_mm: Its axle's position in the carrier's frame (in the limb's plane), if it has one.
        z_mm: Its extent along the limb's plane normal, from the plane (positive away from the midline).
        angle0_rad: Its angle relative to the carrier at crank angle 0 (absent: 0).
        glued: Glued on its axle at that axle's end, where there is no room for a collar; an axle nothing turns
            with (a pivot) is glued into the plate it stands in (absent: not glued).
    """

    KIND: ClassVar[str] = ""
    SOURCE: ClassVar[str] = ""  # "laser" or "catalog"

    id: str
    limb: str | None
    module: str | None
    carrier: str
    axle: str | None = None
    position_mm: Vec2 | None = field(default=None, metadata=_OPTIONAL)
    z_mm: Span | None = field(default=None, metadata=_OPTIONAL)
    angle0_rad: float | None = field(default=None, metadata=_OPTIONAL)
    glued: bool | None = field(default=None, metadata=_OPTIONAL)
    quantity: int = field(default=1, metadata=_NEVER)

    @property
    def kind(self) -> str:
        """The document's ``kind`` string."""
        return self.KIND

    @property
    def source(self) -> str:
        """``laser`` (cut from the sheet) or ``catalog`` (bought)."""
        return self.SOURCE

    @property
    def angle0(self) -> float:
        """Angle relative to the carrier at crank angle 0, radians."""
        return 0.0 if self.angle0_rad is None else float(self.angle0_rad)


@dataclass(frozen=True, kw_only=True)
class LaserPart(Part):
    """A part cut from the sheet."""

    SOURCE: ClassVar[str] = "laser"


@dataclass(frozen=True, kw_only=True)
class StockPart(Part):
    """A part bought by catalogue id.

    Attributes:
        catalog_id: Its catalogue id (an axle of a diameter the catalogue lacks has None).
    """

    SOURCE: ClassVar[str] = "catalog"
    catalog_id: str | None


@dataclass(frozen=True, kw_only=True)
class Axle(StockPart):
    """A steel rod; its ``axle`` is its own id.

    Attributes:
        diameter_mm: Rod diameter.
        ends_on: Parts fixed to its carrier that an end of the rod bears on (the rocker bonded under the plate
            it turns in, where no collar has room): that end is held by them (absent: none).
    """

    KIND: ClassVar[str] = "axle"
    diameter_mm: float
    ends_on: tuple[str, ...] | None = field(default=None, metadata=_OPTIONAL)


@dataclass(frozen=True, kw_only=True)
class CrankHandle(LaserPart):
    """The hand crank's arm on the crank shaft."""

    KIND: ClassVar[str] = "crank_handle"
    length_mm: float
    width_mm: float


@dataclass(frozen=True, kw_only=True)
class SpurGear(LaserPart):
    """An involute spur gear (gears D and A of a module).

    Attributes:
        fixed_to_axle: Keyed to its axle (D-flat bore) rather than turning on it.
    """

    KIND: ClassVar[str] = "spur_gear"
    teeth: int
    module_mm: float
    pitch_radius_mm: float
    thickness_mm: float
    fixed_to_axle: bool


@dataclass(frozen=True, kw_only=True)
class Bar(LaserPart):
    """A straight laser-cut bar with a hole at each end (``length_mm`` between them)."""

    length_mm: float
    width_mm: float
    thickness_mm: float


@dataclass(frozen=True, kw_only=True)
class CrankBar(Bar):
    """A four-bar's input crank B, keyed to gear A's axle."""

    KIND: ClassVar[str] = "crank_bar"


@dataclass(frozen=True, kw_only=True)
class RockerBar(Bar):
    """A four-bar's rocker C, on the pivot J."""

    KIND: ClassVar[str] = "rocker_bar"


@dataclass(frozen=True, kw_only=True)
class CouplerBar(Bar):
    """A four-bar's coupler H, pinned to B and C (no axle)."""

    KIND: ClassVar[str] = "coupler_bar"


@dataclass(frozen=True, kw_only=True)
class LinkPlate(Bar):
    """The plate of a link (thigh, shin, upper arm, forearm) from its joint along the link.

    Attributes:
        link: The link it is fixed to.
    """

    KIND: ClassVar[str] = "link_plate"
    link: str


@dataclass(frozen=True, kw_only=True)
class CamPlate(LaserPart):
    """A piece of a cam module's closed track, turning with gear A on its axle (:mod:`solver.cam`).

    Three pieces make the track, glued together: the ``back`` disc (keyed to the axle), the ``inner`` cam
    (keyed, glued on the back; its edge is the roller's path offset inwards) and the ``ring`` (glued on the
    back; its inner edge is the path offset outwards). The roller runs between inner and ring. The outlines
    follow from the module's :class:`Cam` joint (the follower's angle as a function of the cam's).

    Attributes:
        role: ``back``, ``inner`` or ``ring``.
        track: The inner cam (the :class:`Cam` joint's parent) whose path shapes it.
        radius_mm: The back disc's and ring's outside radius (the inner cam's largest).
    """

    KIND: ClassVar[str] = "cam_plate"
    role: str
    track: str
    radius_mm: float
    thickness_mm: float


@dataclass(frozen=True, kw_only=True)
class Follower(LaserPart):
    """A cam module's follower: one laser part, a spur gear on its own axle F with an arm to the roller.

    Its frame's x axis points along the arm; the roller's pin is ``arm_mm`` along it.
    """

    KIND: ClassVar[str] = "follower"
    teeth: int
    module_mm: float
    pitch_radius_mm: float
    arm_mm: float
    width_mm: float
    thickness_mm: float


@dataclass(frozen=True, kw_only=True)
class Roller(StockPart):
    """A ball bearing on a pin at the end of a follower's arm, running in its cam's track.

    Attributes:
        on: The follower whose pin carries it; ``at_mm`` is its centre in the follower's frame.
        track: The inner cam of the track it runs in.
        outer_mm, bore_mm, width_mm: The bearing's sizes.
    """

    KIND: ClassVar[str] = "roller"
    axle: None = field(default=None, metadata=_NEVER)
    on: str
    at_mm: Vec2
    track: str
    outer_mm: float
    bore_mm: float
    width_mm: float


@dataclass(frozen=True, kw_only=True)
class SpurGearPair(LaserPart):
    """A reverser: two equal spur gears that flip the crank's sense for one limb."""

    KIND: ClassVar[str] = "spur_gear_pair"
    teeth: int
    module_mm: float
    thickness_mm: float


@dataclass(frozen=True, kw_only=True)
class Pulley(StockPart):
    """A stock GT2 pulley.

    Attributes:
        teeth: Its tooth count.
        fixed_to_axle: False for a pulley that turns free on its axle (absent: fixed by its set screw).
    """

    KIND: ClassVar[str] = "pulley"
    teeth: int
    fixed_to_axle: bool | None = field(default=None, metadata=_OPTIONAL)


@dataclass(frozen=True, kw_only=True)
class Belt(StockPart):
    """A stock closed GT2 belt round two pulleys.

    Attributes:
        pulleys: Its driver and driven pulley.
        center_mm: Their centre distance as placed.
        slack_teeth: Belt length minus the path round the pulleys, in teeth.
    """

    KIND: ClassVar[str] = "belt"
    axle: None = field(default=None, metadata=_NEVER)
    pulleys: tuple[str, str]
    center_mm: float
    slack_teeth: float


@dataclass(frozen=True, kw_only=True)
class Idler(StockPart):
    """A toothed idler inside a belt's loop (``idlers_gt2.csv``), turning on its own bearings on a stud clamped
    in a slot of the limb's body plate: slid outward along the slot and clamped, it takes up the belt.

    Its ``axle`` is the stud, ``position_mm`` its centre as designed (the belt's path round the pulleys and the
    idler there is the belt's pitch length), ``z_mm`` its width along the normal.

    Attributes:
        belt: The belt it runs in.
        teeth: Its tooth count.
        slot_mm: Its centre at the two ends of its travel: backed off (loose) and pushed out (tight).
        travel_mm: The belt's path minus its pitch length at those two ends (negative: slack to fit the belt).
        wrap_deg: The belt's wrap on the smallest pulley it runs on, as designed.
    """

    KIND: ClassVar[str] = "idler"
    belt: str
    teeth: int
    slot_mm: tuple[Vec2, Vec2]
    travel_mm: Span
    wrap_deg: float


@dataclass(frozen=True, kw_only=True)
class Stud(StockPart):
    """A stud cut from threaded rod, clamped in a slot of a plate: an idler's axle.

    From the plate's outer face along the plate's normal: a washer and nut on that face; through the slot; a
    washer, a sleeve (tube stock) and a washer down to the idler, the idler, a washer and a nut, whose
    tightening clamps the stack against the plate. ``position_mm`` and ``z_mm`` are its axis and extent as
    designed (in the limb's frame); its ``axle`` is itself.

    Attributes:
        diameter_mm: Thread diameter.
        plates: The plate whose slot holds it.
        slot_mm: Its axis at the slot's two ends (in the limb's plane).
    """

    KIND: ClassVar[str] = "stud"
    diameter_mm: float
    plates: tuple[str, ...]
    slot_mm: tuple[Vec2, Vec2]


@dataclass(frozen=True, kw_only=True)
class Collar(StockPart):
    """A stop at one end of an axle's stack (``z_mm``: where it sits): a shaft collar held by its set screw
    (``catalog_id`` in ``collars.csv``), or a push-on retaining washer where a collar has no room (a
    ``push_on_retainer`` of ``fasteners.csv``: pressed on, its teeth grip the rod).

    A document of an older cadgen may list an axle's collars as one part of ``quantity`` 2 without ``z_mm``:
    those are bought but not placed.
    """

    KIND: ClassVar[str] = "collar"
    quantity: int


@dataclass(frozen=True, kw_only=True)
class Spacer(StockPart):
    """A spacer on an axle between two of its parts: a washer (``catalog_id`` a ``spacer_washer`` of the
    catalogue's fasteners) where the two are one layer gap apart, a sleeve cut from tube stock where layers
    of other parts lie between them (a rocker held off the plate its pivot stands in).

    A sleeve can also be an axle's **bushing**: glued into the plate that carries the axle (``in_plate``: its
    hole cut to the sleeve's outside) and standing out of its face, so the axle bears along the sleeve's length,
    not only the plate's thickness (the frame gives one to a body axle that gets no second bearing plate).

    Attributes:
        diameter_mm: The axle it sits on.
        outer_mm: Its outer diameter.
        in_plate: The plate it is glued into as the axle's bushing (absent: a spacer between parts).
        through: Parts bonded to that plate that the bushing is glued through as well, one laminate with it
            (a rocker bonded under its link plate, where the rod once ended on the rocker): each has a hole
            cut to the sleeve's outside.
    """

    KIND: ClassVar[str] = "spacer"
    diameter_mm: float
    outer_mm: float
    in_plate: str | None = field(default=None, metadata=_OPTIONAL)
    through: tuple[str, ...] | None = field(default=None, metadata=_OPTIONAL)


@dataclass(frozen=True, kw_only=True)
class Pin(StockPart):
    """Stock pins through two parts in adjacent layers.

    A ``pivot`` pin is a four-bar's joint: it sits in the first part and the second turns on it. A ``bond``
    makes two parts one (a rocker and the link plate it drives): two pins lock their angle.

    Attributes:
        joins: The two parts it passes through; ``at_mm`` is in the first one's frame.
        at_mm: Each pin's centre, in the first part's frame (in its limb's plane).
        fit: ``pivot`` or ``bond``.
        diameter_mm: Pin diameter.
        quantity: Number of pins (one per ``at_mm``).
        reaches: A third part the pin reaches on into, through a hole of its own (a rocker's pivot pin into the
            link plate bonded on the rocker), if any.
    """

    KIND: ClassVar[str] = "pin"
    axle: None = field(default=None, metadata=_NEVER)
    joins: tuple[str, str]
    at_mm: tuple[Vec2, ...]
    fit: str
    diameter_mm: float
    quantity: int
    reaches: str | None = field(default=None, metadata=_OPTIONAL)


@dataclass(frozen=True, kw_only=True)
class BevelPair(StockPart):
    """A mitre pair turning the crank shaft's motion into a coronal limb's plane.

    Attributes:
        quantity: Gears (2).
        shaft: The crank shaft it sits on.
        shaft_z_mm: The common apex's height along the plane normal.
        shaft_side: Which side of the apex (-1 or +1, along the body's y) the shaft's gear is.
    """

    KIND: ClassVar[str] = "bevel_pair"
    quantity: int
    shaft: str
    shaft_z_mm: float | None = field(default=None, metadata=_OPTIONAL)
    shaft_side: int | None = field(default=None, metadata=_OPTIONAL)


@dataclass(frozen=True, kw_only=True)
class TieRod(StockPart):
    """A threaded rod through parallel body plates, clamped by a washer and nut on each face of each: the frame.

    Attributes:
        start_mm: Its first end, in body coordinates.
        axis: Its direction (unit): the crank's axis; a post's, up; a brace's (joining a coronal arm's two
            standing plates), their normal.
        length_mm: Length as cut.
        diameter_mm: Thread diameter.
        plates: The plates it passes through (part ids: body plates and bearing plates).
        faces_mm: Distances from ``start_mm`` of every face of those plates (a washer and nut outside each).
    """

    KIND: ClassVar[str] = "tie_rod"
    axle: None = field(default=None, metadata=_NEVER)
    start_mm: Vec3
    axis: Vec3
    length_mm: float
    diameter_mm: float
    plates: tuple[str, ...]
    faces_mm: tuple[float, ...]


@dataclass(frozen=True, kw_only=True)
class RubberFoot(StockPart):
    """Self-adhesive rubber feet under the stand's base (it stands on them, clear of the posts' lower nuts).

    Attributes:
        plate: The base they are stuck under.
        at_mm: Each one's centre in the base's own frame (as its ``slots_mm``).
        diameter_mm: Their diameter.
        height_mm: Their height.
        quantity: How many (one per ``at_mm``).
    """

    KIND: ClassVar[str] = "rubber_foot"
    axle: None = field(default=None, metadata=_NEVER)
    plate: str
    at_mm: tuple[Vec2, ...]
    diameter_mm: float
    height_mm: float
    quantity: int


@dataclass(frozen=True, kw_only=True)
class BearingPlate(LaserPart):
    """A second plate parallel to a limb's body plate, beyond the inner end of its stack: each axle it
    carries turns in two plates (the body plate and this one), and the crank shaft passes through it.

    A coronal or transverse limb's is one too: standing on the base on a foot of its own (a coronal arm's) or
    on the limb's posts (a transverse arm's), the mitre pair's output axle passing through it (not the crank
    shaft). So is a mitre bracket: a plate just above the mitre pair's output gear (on a transverse limb's
    posts, or on a foot of its own), holding its output axle in line; where no other plate fits between it
    and the stack, it carries the limb's body axles too.

    Attributes:
        axles: The body axles whose inner ends it carries (each lengthened to reach it).
        against: Another bearing plate it lies face to face with (one laminate), if any.
        crank: False for a plate the crank shaft does not pass through (a mitre bracket, a coronal or
            transverse limb's bearing plate); absent: it does.
        head_mm: The figure's head and spine grown on the plate (the legs' laminate at the midline), in its
            limb's plane coordinates: ``(x0, y0, x1, y1, d, w)``, a spine ``w`` wide from ``(x0, y0)`` inside
            the plate up to the head, a disc of diameter ``d`` centred on ``(x1, y1)``; absent: none.
    """

    KIND: ClassVar[str] = "bearing_plate"
    axle: None = field(default=None, metadata=_NEVER)
    axles: tuple[str, ...]
    against: str | None = field(default=None, metadata=_OPTIONAL)
    crank: bool | None = field(default=None, metadata=_OPTIONAL)
    head_mm: tuple[float, float, float, float, float, float] | None = field(default=None, metadata=_OPTIONAL)


@dataclass(frozen=True, kw_only=True)
class RodFitting(StockPart):
    """Nuts or washers on a tie rod, one against each face of the plates it clamps, or on an idler's stud.

    Attributes:
        rod: The tie rod (or stud).
        at_mm: Each one's near face, as a distance along the rod from its start (a stud's start: its lower
            end, ``z_mm[0]``, along the limb's normal); ``side`` says which way it extends (+1 along the rod,
            -1 back).
        sides: +1 or -1 for each.
        thickness_mm: Its thickness.
        outer_mm: Across corners (nut) or outer diameter (washer).
        quantity: How many (one per ``at_mm``).
    """

    axle: None = field(default=None, metadata=_NEVER)
    rod: str
    at_mm: tuple[float, ...]
    sides: tuple[int, ...]
    thickness_mm: float
    outer_mm: float
    quantity: int


@dataclass(frozen=True, kw_only=True)
class Nut(RodFitting):
    """Hex nuts on a tie rod."""

    KIND: ClassVar[str] = "hex_nut"


@dataclass(frozen=True, kw_only=True)
class Washer(RodFitting):
    """Flat washers on a tie rod, between a plate and its nut."""

    KIND: ClassVar[str] = "washer"


@dataclass(frozen=True, kw_only=True)
class BasePlate(LaserPart):
    """The stand's base: a horizontal plate the frame's outer plates stand in by tabs through its slots.

    Attributes:
        corner_mm: Its lower corner (body coordinates): the base spans ``size_mm`` along ``x_dir`` and the
            crank's axis from there, and the sheet's thickness up.
        x_dir: Its first side's direction (unit, horizontal, across the crank's axis).
        size_mm: Its size along ``x_dir`` and along the crank's axis.
        feet: The limbs whose body plates stand on it.
        foot_mm: Each foot's span along ``x_dir`` (from ``corner_mm``); every foot has a tab at each end.
        tab_mm: Each tab's width along ``x_dir``.
        slots_mm: Its slots ``(x0, y0, x1, y1)`` in its own frame (x along ``x_dir``, y along the axis).
        holes_mm: Its round holes ``(x, y, d)`` in that frame (the posts' rods), if any.
        side_feet: Upright body plates across the body (a coronal limb's) standing on it by a foot of their
            own: ``(limb, y0, y1)``, the foot's span along the crank's axis in that frame, if any.
    """

    KIND: ClassVar[str] = "base_plate"
    axle: None = field(default=None, metadata=_NEVER)
    corner_mm: Vec3
    x_dir: Vec3
    size_mm: Vec2
    feet: tuple[str, ...]
    foot_mm: Span
    tab_mm: float
    slots_mm: tuple[tuple[float, float, float, float], ...]
    holes_mm: tuple[tuple[float, float, float], ...] | None = field(default=None, metadata=_OPTIONAL)
    side_feet: tuple[tuple[str, float, float], ...] | None = field(default=None, metadata=_OPTIONAL)


# ---------------------------------------------------------------------------------------------- joints


@dataclass(frozen=True, kw_only=True)
class Joint:
    """An edge of the kinematic graph: ``parent`` drives ``child``."""

    KIND: ClassVar[str] = ""
    parent: str
    child: str

    @property
    def kind(self) -> str:
        """The document's ``kind`` string."""
        return self.KIND


@dataclass(frozen=True, kw_only=True)
class Drive(Joint):
    """The crank turns a crank pulley ``ratio`` times (its sign: the sense in the limb's plane)."""

    KIND: ClassVar[str] = "drive"
    ratio: float
    bevel: bool
    reverser: bool


@dataclass(frozen=True, kw_only=True)
class BeltDrive(Joint):
    """A belt: the driven pulley turns ``ratio`` (driver / driven teeth) times the driver."""

    KIND: ClassVar[str] = "belt"
    belt: str
    ratio: float


@dataclass(frozen=True, kw_only=True)
class Mesh(Joint):
    """Two gears on axles fixed in one carrier: the child turns ``ratio`` (-1) times the parent."""

    KIND: ClassVar[str] = "mesh"
    carrier: str
    ratio: float


@dataclass(frozen=True, kw_only=True)
class Fixed(Joint):
    """Two parts rigidly joined (same absolute rotation from the start)."""

    KIND: ClassVar[str] = "fixed"
    offset_rad: float


@dataclass(frozen=True, kw_only=True)
class FourBar(Joint):
    """A crank-rocker: input crank ``parent``, rocker ``child``, ``coupler`` between them.

    Attributes:
        bars_mm: Crank, rocker, ground and coupler lengths, as cut.
        ground_dir_rad: Direction from the crank's axle to the rocker's pivot in the carrier.
        branch: Which of the two assemblies (+1 or -1).
    """

    KIND: ClassVar[str] = "fourbar"
    coupler: str
    carrier: str
    bars_mm: tuple[float, float, float, float]
    ground_dir_rad: float
    branch: int


@dataclass(frozen=True, kw_only=True)
class Cam(Joint):
    """A cam and its follower: ``parent`` the inner cam, ``child`` the follower, both on axles of ``carrier``.

    The follower's angle relative to the carrier is ``series`` (``a0, a1, b1, a2, b2 ...``: ``a0 + sum a_k cos
    k theta + b_k sin k theta``) of the cam's angle ``theta`` relative to the carrier; the track is cut so that
    the roller, ``arm_mm`` along the follower's arm, rolls in it at that angle (:func:`solver.cam.track_pitch_curve`).

    Attributes:
        roller: The roller.
        arm_mm: Follower axle to roller centre.
        running_mm: The roller's total clearance in the track.
        series: The follower's angle as a function of the cam's, radians.
    """

    KIND: ClassVar[str] = "cam"
    carrier: str
    roller: str
    arm_mm: float
    running_mm: float
    series: tuple[float, ...]


@dataclass(frozen=True, kw_only=True)
class Mount(Joint):
    """A link fixed to its rocker at ``offset_rad``."""

    KIND: ClassVar[str] = "mount"
    offset_rad: float


@dataclass(frozen=True, kw_only=True)
class Rigid(Joint):
    """A fixed bone's link fixed to its parent link at ``offset_rad``."""

    KIND: ClassVar[str] = "rigid"
    offset_rad: float


# ----------------------------------------------------------------------------------------------- links


@dataclass(frozen=True, kw_only=True)
class Link:
    """A rigid body of the kinematic graph."""

    KIND: ClassVar[str] = ""
    id: str

    @property
    def kind(self) -> str:
        """The document's ``kind`` string."""
        return self.KIND


@dataclass(frozen=True, kw_only=True)
class Body(Link):
    """The stationary body (frame) every root module is fixed in."""

    KIND: ClassVar[str] = "body"
    id: str = "body"
    plane: None = None


@dataclass(frozen=True, kw_only=True)
class LimbLink(Link):
    """A limb's link ``l1`` or ``l2`` (one bone).

    Attributes:
        driven: Moved by a module (False: a fixed bone, held at its mean angle).
    """

    KIND: ClassVar[str] = "link"
    limb: str
    bone: str
    length_mm: float
    driven: bool


# ------------------------------------------------------------------------------------- limbs and the rest


@dataclass(frozen=True, kw_only=True)
class ModuleFit:
    """A bone's fitted oscillation module (ratios to the ground bar ``g``)."""

    b: float
    c: float
    g: float
    h: float
    branch: int
    theta0: float
    beta: float
    turns: int


@dataclass(frozen=True, kw_only=True)
class CamFit:
    """A bone's cam module, chosen over its four-bar (:func:`solver.cam.choose_cams`).

    Attributes:
        teeth_a, teeth_k, teeth_f: Gear A, the knee gear, the follower's gear.
        arm_mm: The follower's arm.
        max_pressure_deg: Largest pressure angle over the turn.
        min_curvature_mm: Smallest radius of curvature of the roller's path.
        radius_mm: The track's outside radius.
        rms_deg: What the cam leaves (its spectrum's truncation); ``fourbar_rms_deg``: what the four-bar left.
        parts_added: Parts it adds over the four-bar.
        reduction: Gear A has this many times gear D's teeth (its module's input turns that many times per cycle).
    """

    teeth_a: int
    teeth_k: int
    teeth_f: int
    arm_mm: float
    max_pressure_deg: float
    min_curvature_mm: float
    radius_mm: float
    rms_deg: float
    fourbar_rms_deg: float
    parts_added: int
    reduction: int = 1

    @property
    def teeth_d(self) -> int:
        """Gear D's teeth."""
        return self.teeth_a // self.reduction


@dataclass(frozen=True, kw_only=True)
class BoneFidelity:
    """How well a bone replays the mocap, degrees."""

    range_deg: float
    fixed: bool
    rms_deg: float
    max_deg: float
    rms_final_deg: float


@dataclass(frozen=True, kw_only=True)
class Limb:
    """A limb's plane and links.

    Attributes:
        name: ``left_leg`` ...
        plane: ``sagittal``, ``coronal`` or ``transverse``.
        origin_mm: The root joint in body axes (forward, left, up).
        e1, e2: The plane's in-plane axes; ``normal`` points away from the body's midline.
        links: Link lengths ``{"l1": .., "l2": ..}``, mm.
        modules: The modules that move it (``m1``, ``m2``).
        fit: Per bone its module's fit, or None for a fixed bone.
        fidelity: Per bone its fidelity (after :func:`solver.mechanism.attach_fidelity`).
        cams: Per bone driven by a cam module its figures (absent: four-bars only); ``fit`` keeps the four-bar's.
        spread_mm: How far the plane was moved out of the way (sideways for a sagittal limb, forward for a
            coronal one, up for a transverse one); ``lateral_spread_mm``: a coronal or transverse joint moved
            sideways.
    """

    name: str
    plane: str
    origin_mm: Vec3
    e1: Vec3
    e2: Vec3
    normal: Vec3
    links: Mapping[str, float]
    bones_mm: tuple[float, ...]
    root_direction_deg: float
    bevel: str | None
    shoulder_plate: bool
    modules: tuple[str, ...] = ()
    fit: Mapping[str, ModuleFit | None] = field(default_factory=dict)
    fidelity: Mapping[str, BoneFidelity] | None = field(default=None, metadata=_OPTIONAL)
    spread_mm: float | None = field(default=None, metadata=_OPTIONAL)
    lateral_spread_mm: float | None = field(default=None, metadata=_OPTIONAL)
    cams: Mapping[str, CamFit] | None = field(default=None, metadata=_OPTIONAL)


@dataclass(frozen=True, kw_only=True)
class Crank:
    """The hand crank: its shaft along ``axis`` through ``position_mm`` (body axes)."""

    id: str = "crank"
    axis: Vec3
    position_mm: Vec3
    sense: int
    turns_per_cycle: int = 1


@dataclass(frozen=True, kw_only=True)
class Sheet:
    """The laser sheet every laser part is cut from."""

    catalog_id: str
    thickness_mm: float
    material: str


@dataclass(frozen=True, kw_only=True)
class Cycle:
    """One motion cycle: its period and samples; the crank turns ``crank_turns`` times in it."""

    period_s: float
    samples: int
    crank_turns: int = 1


@dataclass(frozen=True, kw_only=True)
class LayoutSummary:
    """The layout solve's figures (scale, status, energy terms, problem size) and the clearance it kept.

    ``clearance_mm`` is the least room the layout keeps between parts in relative motion
    (:attr:`solver.layout.LayoutSettings.clearance_mm`); the retention, the belt tensioners, the frame and the
    check read it here so that one setting rules them all.
    """

    scale_mm: float
    status: str
    energy: Mapping[str, float]
    variables: int
    binaries: int
    constraints: int
    clearance_mm: float = 1.0


def keyed(p: Part) -> bool:
    """True when the part turns with its axle by a D-hole on the axle's flat.

    Gears fixed to their axle, crank bars, the crank's handle, a cam module's follower and the cam's back disc
    and inner cam are keyed; a rocker and its link plate turn
    free on the pivot (the next module's hub) and are bonded to each other by pins; set-screw pulleys and
    collars need no flat.
    """
    if isinstance(p, SpurGear):
        return bool(p.fixed_to_axle)
    if isinstance(p, CamPlate):
        return p.role != "ring"  # the ring has no hole: it is glued on the back disc
    return isinstance(p, (CrankBar, CrankHandle, Follower))


def holds_place(p: Part) -> bool:
    """True when the part holds its place on its axle by itself: a collar (or push-on retainer), a pulley
    on its set screw, or a mitre pair (each gear on its hub's set screw)."""
    return isinstance(p, (Collar, BevelPair)) or (isinstance(p, Pulley) and p.fixed_to_axle is not False)


def turns_with_axle(p: Part) -> bool:
    """True when the part turns with its axle: keyed to it, or held by a set screw or a retainer's grip."""
    return keyed(p) or holds_place(p)


P = TypeVar("P", bound=Part)

PART_TYPES: dict[str, type[Part]] = {c.KIND: c for c in (
    Axle, CrankHandle, SpurGear, CrankBar, RockerBar, CouplerBar, LinkPlate, SpurGearPair, Pulley, Belt, Collar,
    Spacer, BevelPair, Pin, TieRod, Nut, Washer, BasePlate, BearingPlate, Idler, Stud, RubberFoot, CamPlate,
    Follower, Roller)}
JOINT_TYPES: dict[str, type[Joint]] = {c.KIND: c for c in (Drive, BeltDrive, Mesh, Fixed, FourBar, Cam, Mount,
                                                            Rigid)}
LINK_TYPES: dict[str, type[Link]] = {c.KIND: c for c in (Body, LimbLink)}


@dataclass(frozen=True, kw_only=True)
class Mechanism:
    """The whole automaton: what ``cadgen build`` makes and ``mechanism.json`` holds.

    Attributes:
        name: The design's name.
        sheet: The laser sheet (its thickness is every laser part's).
        gear_module_mm: The spur gears' module.
        cycle: The motion cycle.
        crank: The hand crank.
        limbs, links, parts, joints: The limbs, the kinematic graph's bodies, every part, its edges.
        layout: The layout's figures.
    """

    name: str
    sheet: Sheet
    gear_module_mm: float
    cycle: Cycle
    crank: Crank
    limbs: tuple[Limb, ...]
    links: tuple[Link, ...]
    parts: tuple[Part, ...]
    joints: tuple[Joint, ...]
    layout: LayoutSummary

    @property
    def status(self) -> str:
        """The layout's status (``optimal`` ...)."""
        return self.layout.status

    @cached_property
    def _parts(self) -> dict[str, Part]:
        return {p.id: p for p in self.parts}

    @cached_property
    def _links(self) -> dict[str, Link]:
        return {lk.id: lk for lk in self.links}

    def part(self, pid: str) -> Part:
        """The part with id ``pid`` (KeyError if there is none)."""
        return self._parts[pid]

    def get_part(self, pid: str | None) -> Part | None:
        """The part with id ``pid``, or None."""
        return None if pid is None else self._parts.get(pid)

    def link(self, lid: str) -> Link:
        """The link with id ``lid``."""
        return self._links[lid]

    def has_link(self, lid: str) -> bool:
        """Whether ``lid`` is a link."""
        return lid in self._links

    def limb(self, name: str) -> Limb:
        """The limb called ``name``."""
        for lb in self.limbs:
            if lb.name == name:
                return lb
        raise KeyError(name)

    def parts_of(self, kind: type[P], limb: str | None = None) -> Iterator[P]:
        """The parts of a type (and its subclasses), optionally of one limb, in document order."""
        return (p for p in self.parts if isinstance(p, kind) and (limb is None or p.limb == limb))

    def joints_of(self, kind: type[Joint]) -> Iterator[Any]:
        """The joints of a type, in document order."""
        return (j for j in self.joints if isinstance(j, kind))

    def on_axle(self, axle: str) -> list[Part]:
        """The parts sitting on ``axle`` (the axle itself excluded)."""
        return [p for p in self.parts if p.axle == axle and p.id != axle]

    def replace(self, **changes: Any) -> Mechanism:
        """A copy with fields replaced (the lookups are rebuilt)."""
        return dataclasses.replace(self, **changes)

    def replace_part(self, new: Part) -> Mechanism:
        """A copy with the part of ``new.id`` replaced by ``new``."""
        return self.replace(parts=tuple(new if p.id == new.id else p for p in self.parts))

    def replace_limb(self, new: Limb) -> Mechanism:
        """A copy with the limb of ``new.name`` replaced by ``new``."""
        return self.replace(limbs=tuple(new if lb.name == new.name else lb for lb in self.limbs))

    # ------------------------------------------------------------------------------------------ JSON

    def to_json(self) -> dict[str, Any]:
        """The canonical document (plain dicts, lists, numbers, strings; keys sorted, floats to 1e-9)."""
        doc = _encode(self)
        doc.update({"schema": SCHEMA, "version": SCHEMA_VERSION, "units": dict(UNITS)})
        return _canonical(doc)

    def dumps(self) -> str:
        """The document as canonical JSON text (same mechanism, same bytes)."""
        return json.dumps(self.to_json(), indent=1, sort_keys=True, allow_nan=False) + "\n"

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Mechanism:
        """Read a document (already checked against ``mechanism.schema.json``).

        Raises:
            KeyError, TypeError, ValueError: A document the schema would refuse (unknown kind, missing key).
        """
        return Mechanism(
            name=doc["name"],
            sheet=_decode(Sheet, doc["sheet"]),
            gear_module_mm=doc["gear_module_mm"],
            cycle=_decode(Cycle, doc["cycle"]),
            crank=_decode(Crank, doc["crank"]),
            limbs=tuple(_decode_limb(lb) for lb in doc["limbs"]),
            links=tuple(_decode(LINK_TYPES[lk["kind"]], lk) for lk in doc["links"]),
            parts=tuple(_decode(PART_TYPES[p["kind"]], p) for p in doc["parts"]),
            joints=tuple(_decode(JOINT_TYPES[j["kind"]], j) for j in doc["joints"]),
            layout=_decode(LayoutSummary, doc["layout"]),
        )


def _encode(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out: dict[str, Any] = {}
        for f in dataclasses.fields(obj):
            mode = f.metadata.get("json", "always")
            value = getattr(obj, f.name)
            if mode == "never" or (mode == "optional" and value is None):
                continue
            out[f.name] = _encode(value)
        kind = getattr(type(obj), "KIND", "")
        if kind:
            out["kind"] = kind
        source = getattr(type(obj), "SOURCE", "")
        if source:
            out["source"] = source
        return out
    if isinstance(obj, Mapping):
        return {k: _encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v) for v in obj]
    return obj


def _tuples(x: Any) -> Any:
    if isinstance(x, list):
        return tuple(_tuples(v) for v in x)
    return x


def _decode(cls: type, d: Mapping[str, Any]) -> Any:
    """A dataclass from its document keys (``kind`` and ``source`` come from the class)."""
    names = {f.name for f in dataclasses.fields(cls) if f.metadata.get("json") != "never"}
    unknown = set(d) - names - {"kind", "source"}
    if unknown:
        raise KeyError(f"{cls.__name__} has no field {min(unknown)!r}")
    src = getattr(cls, "SOURCE", "")
    if src and d.get("source", src) != src:
        raise ValueError(f"a {cls.KIND} is a {src} part, not {d['source']!r}")
    return cls(**{k: _tuples(v) for k, v in d.items() if k in names})


def _decode_limb(d: Mapping[str, Any]) -> Limb:
    d = dict(d)
    d["fit"] = {k: None if v is None else _decode(ModuleFit, v) for k, v in d.get("fit", {}).items()}
    if d.get("fidelity") is not None:
        d["fidelity"] = {k: _decode(BoneFidelity, v) for k, v in d["fidelity"].items()}
    if d.get("cams") is not None:
        d["cams"] = {k: _decode(CamFit, v) for k, v in d["cams"].items()}
    d["links"] = dict(d["links"])
    return _decode(Limb, d)


def _canonical(x: Any) -> Any:
    """Keys sorted, floats rounded to 1e-9 (and -0.0 made 0.0), numpy scalars made plain."""
    if isinstance(x, Mapping):
        return {k: _canonical(x[k]) for k in sorted(x)}
    if isinstance(x, (list, tuple)):
        return [_canonical(v) for v in x]
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, float):
        return _round(x)
    if hasattr(x, "dtype"):  # numpy scalars
        return _round(float(x)) if x.dtype.kind == "f" else int(x)
    return x
