"""What the coupled-hand solver returns, and the proof of every answer (step 4 of :mod:`.coupled`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model.design import design_vector
from .options import residual_tolerance, torque_scale
from .residual import statics_function


@dataclass
class HandContact:
    """One active contact of a coupled hand.

    Attributes
    ----------
    a, b : str or tuple
        ``"object"`` or ``(finger, phalanx)`` (1-based).  For a finger–object contact
        ``a`` is the object; for a finger–finger one ``a`` is the earlier finger.
    point : ndarray, shape (2,)
        Contact point on ``b``'s surface [m].
    normal : ndarray, shape (2,)
        Unit normal from ``b`` into ``a``.
    normal_force : float
        [N] (≥ 0); the force on ``a`` is ``normal_force · normal``, on ``b`` its opposite.
    """

    a: object
    b: tuple
    point: np.ndarray
    normal: np.ndarray
    normal_force: float

    @property
    def finger_finger(self) -> bool:
        return self.a != "object"


@dataclass
class HandEquilibrium:
    """A solved (or failed) equilibrium of a coupled hand against a fixed object.

    Attributes
    ----------
    converged, valid : bool
        ``valid`` false: the object overlaps the palm or an open finger, or the open fingers
        overlap (not solved).  ``converged``: every check of the proof passed.
    reason : str
        Empty when converged.
    q : list of ndarray, shape (n_f,)
        Joint angles per finger [rad] (NaN when not converged).
    tendon : float
        [N]
    contacts : list of HandContact
    finger_force : ndarray, shape (F, 2)
        Force of each finger on the object [N] (0 when not converged).
    hold : list of ndarray, shape (n_f,)
        Torque held by each joint's stop or lock in eq. 25's sense [N·m] (0 for free joints).
    residual, residual_tol : ndarray, shape (F,)
        Each finger's max |eq. 25 residual| [N·m] and the tolerance it was checked against.
    min_gap, min_finger_gap : float
        Smallest exact gap of any body pair, and of any two fingers' phalanges [m].
    min_reduced_eig : float
    first_contact : float
        Tension at the first contact of any pair [N] (the final tension where none).
    iterations : int
    """

    converged: bool
    valid: bool
    reason: str
    q: list
    tendon: float
    contacts: list = field(default_factory=list)
    finger_force: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    hold: list = field(default_factory=list)
    residual: np.ndarray = field(default_factory=lambda: np.zeros(0))
    residual_tol: np.ndarray = field(default_factory=lambda: np.zeros(0))
    min_gap: float = math.nan
    min_finger_gap: float = math.nan
    min_reduced_eig: float = math.nan
    first_contact: float = math.nan
    iterations: int = 0

    @property
    def force(self) -> np.ndarray:
        """The hand's resultant force on the object [N], shape (2,)."""
        return self.finger_force.sum(axis=0)


def _label(body):
    return "object" if body == "object" else (body[0] + 1, body[1] + 1)


def _frame(design, q, j: int, x, force):
    """``(u, v, phi, magnitude)`` of a force ``force`` (2,) the finger applies at palm point ``x``
    (2,) of its phalanx ``j`` (0-based), in the phalanx frame of eq. 9 (``a_x`` along the link,
    ``a_y`` palmar; a reflection for a ``cw`` finger)."""
    th = float(np.sum(q[: j + 1]))
    m = design.mirror
    ax = np.array([m * math.cos(th), math.sin(th)])
    ay = np.array([-m * math.sin(th), math.cos(th)])
    joints = design.base + np.r_[[0.0, 0.0]]
    for i in range(j):
        t = float(np.sum(q[: i + 1]))
        joints = joints + design.links[i] * np.array([m * math.cos(t), math.sin(t)])
    d = np.asarray(x, float) - joints
    return float(d @ ax), float(d @ ay), math.atan2(float(force @ ay), float(force @ ax)), float(np.hypot(*force))


def finger_residual(design, q, contacts, tendon: float, tau_brake, tau_limit) -> np.ndarray:
    """Eq. 25 residual of one finger (n,) [N·m] from :func:`~.residual.statics_function`, with any
    number of contacts per phalanx: ``contacts`` lists ``(phalanx, point, force)``, the force (2,)
    [N] the finger applies at that palm point (on the object, or on another finger).

    The residual is affine in the contact forces, so each contact adds its own term to the
    contact-free residual."""
    n = design.n
    fn = statics_function(n)
    d = design_vector(design)
    z = np.zeros(n)
    res = np.asarray(fn(q, d, z, z, z, np.zeros(2 * n), tendon, tau_brake, tau_limit)).ravel()
    spring = np.asarray(fn(q, d, z, z, z, np.zeros(2 * n), 0.0, z, z)).ravel()
    for j, x, force in contacts:
        u, v, phi, mag = _frame(design, q, j, x, force)
        uu, vv, pp, fc = z.copy(), z.copy(), z.copy(), np.zeros(2 * n)
        uu[j], vv[j], pp[j], fc[2 * j] = u, v, phi, mag
        res += np.asarray(fn(q, d, uu, vv, pp, fc, 0.0, z, z)).ravel() - spring
    return res


def reduced_min_eig(hess_L, rows) -> float:
    """Smallest eigenvalue of ``hess_L`` on the null space of the constraint ``rows`` (inf where
    that is trivial); near-dependent rows count as dependent (the space taken larger)."""
    if len(rows) == 0:
        return float(np.linalg.eigvalsh(hess_L)[0])
    _, s, Vt = np.linalg.svd(np.asarray(rows), full_matrices=True)
    rank = int(np.sum(s > 1e-7 * max(1.0, s[0])))
    Z = Vt[rank:].T
    if Z.shape[1] == 0:
        return math.inf
    return float(np.linalg.eigvalsh(Z.T @ hess_L @ Z)[0])


def prove_hand(sys, z, lam, active, held, tau, f_touch) -> HandEquilibrium:
    """Check a polished coupled equilibrium (see :mod:`.coupled`) and return it.

    ``sys`` the solver's system; ``z`` (Σn,) the posture; ``lam`` (m,) the pair forces,
    ``active`` (m,) the merged active pairs; ``held`` (Σn,) the joints at a stop or locked;
    ``tau`` (Σn,) their holding torques [N·m]; ``f_touch`` the first-contact tension [N]."""
    opt, f = sys.opt, sys.tendon
    kd = sys.kkt(z, lam, f)
    qs = sys.split(z)
    F = len(qs)
    per = [[] for _ in range(F)]
    contacts = []
    finger_force = np.zeros((F, 2))
    for bp in sys.bps:
        for i in range(len(bp.pairs)):
            c = bp.offset + i
            if not active[c]:
                continue
            nrm, lc = kd["normal"][:, c], float(lam[c])
            pa, pb = kd["point_a"][:, c], kd["point_b"][:, c]
            if bp.a == "object":
                finger_force[bp.b[0]] += lc * nrm
            else:
                per[bp.a[0]].append((bp.a[1], pa, -lc * nrm))
            per[bp.b[0]].append((bp.b[1], pb, lc * nrm))
            contacts.append(HandContact(_label(bp.a), _label(bp.b), pb.copy(), nrm.copy(), lc))
    hold = np.where(held, tau, 0.0)
    holds = sys.split(hold)
    fixed = sys.split(sys.fixed)
    residual, res_tol = np.zeros(F), np.zeros(F)
    for fi, (d, q) in enumerate(zip(sys.hand.fingers, qs)):
        tb = np.where(fixed[fi], holds[fi], 0.0)
        tl = np.where(fixed[fi], 0.0, holds[fi])
        r = finger_residual(d, q, per[fi], f, tb, tl)
        residual[fi] = float(np.max(np.abs(r)))
        scale = torque_scale(q[None], d.stiffness[None], d.preload[None], d.pulley_radii[None], f, holds[fi][None])
        res_tol[fi] = float(residual_tolerance(opt, scale)[0])
    g = sys.body_gaps(z)
    ff = np.array([bp.finger_finger for bp in sys.bps])
    min_gap = float(g.min())
    min_ff = float(g[ff].min()) if ff.any() else math.inf
    strong = active & (lam > opt.force_tol)
    rows = list(kd["dgap"][strong]) + [np.eye(z.size)[i] for i in np.flatnonzero(held)]
    eig = reduced_min_eig(kd["hess_L"], rows)
    at_hi = held & ~sys.fixed & (z >= sys.hi_eff - 1e-12)
    at_lo = held & ~sys.fixed & ~at_hi
    why = ""
    bad = np.flatnonzero(~(residual <= res_tol))
    if bad.size:
        k = int(bad[0])
        why = f"finger {k + 1}: eq. 25 residual {residual[k]:.2e} N·m above its tolerance {res_tol[k]:.2e} N·m"
    elif min_gap < -opt.penetration_tol:
        why = f"penetration {-min_gap:.2e} m above tolerance"
    elif active.any() and lam[active].min() < -opt.force_tol:
        why = "a negative contact force"
    elif ((z < sys.lo_eff - 1e-12) | (z > sys.hi_eff + 1e-12)).any():
        why = "joint outside its limits"
    elif (tau[at_hi] < -opt.force_tol).any() or (tau[at_lo] > opt.force_tol).any():
        why = "a stop torque of the wrong sign"
    elif eig < -opt.hessian_tol:
        why = "saddle point: not a stable equilibrium"
    ok = not why
    return HandEquilibrium(
        converged=ok,
        valid=True,
        reason=why,
        q=qs if ok else [np.full(q.size, np.nan) for q in qs],
        tendon=f,
        contacts=contacts if ok else [],
        finger_force=finger_force if ok else np.zeros((F, 2)),
        hold=holds,
        residual=residual,
        residual_tol=res_tol,
        min_gap=min_gap,
        min_finger_gap=min_ff,
        min_reduced_eig=eig,
        first_contact=f_touch,
        iterations=sys.iterations,
    )
