"""The finger design in SI units, and its packing into a parameter vector.

Everything downstream of the problem file works with :class:`FingerDesign`
(metres, radians, newtons).  Symbolic builders take the design as one
parameter vector so that a Function built once for a finger with ``n``
phalanges serves every design of that structure (sweeps, batched maps).
The layout of that vector is defined here and nowhere else.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True)
class FingerDesign:
    """A planar serial finger with ``n`` phalanges, in SI units.

    Attributes
    ----------
    links : ndarray, shape (n,)
        Phalanx lengths, proximal to distal [m].
    pad_radius : float
        Capsule radius of every phalanx (pad offset from the link axis) [m].
    joint_limits : ndarray, shape (n, 2)
        Lower and upper limit of each joint angle [rad].
    pulley_radii : ndarray, shape (n,)
        Constant tendon moment arm at each joint [m].
    stiffness : ndarray, shape (n,)
        Torsion spring stiffness [N·m/rad].
    preload : ndarray, shape (n,)
        Spring rest angles ``q_p`` [rad] (eq. 28; often outside the limits).
    damping : ndarray, shape (n,)
        Viscous joint damping [N·m·s/rad]; unused by quasi-static analyses.
    brake_limit : ndarray, shape (n,) or None
        Largest torque each joint brake holds [N·m]; ``None`` = no brakes.
    base : ndarray, shape (2,)
        Proximal joint position in the palm frame [m].
    flexion : {'ccw', 'cw'}
        ``ccw``: first angle from the palm's +x axis, flexion counter-clockwise;
        ``cw``: the mirror image about the palm's y axis.
    profiles : tuple of (Shape or None), length n, or None
        Phalanx outlines (:func:`finger_opt.model.shape.phalanx_profile`) in each phalanx's frame:
        ``u`` along the link from its inboard joint (``a_x``), ``v`` along ``a_y`` (palmar).  None,
        or a None entry: today's capsule (the link grown by ``pad_radius``).  Not part of
        :func:`design_vector`.
    """

    links: np.ndarray
    pad_radius: float
    joint_limits: np.ndarray
    pulley_radii: np.ndarray
    stiffness: np.ndarray
    preload: np.ndarray
    damping: np.ndarray = field(default=None)  # type: ignore[assignment]
    brake_limit: np.ndarray | None = None
    base: np.ndarray = field(default_factory=lambda: np.zeros(2))
    flexion: str = "ccw"
    profiles: tuple | None = None

    def __post_init__(self):
        n = len(np.atleast_1d(self.links))
        conv = lambda a, shape: np.broadcast_to(np.asarray(a, float), shape).copy()  # noqa: E731
        object.__setattr__(self, "links", conv(self.links, (n,)))
        object.__setattr__(self, "joint_limits", conv(self.joint_limits, (n, 2)))
        object.__setattr__(self, "pulley_radii", conv(self.pulley_radii, (n,)))
        object.__setattr__(self, "stiffness", conv(self.stiffness, (n,)))
        object.__setattr__(self, "preload", conv(self.preload, (n,)))
        object.__setattr__(self, "damping", conv(0.0 if self.damping is None else self.damping, (n,)))
        if self.brake_limit is not None:
            object.__setattr__(self, "brake_limit", conv(self.brake_limit, (n,)))
        object.__setattr__(self, "base", conv(self.base, (2,)))
        object.__setattr__(self, "pad_radius", float(self.pad_radius))
        if self.flexion not in ("ccw", "cw"):
            raise ValueError(f"flexion must be 'ccw' or 'cw', not {self.flexion!r}")
        if self.profiles is not None:
            profiles = tuple(self.profiles)
            if len(profiles) != n:
                raise ValueError(f"profiles must have one entry per phalanx ({n}), got {len(profiles)}")
            object.__setattr__(self, "profiles", None if all(p is None for p in profiles) else profiles)
        for a in (self.links, self.joint_limits, self.pulley_radii, self.stiffness, self.preload):
            a.setflags(write=False)

    @property
    def n(self) -> int:
        """Number of phalanges (= joints)."""
        return len(self.links)

    @property
    def profiled(self) -> bool:
        """Some phalanx has an outline other than the capsule."""
        return self.profiles is not None

    @property
    def mirror(self) -> float:
        """+1 for a ``ccw`` finger, −1 for its ``cw`` mirror image."""
        return 1.0 if self.flexion == "ccw" else -1.0

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits, shape (n,) [rad]."""
        return self.joint_limits[:, 0]

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits, shape (n,) [rad]."""
        return self.joint_limits[:, 1]

    @property
    def open_posture(self) -> np.ndarray:
        """Posture at zero tendon tension: spring rest angles clipped to the limits [rad]."""
        return np.clip(self.preload, self.lower, self.upper)

    def with_(self, **changes) -> "FingerDesign":
        """A copy with some attributes replaced."""
        return replace(self, **changes)

    def mirrored(self) -> "FingerDesign":
        """The mirror image about the palm's y axis (base x negated, flexion flipped)."""
        return replace(self, base=self.base * np.array([-1.0, 1.0]), flexion="cw" if self.flexion == "ccw" else "ccw")


# ---- parameter-vector layout -------------------------------------------------------------
# [links (n), pulley_radii (n), stiffness (n), preload (n), lower (n), pad_radius, base_x, base_y, mirror]
_PER_JOINT = ("links", "pulley_radii", "stiffness", "preload", "lower")
_SCALARS = ("pad_radius", "base_x", "base_y", "mirror")


def design_size(n: int) -> int:
    """Length of the design parameter vector for ``n`` phalanges."""
    return len(_PER_JOINT) * n + len(_SCALARS)


def design_slices(n: int) -> dict[str, slice | int]:
    """Name → slice (per-joint blocks) or index (scalars) into the design vector."""
    out: dict[str, slice | int] = {}
    for k, name in enumerate(_PER_JOINT):
        out[name] = slice(k * n, (k + 1) * n)
    for k, name in enumerate(_SCALARS):
        out[name] = len(_PER_JOINT) * n + k
    return out


def design_vector(design: FingerDesign) -> np.ndarray:
    """Pack a design into the parameter vector used by the symbolic builders.

    Returns
    -------
    ndarray, shape (5 n + 4,)
        ``[links, pulley_radii, stiffness, preload, lower_limits, pad_radius,
        base_x, base_y, mirror]`` in SI units.
    """
    return np.concatenate(
        [
            design.links,
            design.pulley_radii,
            design.stiffness,
            design.preload,
            design.lower,
            [design.pad_radius, design.base[0], design.base[1], design.mirror],
        ]
    )
