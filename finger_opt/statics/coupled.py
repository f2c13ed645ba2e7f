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

from ..model.hand import Hand
from ..model.shape import Shape
from .coupled_polish import polish
from .coupled_proof import HandContact, HandEquilibrium, prove_hand
from .coupled_system import NEAR_LIMIT, HandSystem, NotConverged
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
# Samples of a checked segment evaluated by one kernel call.
SAMPLE_BLOCK = 64


def _check_bifurcation(sys: HandSystem, za, zb, f) -> None:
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


def _open(sys: HandSystem):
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


def _free_closing(sys: HandSystem):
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


def _descend(sys: HandSystem, z, f, tol, iterates: list | None = None):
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


def _segment_clear(sys: HandSystem, za, zb) -> tuple[bool, float]:
    """The straight-segment rule of the module's docstring: (clean, deepest sampled gap, up to the
    first failing sample).  The samples are evaluated in blocks of ``SAMPLE_BLOCK``, one kernel
    call each, and read in order: the answer is the sample-by-sample one."""
    dz = zb - za
    cut = SNAP_DEPTH * sys.radii
    spacing = cut / 8
    samples = int(np.ceil(np.max(sys.body_motion(dz) / spacing))) + 1
    s = np.linspace(0.0, 1.0, samples + 1)
    # The exact gap at the first sample; after it the candidate pairs' smallest gap, which
    # is the exact one while the cores stay apart: a sample that passes keeps the cores
    # more than (1 − SNAP_DEPTH)(r_A + r_B) + spacing / 2 apart, farther than the bodies
    # move before the next sample.  The end of a clean segment is such a sample (to
    # rounding, far inside that margin), so a segment starting there needs no exact gap.
    g0 = sys.pair_body_gaps(za) if za.tobytes() in sys.apart else sys.body_gaps(za)
    worst = float(g0.min())
    if np.any(g0 < -cut + spacing / 2):
        return False, worst
    for a in range(1, s.size, SAMPLE_BLOCK):
        G = sys.pair_body_gaps(za + s[a : a + SAMPLE_BLOCK, None] * dz)
        bad = np.flatnonzero(np.any(G < -cut + spacing / 2, axis=1))
        if bad.size:
            return False, min(worst, float(G[: bad[0] + 1].min()))
        worst = min(worst, float(G.min()))
    sys.apart.add(np.asarray(zb, float).tobytes())
    return True, worst


def _continuation(sys: HandSystem, z, f_touch):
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


def _stiffer(sys: HandSystem, z):
    """The descent at the final tension repeated from ``z`` with a tenfold stiffer penalty, its
    step checked."""
    sys.kappa *= 10.0
    zn, _ = _descend(sys, z, sys.tendon, sys.opt.grad_tol)
    if not _segment_clear(sys, z, zn)[0]:
        raise NotConverged("closing path broke with a stiffer penalty")
    return zn


def _polished(sys: HandSystem, z_pen):
    """Stage 3 with its retries: where the polish finds no consistent active set near the
    penalty solution, the penalty is stiffened tenfold (up to ``kappa_rounds`` times) and the
    descent repeated from there, its step checked.  A soft penalty can hold two fingertips
    pressed on each other, which a rigid contact lets slide apart (a saddle).
    Returns the penalty solution polished and the polish's answer."""
    opt = sys.opt
    for rounds in range(opt.kappa_rounds + 1):
        try:
            return (z_pen, *polish(sys, z_pen))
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
    sys = HandSystem(hand, obj, tendon, opt)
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
