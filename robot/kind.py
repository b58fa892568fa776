"""A robot kind: what the simulator needs to know of a robot, declared as data.

The robot is a registered kind (:data:`KINDS`), like a strategy or a payload shape: a kind
declares its parameter dataclass, the sizes, labels and units of its coordinates ``q``, its
rates ``zd`` and its motor torques ``tau``, the layout of the controller's packed reference
(named fields with their offsets, never slot numbers), the quantities its controller senses and
the parts a view draws, and it builds its plant, its controller and its initial state. Whatever
else sizes an array, a message or a record column after a robot asks its kind.

The built-in kinds live in :mod:`robot.kinds` (the paper's WMM, :mod:`robot.kinds.wmm`, and the
omnidirectional base, :mod:`robot.kinds.omni`); a user's plugin registers its own with
``KINDS.register(name)``. The robot core never imports a kind (``tests/test_layers.py``):
the WMM's own layouts are data of its core modules (:data:`robot.kernel.REFERENCE`), which its
kind declares.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

from robot.registry import Registry

__all__ = ["Drawing", "Field", "Layout", "Part", "RobotKind", "KINDS"]


@dataclass(frozen=True)
class Field:
    """One named field of a layout: ``size`` numbers with their ``labels`` and ``units`` (one
    each, or one unit for all)."""

    name: str
    size: int
    unit: str | tuple[str, ...] = ""
    labels: tuple[str, ...] = ()
    doc: str = ""

    def __post_init__(self) -> None:
        if self.size < 1:
            raise ValueError(f"field {self.name!r}: size must be >= 1, got {self.size}")
        if self.labels and len(self.labels) != self.size:
            raise ValueError(f"field {self.name!r}: {len(self.labels)} labels for "
                             f"{self.size} numbers")
        if isinstance(self.unit, tuple) and len(self.unit) != self.size:
            raise ValueError(f"field {self.name!r}: {len(self.unit)} units for "
                             f"{self.size} numbers")

    @property
    def units(self) -> tuple[str, ...]:
        """One unit per number."""
        return self.unit if isinstance(self.unit, tuple) else (self.unit,) * self.size


class Layout:
    """Named fields packed one after another into a flat array of numbers.

    ``layout.x_d`` is the slice of the field ``x_d`` (or of a group of consecutive fields named
    in ``groups``), ``layout.offset("x_d")`` its first index, ``layout.size`` the total."""

    def __init__(self, name: str, fields: Sequence[Field],
                 groups: dict[str, tuple[str, ...]] | None = None) -> None:
        self.name = name
        self.fields = tuple(fields)
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"layout {name!r}: a field name appears twice ({names})")
        slices: dict[str, slice] = {}
        at = 0
        for f in self.fields:
            slices[f.name] = slice(at, at + f.size)
            at += f.size
        self.size = at
        for group, members in (groups or {}).items():
            if group in slices:
                raise ValueError(f"layout {name!r}: group {group!r} is also a field")
            idx = [names.index(m) for m in members]
            if idx != list(range(idx[0], idx[0] + len(idx))):
                raise ValueError(f"layout {name!r}: group {group!r} is not consecutive fields")
            slices[group] = slice(slices[members[0]].start, slices[members[-1]].stop)
        self._slices = slices
        self.groups = dict(groups or {})
        for key, sl in slices.items():  # plain attributes: a hot path's lookups cost nothing more
            if key in self.__dict__ or hasattr(type(self), key):
                raise ValueError(f"layout {name!r}: field name {key!r} is reserved")
            self.__dict__[key] = sl

    def __getattr__(self, name: str) -> slice:
        # only reached for a name that is no field (the fields are instance attributes)
        raise AttributeError(f"layout {self.__dict__.get('name')!r} has no field {name!r}")

    def slice(self, name: str) -> slice:
        """The slice of field or group ``name``."""
        try:
            return self._slices[name]
        except KeyError:
            raise AttributeError(f"layout {self.name!r} has no field {name!r}") from None

    def offset(self, name: str) -> int:
        """The first index of field or group ``name``."""
        return self.slice(name).start

    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    def labels(self) -> tuple[str, ...]:
        """One label per number: the field's own labels, else ``name[i]``."""
        out: list[str] = []
        for f in self.fields:
            out.extend(f.labels or ((f.name,) if f.size == 1 else
                                    tuple(f"{f.name}[{i}]" for i in range(f.size))))
        return tuple(out)

    def units(self) -> tuple[str, ...]:
        return tuple(u for f in self.fields for u in f.units)

    def __len__(self) -> int:
        return self.size

    def __repr__(self) -> str:
        return f"Layout({self.name!r}, {', '.join(f'{f.name}:{f.size}' for f in self.fields)})"


@dataclass(frozen=True)
class Part:
    """A drawn part of a robot: its ``name``, its ``shape`` (``box``, ``cylinder``,
    ``sphere``), where it sits (``frame``: the body it moves with) and its size and height (m).
    ``size`` is the shape's extent (length, width, height; diameter for a sphere); a size of
    None along an axis is the robot's own parameter (``from_params``: parameter names)."""

    name: str
    shape: str
    frame: str
    size: tuple[float | None, float | None, float | None]
    z: float
    from_params: tuple[str, ...] = ()
    doc: str = ""


@dataclass(frozen=True)
class Drawing:
    """What a view needs to draw one robot of a kind (its :attr:`RobotKind.parts` sized by its
    parameters), m, in the base frame (origin the base's centre C, x ahead, y to the left):
    ``box`` the base box ``(rear, front, width)`` along and across the heading; ``wheels``
    ``(name, x, y, radius, spin)`` each, ``spin`` the index in ``q`` of its angle (-1: not a
    coordinate, drawn unturned); ``ref`` where the base's reference point (a scenario's slot,
    the recording's ``axle``) is along the heading from C; the arm's mount ``L_a`` ahead of C
    and its links ``L1``, ``L2``; ``qi`` the indices in ``q`` of ``x_c``, ``y_c``, ``phi``,
    ``theta_1``, ``theta_2`` (absolute link angles)."""

    box: tuple[float, float, float]
    wheels: tuple[tuple[str, float, float, float, int], ...]
    ref: float
    L_a: float
    L1: float
    L2: float
    qi: tuple[int, int, int, int, int]


class RobotKind:
    """A robot kind, declared as class attributes and built with its class methods.

    A kind is registered as a class (``@KINDS.register(name)``, which sets ``kind``). The
    arrays of a robot of this kind have ``n_q`` coordinates, ``n_z`` rates and ``n_u`` motor
    torques in the order of ``q_labels``, ``z_labels``, ``u_labels``; its controller's packed
    reference is laid out as ``reference_layout``."""

    kind: ClassVar[str]
    params_class: ClassVar[type]
    n_q: ClassVar[int]
    n_z: ClassVar[int]
    n_u: ClassVar[int]
    q_labels: ClassVar[tuple[str, ...]]
    q_units: ClassVar[tuple[str, ...]]
    z_labels: ClassVar[tuple[str, ...]]
    z_units: ClassVar[tuple[str, ...]]
    u_labels: ClassVar[tuple[str, ...]]
    reference_layout: ClassVar[Layout]
    sensed: ClassVar[Layout]
    parts: ClassVar[tuple[Part, ...]]
    wired: ClassVar[bool] = False  # whether a scenario can run this kind yet
    # the joints a ROS 2 JointState names: (label, its index in q, in zd, in tau)
    joints: ClassVar[tuple[tuple[str, int, int, int], ...]] = ()

    @classmethod
    def plant(cls, *args: Any, **options: Any) -> Any:
        """The simulated robot, from its parameters (an instance of ``params_class``) and its
        environment (walls, disturbances)."""
        raise NotImplementedError

    @classmethod
    def controller(cls, *args: Any, **options: Any) -> Any:
        """The robot's controller, from its internal model's parameters, gains and torque
        limits."""
        raise NotImplementedError

    @classmethod
    def initial_state(cls, *args: Any, **where: Any) -> Any:
        """The coordinates ``q`` (``n_q`` numbers) of a robot at rest, from its parameters and
        where it is placed (keywords of the kind's own)."""
        raise NotImplementedError

    @classmethod
    def rest_state(cls, params: Any, base: tuple[float, float, float], ee: tuple[float, float],
                   elbow: int = 1) -> Any:
        """``q`` at rest with the base's reference point (the point a base reference, a
        :class:`robot.trajectory.Unicycle`, steers: a scenario's slot) at the pose ``base``
        (m, m, rad) and the end-effector at ``ee`` (m): what a scenario's setup places a robot
        of any kind with."""
        raise NotImplementedError

    @classmethod
    def drawing(cls, params: Any = None) -> Drawing:
        """How to draw a robot of this kind with ``params`` (None: the defaults)."""
        raise NotImplementedError

    @classmethod
    def effective_mass(cls, params: Any, q: Any) -> float:
        """The lightest end-effector effective mass (kg) at ``q``: the smallest eigenvalue of
        ``W = (J M^-1 J^T)^-1`` (the assembly's stability check of the pins)."""
        raise NotImplementedError

    @classmethod
    def footprint_size(cls, params: Any) -> tuple[float, float] | None:
        """The base's outline for collision checks, ``(length, width)`` (m) along and across
        the heading, from the kind's ``params``; None: the footprint key's default (the
        WMM's)."""
        return None

    @classmethod
    def motor_index(cls, motor: str) -> int:
        """Where motor ``motor`` (``tau_<motor>`` in :attr:`u_labels`: ``R``, ``L``, ``1``,
        ``2`` of a WMM) is in the kind's torques; ValueError naming its motors if it has none
        of that name."""
        labels = list(cls.u_labels)
        try:
            return labels.index(f"tau_{motor}")
        except ValueError:
            names = ", ".join(x.removeprefix("tau_") for x in labels)
            raise ValueError(f"a robot of kind {cls.kind} has no motor {motor}; its motors: "
                             f"{names}") from None

    @classmethod
    def check(cls) -> None:
        """Raise ValueError if the declarations disagree with each other."""
        for what, labels, n in (("q_labels", cls.q_labels, cls.n_q),
                                ("q_units", cls.q_units, cls.n_q),
                                ("z_labels", cls.z_labels, cls.n_z),
                                ("z_units", cls.z_units, cls.n_z),
                                ("u_labels", cls.u_labels, cls.n_u)):
            if len(labels) != n:
                raise ValueError(f"robot kind {cls.__name__}: {what} has {len(labels)} "
                                 f"entries for {n}")


KINDS: Registry[type[RobotKind]] = Registry("robot kind")
