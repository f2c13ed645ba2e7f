"""The equilibrium of a whole hand as one system: fingers that touch each other (design §6).

Superposition (:mod:`finger_opt.analyses.field`) solves each finger alone against the
fixed object, so fingers pass through each other.  Here the fingers' joints are one set
of unknowns, every finger–object and finger–finger candidate pair
(:mod:`.coupled_model`) is a constraint, and one tendon tension drives every finger.  The
answer carries the same guarantees as :mod:`.equilibrium`'s, by the same path:

1. **Free closing, exact.**  Until the first contact each finger follows
   ``q_f(f) = clip(p + f r/k, lo, hi)``.  A point of phalanx ``j`` moves at most
   ``Σ_{i≤j} ℓ_i |r_i / k_i|`` per newton of tension (``ℓ_i`` the reach of joint ``i``
   past it), and a gap changes at most by the two bodies' motions, so from a tension
   where every body pair has gap ``g`` the next step ``Δf = min g / (rate_A + rate_B)``
   provably keeps every pair apart.  Stepping so until the nearest pair is within
   ``TOUCH_GAP`` finds the first contact of any pair, object or finger, and skips
   nothing.
2. **Continuation.**  From the first contact the tension rises to its final value in
   ``continuation_steps`` levels (closer together at the start), each the minimum of the
   penalised potential ``V + ½ κ Σ min(0, g_c)²`` found by projected Newton (Armijo line
   search, trust region ``trust_radius``) from the previous level: a descent method, so
   it stays in the basin the quasi-static hand is in.  Every step between levels is
   checked: along the joint-space segment, sampled so finely that no body moves more
   than ``SNAP_DEPTH (r_A + r_B) / 8`` between samples, every body pair's exact gap
   (:func:`finger_opt.model.shape.gap`) stays above ``−SNAP_DEPTH (r_A + r_B)``: no
   capsule passes through the object or through another finger's.  A failing step is
   halved up to ``path_refinements`` times.  Where the penalty sinks deeper than
   ``max_penalty_penetration`` of the shortest link, κ is raised tenfold and the
   last level repeated.
3. **Polish, exact.**  The pairs with (near-)zero gap, merged where two pairs are the
   same function (:func:`~.coupled_model.merge_key`: a joint shared by two phalanges, a
   fingertip cap on a fingertip cap), and the joints at a stop define an active set;
   Newton's method on the KKT equations gives the exact equilibrium.  Negative forces are
   released, penetrating pairs added, stops of the wrong torque sign freed, until the
   set is consistent.
4. **Proof.**  Forces ≥ −``force_tol``; no body pair penetrating beyond
   ``penetration_tol`` by the exact gap; joints inside their limits; stop torques of the
   right sign; the Lagrangian Hessian PSD on the tangent space of the strongly active
   constraints; and each finger's eq. 25 residual — the independent
   :func:`~.residual.statics_function`, with the finger–finger forces as action on one
   finger and reaction on the other — below its :func:`~.options.residual_tolerance`.
   Anything else is reported with its reason, never returned as an answer.

A mirror-image pair of fingers (the bundled opposed hands) closes symmetrically until the
object leans it.  Where their fingertips meet head-on first, away from the object, the
contact either holds (a saddle, which the proof rejects) or gives way to one finger sliding
over the other, and which one the quasi-static path does not determine: rounding would.
Such a step is reported as a bifurcation of the closing path, never followed.

It solves one hand problem at a time, in numpy around compiled-once CasADi Functions:
the field calls it only where superposition puts fingers through each other.
"""

from __future__ import annotations

import math

import numpy as np

from ..model.design import design_vector
from ..model.hand import Hand
from ..model.shape import Shape, gap
from .coupled_model import (
    body_pairs,
    hand_functions,
    layout,
    merge_key,
    phalanx_shapes,
    proper_outlines,
    stacked_designs,
    stacked_outlines,
)
from .coupled_proof import HandContact, HandEquilibrium, prove_hand
from .options import SolverOptions
from .path import SNAP_DEPTH

__all__ = ["HandContact", "HandEquilibrium", "NotConverged", "solve_hand"]

# First contact: the free closing stops once the nearest body pair is this close [m].
TOUCH_GAP = 1e-9
# Free-closing steps before the closing is reported as not converging.
MAX_FREE_STEPS = 100_000
# A mirror-symmetric hand's posture is symmetric within SYMMETRIC [rad]; a step that leaves it
# by more than BROKEN_SYMMETRY chose a branch (see _check_bifurcation).
SYMMETRIC = 1e-12
BROKEN_SYMMETRY = 1e-6
# Refined steps a continuation level may take before the path is reported broken.
MAX_LEVEL_STEPS = 64
# Armijo constant of the descent's line search, and its step lengths 1, 1/2, … (more than the
# single finger's: two fingertips close on each other twice as fast as one on the object).
ARMIJO = 1e-4
LINE_SEARCH_STEPS = 30
# Newton iterations of one KKT solve, and rounds of active-set corrections.
KKT_ITERATIONS = 40
# A joint within this of a limit [rad] is at it; the polish starts with the joints within
# NEAR_LIMIT of a stop held at it.
AT_LIMIT = 1e-12
NEAR_LIMIT = 1e-6


class NotConverged(Exception):
    """A stage of the solve failed; the message is the reason reported."""


class _Dependent(NotConverged):
    """The active contacts' gradients (with the held joints) are linearly dependent."""


class _System:
    """The numeric hand: unknowns, limits, Functions and the exact gaps (see :mod:`.coupled_model`)."""

    def __init__(self, hand: Hand, obj: Shape, tendon: float, opt: SolverOptions):
        self.hand, self.obj, self.tendon, self.opt = hand, obj, float(tendon), opt
        self.ns = tuple(d.n for d in hand.fingers)
        self.layouts = tuple(layout(d) for d in hand.fingers)
        self.fn = hand_functions(self.layouts, obj.count)
        self.bps = body_pairs(self.layouts, obj.count)
        self.m = self.bps[-1].offset + len(self.bps[-1].pairs)
        self.geo = (
            stacked_designs(hand.fingers),
            stacked_outlines(hand.fingers),
            obj.vertices.T,
            obj.radius,
            obj.pose,
        )
        cat = lambda get: np.concatenate([np.asarray(get(d), float) for d in hand.fingers])  # noqa: E731
        self.lo, self.hi = cat(lambda d: d.lower), cat(lambda d: d.upper)
        self.k, self.p, self.r = cat(lambda d: d.stiffness), cat(lambda d: d.preload), cat(lambda d: d.pulley_radii)
        lk = np.concatenate([np.asarray(v, float) for v in hand.locked])
        lk = np.where(np.isnan(lk) & (self.lo >= self.hi), self.lo, lk)
        self.fixed = ~np.isnan(lk)
        self.locked = lk
        self.lo_eff = np.where(self.fixed, lk, self.lo)
        self.hi_eff = np.where(self.fixed, lk, self.hi)
        self.offsets = np.r_[0, np.cumsum(self.ns)]
        # reach of each joint: how far a point outboard of it can be from it
        outlines = [proper_outlines(d) for d in hand.fingers]
        self.reach = np.concatenate([_reach(d, o) for d, o in zip(hand.fingers, outlines)])
        radius = lambda b: obj.radius if b == "object" else outlines[b[0]][b[1]][1]  # noqa: E731
        self.radii = np.array([radius(bp.a) + radius(bp.b) for bp in self.bps])
        self.counts = [
            (obj.count if bp.a == "object" else self.layouts[bp.a[0]][bp.a[1]], self.layouts[bp.b[0]][bp.b[1]])
            for bp in self.bps
        ]
        self.mirrored = _mirror_images(hand)
        self.kappa = opt.kappa
        self.iterations = 0

    def design(self, f: int):
        return self.hand.fingers[f]

    def split(self, z) -> list:
        return [np.asarray(z[a:b], float) for a, b in zip(self.offsets[:-1], self.offsets[1:])]

    def free_posture(self, f: float) -> np.ndarray:
        q = np.clip(self.p + f * self.r / self.k, self.lo_eff, self.hi_eff)
        return np.where(self.fixed, self.locked, q)

    def value(self, z, f):
        V, g = self.fn["hand_value"](z, *self.geo, f)
        return float(np.asarray(V).item()), np.asarray(g).ravel()

    def kkt(self, z, lam, f) -> dict:
        out = self.fn["hand_kkt"](z, lam, *self.geo, f)
        names = ("V", "grad_V", "gap", "dgap", "hess_L", "t", "normal", "point_a", "point_b")
        d = {k: np.asarray(v) for k, v in zip(names, out)}
        for k in ("grad_V", "gap", "t"):
            d[k] = d[k].ravel()
        d["V"] = float(d["V"].item())
        return d

    def shapes(self, z):
        return [phalanx_shapes(d, q) for d, q in zip(self.hand.fingers, self.split(z))]

    def body_gaps(self, z) -> np.ndarray:
        """The exact gap of every body pair (:func:`~finger_opt.model.shape.gap`) [m]."""
        sh = self.shapes(z)
        get = lambda b: self.obj if b == "object" else sh[b[0]][b[1]]  # noqa: E731
        return np.array([gap(get(bp.a), get(bp.b)) for bp in self.bps])

    def pair_body_gaps(self, z) -> np.ndarray:
        """The smallest candidate-pair gap of every body pair [m]: the exact gap where the two
        bodies' cores are apart (see :mod:`finger_opt.model.shape`)."""
        g = self.value(z, self.tendon)[1]
        return np.minimum.reduceat(g, [bp.offset for bp in self.bps])

    def body_motion(self, dz) -> np.ndarray:
        """Bound on each body pair's relative motion for a joint change ``dz`` [m]."""
        per = []
        for f, dq in enumerate(self.split(np.abs(dz))):
            a = self.offsets[f]
            per.append(np.cumsum(self.reach[a : a + len(dq)] * dq))
        move = lambda b: 0.0 if b == "object" else per[b[0]][b[1]]  # noqa: E731
        return np.array([move(bp.a) + move(bp.b) for bp in self.bps])

    def penalty(self, z, f):
        V, g = self.value(z, f)
        pen = np.minimum(g, 0.0)
        return V + 0.5 * self.kappa * float(pen @ pen), g


def _mirror_images(hand: Hand) -> bool:
    """Two fingers, each the other's mirror image in the palm's y axis, with the same locks."""
    if len(hand) != 2:
        return False
    a, b = hand.fingers
    la, lb = (np.asarray(v, float) for v in hand.locked)
    same = np.array_equal(design_vector(a), design_vector(b.mirrored())) and a.profiles == b.profiles
    return bool(
        same and np.array_equal(np.isnan(la), np.isnan(lb)) and np.array_equal(la[~np.isnan(la)], lb[~np.isnan(lb)])
    )


def _check_bifurcation(sys: _System, za, zb, f) -> None:
    """A mirror-symmetric hand whose fingers touch each other, but not the object, stays symmetric
    on the quasi-static path (only the object can make it lean): the head-on contact either
    holds (a saddle the proof rejects) or gives way to one finger sliding over the other, and
    which one is not determined (rounding picks it).  Such a step is reported, never followed."""
    if not sys.mirrored:
        return
    qa, qb = sys.split(za), sys.split(zb)
    if np.max(np.abs(qa[0] - qa[1])) > SYMMETRIC or np.max(np.abs(qb[0] - qb[1])) <= BROKEN_SYMMETRY:
        return
    ga, gb = sys.value(za, f)[1], sys.value(zb, f)[1]
    on_object = any(ga[bp.slice].min() <= 0 for bp in sys.bps if bp.a == "object")
    ff = [bp for bp in sys.bps if bp.finger_finger]
    pressed = any(ga[bp.slice].min() <= sys.opt.active_gap or gb[bp.slice].min() < 0 for bp in ff)
    if pressed and not on_object:
        raise NotConverged(
            f"at {f:.6g} N the mirror-image fingertips meet head-on: which finger slides over the other "
            "is not determined (a bifurcation of the closing path)"
        )


def _reach(design, outlines) -> np.ndarray:
    """How far a point outboard of each joint can be from it (n,) [m]: for joint ``i`` the largest,
    over the phalanges ``j ≥ i``, of the links between plus phalanx ``j``'s farthest vertex and its
    radius (``Σ_{k≥i} ℓ_k + ρ`` for capsules)."""
    far = np.array([np.hypot(*v.T).max() + r for v, r in outlines])
    n = design.n
    return np.array([max(design.links[i:j].sum() + far[j] for j in range(i, n)) for i in range(n)])


def _open(sys: _System):
    """The open posture, or why the problem is not solved (the object in the palm or an open
    finger, fingers overlapping when open)."""
    obj = sys.obj
    z0 = sys.free_posture(0.0)
    if float(obj.world_vertices()[:, 1].min()) - obj.radius < 0:
        return z0, "object overlaps the palm"
    g = sys.body_gaps(z0)
    for bp, gi in zip(sys.bps, g):
        if gi < 0:
            return z0, "object overlaps the open finger" if bp.a == "object" else "the open fingers overlap"
    return z0, ""


def _free_closing(sys: _System):
    """Stage 1: the first-contact tension and posture (the final ones where no pair touches)."""
    free = ~sys.fixed
    with np.errstate(divide="ignore", invalid="ignore"):
        f_hi = np.where(free, (sys.hi_eff - sys.p) * sys.k / sys.r, -np.inf)
    f_end = min(sys.tendon, max(float(np.max(f_hi, initial=0.0)), 0.0))
    rate = sys.body_motion(np.where(free, np.abs(sys.r / sys.k), 0.0))
    f = 0.0
    for _ in range(MAX_FREE_STEPS):
        z = sys.free_posture(f)
        # exact at the open posture (_open); every later posture is a certified step from one
        # with all gaps ≥ 0, so the cores stay apart and the pairs' smallest gap is exact
        g = sys.pair_body_gaps(z)
        if g.min() <= TOUCH_GAP:
            return f, z
        if f >= f_end:
            return sys.tendon, sys.free_posture(sys.tendon)
        with np.errstate(divide="ignore"):
            step = np.min(np.where(rate > 0, g / rate, np.inf))
        f = min(f + step, f_end)
    raise NotConverged("the free closing did not reach a contact")


def _descend(sys: _System, z, f, tol, iterates: list | None = None):
    """Projected Newton on the penalised potential at tension ``f`` from ``z``: (z, ok).  With
    ``iterates``, every accepted iterate is appended to it (each at most ``trust_radius`` from
    the one before)."""
    opt = sys.opt
    kd = None
    for _ in range(opt.max_newton):
        phi, g = sys.penalty(z, f)
        lam = sys.kappa * np.maximum(-g, 0.0)
        kd = sys.kkt(z, lam, f)
        neg = g < 0
        grad = kd["grad_V"] + sys.kappa * (kd["dgap"][neg].T @ g[neg])
        # the model closes the pairs near contact too: a step from just outside a contact
        # would otherwise be sized by the springs alone and rejected by the line search
        Gn = kd["dgap"][g < opt.active_gap]
        H = kd["hess_L"] + sys.kappa * (Gn.T @ Gn)
        # ε-active bounds (projected Newton): a joint near its stop and pushed onto it is held, so
        # that the clipped Newton step stays a descent direction
        held = sys.fixed | ((z <= sys.lo_eff + NEAR_LIMIT) & (grad > 0)) | ((z >= sys.hi_eff - NEAR_LIMIT) & (grad < 0))
        fr = ~held
        if not fr.any() or np.max(np.abs(grad[fr])) <= tol:
            return z, True
        sys.iterations += 1
        accepted = False
        for model in ("exact", "springs", "gradient"):
            Hf = H[np.ix_(fr, fr)]
            if model == "springs":
                Hf = np.diag(np.maximum(sys.k[fr], 1e-12)) + sys.kappa * (Gn[:, fr].T @ Gn[:, fr])
            elif model == "gradient":  # scaled steepest descent: a descent direction always
                Hf = np.diag(np.maximum(np.abs(np.diag(H)[fr]), 1e-12))
            try:
                Lc = np.linalg.cholesky(Hf)
            except np.linalg.LinAlgError:
                continue
            dz = np.zeros_like(z)
            dz[fr] = -np.linalg.solve(Lc.T, np.linalg.solve(Lc, grad[fr]))
            big = np.max(np.abs(dz))
            if big > opt.trust_radius:
                dz *= opt.trust_radius / big
            for s in range(LINE_SEARCH_STEPS):
                zt = np.clip(z + 0.5**s * dz, sys.lo_eff, sys.hi_eff)
                phi_t, _ = sys.penalty(zt, f)
                if phi_t <= phi + ARMIJO * float(grad @ (zt - z)):
                    z, accepted = zt, True
                    if iterates is not None:
                        iterates.append(z)
                    break
            if accepted:
                break
        if not accepted:
            return z, False
    return z, False


def _segment_clear(sys: _System, za, zb) -> tuple[bool, float]:
    """The straight-segment rule of the module's docstring: (clean, deepest sampled gap)."""
    dz = zb - za
    cut = SNAP_DEPTH * sys.radii
    spacing = cut / 8
    samples = int(np.ceil(np.max(sys.body_motion(dz) / spacing))) + 1
    worst = np.inf
    for i, s in enumerate(np.linspace(0.0, 1.0, samples + 1)):
        # The exact gap at the first sample; after it the candidate pairs' smallest gap, which
        # is the exact one while the cores stay apart: a sample that passes keeps the cores
        # more than (1 − SNAP_DEPTH)(r_A + r_B) + spacing / 2 apart, farther than the bodies
        # move before the next sample.
        g = sys.body_gaps(za + s * dz) if i == 0 else sys.pair_body_gaps(za + s * dz)
        worst = min(worst, float(g.min()))
        if np.any(g < -cut + spacing / 2):
            return False, worst
    return True, worst


def _continuation(sys: _System, z, f_touch):
    """Stage 2: the checked continuation from the first contact to the final tension."""
    opt = sys.opt
    S = opt.continuation_steps
    levels = f_touch + (sys.tendon - f_touch) * (np.arange(1, S + 1) / S) ** 2
    f_acc = f_touch
    for target in levels:
        f_try, halvings = target, 0
        for _ in range(MAX_LEVEL_STEPS):
            last = f_try == sys.tendon
            tol = opt.grad_tol if last else opt.level_grad_tol
            zn, _ = _descend(sys, z, f_try, tol)
            clean = _segment_clear(sys, z, zn)[0]
            if not clean:  # a snap: the path the descent itself takes (it is deterministic)
                path = [z]
                _descend(sys, z, f_try, tol, path)
                clean = all(_segment_clear(sys, a, b)[0] for a, b in zip(path[:-1], path[1:]))
            if clean:
                _check_bifurcation(sys, z, zn, f_try)
                z, f_acc = zn, f_try
                if f_try == target:
                    break
                f_try, halvings = target, 0
                continue
            if halvings >= opt.path_refinements:
                raise NotConverged(f"closing path broke at {f_try:.6g} N: a phalanx would pass through another body")
            f_try, halvings = 0.5 * (f_acc + f_try), halvings + 1
        else:
            raise NotConverged(f"closing path broke: {MAX_LEVEL_STEPS} refined steps did not reach {target:.6g} N")
    shortest = min(float(d.links.min()) for d in sys.hand.fingers)
    for _ in range(opt.kappa_rounds):
        _, g = sys.value(z, sys.tendon)
        if -g.min() <= opt.max_penalty_penetration * shortest:
            break
        z = _stiffer(sys, z)
    return z


def _stiffer(sys: _System, z):
    """The descent at the final tension repeated from ``z`` with a tenfold stiffer penalty, its
    step checked."""
    sys.kappa *= 10.0
    zn, _ = _descend(sys, z, sys.tendon, sys.opt.grad_tol)
    if not _segment_clear(sys, z, zn)[0]:
        raise NotConverged("closing path broke with a stiffer penalty")
    return zn


def _merged(active, keys) -> np.ndarray:
    """Active pairs with one kept per merge key (the lowest index)."""
    out, seen = active.copy(), set()
    for c in np.flatnonzero(active):
        if keys[c] in seen:
            out[c] = False
        seen.add(keys[c])
    return out


def _keys(sys: _System, t) -> list:
    return [
        merge_key(bp, pr, float(t[bp.offset + i]), cnt)
        for bp, cnt in zip(sys.bps, sys.counts)
        for i, pr in enumerate(bp.pairs)
    ]


def _kkt_solve(sys: _System, z, lam, active, held):
    """Newton on the KKT equations with ``active`` pairs as equalities and ``held`` joints fixed."""
    f = sys.tendon
    fr = ~held
    A = np.flatnonzero(active)
    for _ in range(KKT_ITERATIONS):
        kd = sys.kkt(z, np.where(active, lam, 0.0), f)
        G = kd["dgap"][A]
        r = kd["grad_V"] - G.T @ lam[A]
        scale = max(1.0, float(np.max(np.abs(sys.r * f))))
        res_r, res_g = np.max(np.abs(r[fr]), initial=0.0), np.max(np.abs(kd["gap"][A]), initial=0.0)
        sys.iterations += 1
        if res_r <= 1e-14 * scale and res_g <= 1e-15:
            return z, lam, kd
        nf = int(fr.sum())
        K = np.zeros((nf + A.size, nf + A.size))
        K[:nf, :nf] = kd["hess_L"][np.ix_(fr, fr)]
        K[:nf, nf:] = -G[:, fr].T
        K[nf:, :nf] = G[:, fr]
        rhs = -np.r_[r[fr], kd["gap"][A]]
        if np.linalg.matrix_rank(K) < K.shape[0]:
            raise _Dependent("singular KKT matrix: the active contacts are dependent")
        step = np.linalg.solve(K, rhs)
        z = z.copy()
        z[fr] += step[:nf]
        lam = lam.copy()
        lam[A] += step[nf:]
    # the last iterate: accept where the residual is at rounding level
    kd = sys.kkt(z, np.where(active, lam, 0.0), f)
    r = kd["grad_V"] - kd["dgap"][A].T @ lam[A]
    if (
        np.max(np.abs(r[fr]), initial=0.0) <= 1e-11 * max(1.0, sys.tendon)
        and np.max(np.abs(kd["gap"][A]), initial=0.0) <= 1e-13
    ):
        return z, lam, kd
    raise NotConverged("the exact KKT solve did not converge")


def _polish(sys: _System, z_pen):
    """Stage 3: the exact equilibrium and its active set from the penalty solution."""
    opt = sys.opt
    f = sys.tendon
    _, g = sys.value(z_pen, f)
    depth = max(0.0, -float(g.min()))
    thr = min(opt.active_gap, max(3.0 * depth, opt.penetration_tol))
    kd = sys.kkt(z_pen, sys.kappa * np.maximum(-g, 0.0), f)
    active = _merged(g < thr, _keys(sys, kd["t"]))
    lam = sys.kappa * np.maximum(-g, 0.0)
    # a joint the descent left within NEAR_LIMIT of a stop is held there (the polish frees it
    # again if the stop's torque has the wrong sign)
    held = sys.fixed | (z_pen <= sys.lo_eff + NEAR_LIMIT) | (z_pen >= sys.hi_eff - NEAR_LIMIT)
    shortest = min(float(d.links.min()) for d in sys.hand.fingers)
    radius = max(opt.polish_radius, 5.0 * depth / shortest)
    z = z_pen.copy()
    for _ in range(4 * opt.max_polish):
        near_hi = z - sys.lo_eff > sys.hi_eff - z
        z = np.where(held, np.where(near_hi, sys.hi_eff, sys.lo_eff), z)
        try:
            z, lam, kd = _kkt_solve(sys, z, lam, active, held)
        except _Dependent:
            # more contacts than the joints can tell apart (a fingertip in the crook of another
            # finger): the one pressed least is not part of the answer; if it was, it
            # penetrates and comes back below
            A = np.flatnonzero(active)
            if A.size == 0:
                raise
            c = A[np.argmin(lam[A])]
            active[c], lam[c] = False, 0.0
            continue
        if np.max(np.abs(z - z_pen)) > radius:
            raise NotConverged("the exact solve left the penalty solution's basin")
        A = np.flatnonzero(active)
        tau = -(kd["grad_V"] - kd["dgap"][A].T @ lam[A])
        keys = _keys(sys, kd["t"])
        # keep one pair per key (a pair may have slid onto another's end)
        merged = _merged(active, keys)
        if (merged != active).any():
            lam = np.where(merged, lam + 0.0, 0.0)
            active = merged
            continue
        if A.size and lam[A].min() < -opt.force_tol:
            c = A[np.argmin(lam[A])]
            active[c], lam[c] = False, 0.0
            continue
        akeys = {keys[c] for c in A}
        pen = np.flatnonzero(~active & (kd["gap"] < -opt.penetration_tol))
        pen = [c for c in pen if keys[c] not in akeys]
        if pen:
            c = min(pen, key=lambda c: kd["gap"][c])
            active[c], lam[c] = True, 0.0
            continue
        out = ~held & ((z < sys.lo_eff) | (z > sys.hi_eff))
        if out.any():
            held |= out
            continue
        at_hi = held & ~sys.fixed & (z >= sys.hi_eff - AT_LIMIT)
        at_lo = held & ~sys.fixed & ~at_hi
        wrong = np.where(at_hi, -tau, 0.0) + np.where(at_lo, tau, 0.0)
        if wrong.max(initial=0.0) > opt.force_tol:
            held[int(np.argmax(wrong))] = False
            continue
        return z, np.where(active, lam, 0.0), active, held, tau
    raise NotConverged("no consistent active set")


def _polished(sys: _System, z_pen):
    """Stage 3 with its retries: where the polish finds no consistent active set near the
    penalty solution, the penalty is stiffened tenfold (up to ``kappa_rounds`` times) and the
    descent repeated from there, its step checked.  A soft penalty can hold two fingertips
    pressed on each other, which a rigid contact lets slide apart (a saddle).
    Returns the penalty solution polished and the polish's answer."""
    opt = sys.opt
    for rounds in range(opt.kappa_rounds + 1):
        try:
            return (z_pen, *_polish(sys, z_pen))
        except NotConverged:
            if rounds == opt.kappa_rounds:
                raise
        z_pen = _stiffer(sys, z_pen)
    raise AssertionError("unreachable")


def solve_hand(hand: Hand, obj: Shape, tendon: float, options: SolverOptions | None = None) -> HandEquilibrium:
    """The equilibrium of ``hand`` closing on the fixed ``obj`` at tension ``tendon``, every finger
    and every contact between fingers at once.

    Parameters
    ----------
    hand : Hand
        Phalanges as capsules or as their profiles (``FingerDesign.profiles``).
    obj : Shape
        The placed object (a circle, a box, a rounded polygon) [m].
    tendon : float
        Tendon tension of every finger [N].
    options : SolverOptions, optional

    Returns
    -------
    HandEquilibrium
        ``converged`` only where every check of the module's proof passed; otherwise
        ``reason`` says which stage failed.
    """
    opt = options or SolverOptions()
    sys = _System(hand, obj, tendon, opt)
    nan_q = [np.full(n, np.nan) for n in sys.ns]
    z0, why = _open(sys)
    if why:
        return HandEquilibrium(False, False, why, nan_q, sys.tendon)
    f_touch = math.nan
    try:
        f_touch, z = _free_closing(sys)
        if f_touch < sys.tendon:
            z = _continuation(sys, z, f_touch)
        z_pen, z, lam, active, held, tau = _polished(sys, z)
        if not _segment_clear(sys, z_pen, z)[0]:
            raise NotConverged("closing path broke in the exact solve")
    except NotConverged as exc:
        return HandEquilibrium(
            False, True, str(exc), nan_q, sys.tendon, first_contact=f_touch, iterations=sys.iterations
        )
    return prove_hand(sys, z, lam, active, held, tau, f_touch)
