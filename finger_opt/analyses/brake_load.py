"""The load model of the brake analysis: holding torque affine in the grip load (IJRR 2014 §4.4).

The finger closes on the object and reaches its equilibrium; then the brakes
lock every joint.  From then on the posture is fixed and eq. 25, solved for
the holding torque, gives what each joint must resist when the contact loads
change:

    τ_hold = J_trᵀ f_t − K (q − q_p) − Σ_k J_kᵀ ᴬR_kᶜ f_k.

Load model (§4.4, generalised to every active contact k): the normal force
of the equilibrium ``f_n,k`` is scaled by γ and a tangential force
``λ_k γ f_n,k`` is added along the phalanx surface, positive towards the
fingertip (the contact-frame tangent of :mod:`finger_opt.model.phalanx`);
both are forces on the object.  On a shaped object or a profiled phalanx the contacts are
the equilibrium's merged active pairs (design §3.2), so a phalanx can carry several: a flat
pad on a box face carries two, each with its own ``f_n,k``, tangent and ``λ_k``.  Then

    τ_i = b_i − γ Σ_k (a_n,ik + λ_k a_t,ik),     (eqs. 30–32)

with ``b = J_trᵀ f_t − K (q − q_p)`` (the tendon tension is kept),
``a_n,ik = (J_kᵀ R_k)_{i,n} f_n,k`` and ``a_t,ik = (J_kᵀ R_k)_{i,t} f_n,k``.  At γ = 1,
λ = 0 the load is the equilibrium's own, so τ vanishes up to the stop torques.

Extra forces of a load case (``extra_forces``) stay per phalanx: the force on phalanx ``i`` is
applied at its *force-weighted contact centroid* ``Σ_k f_n,k x_k / Σ_k f_n,k`` over its contacts
(a material point of the phalanx, equal weights where every force is zero), whose joint torques
are ``Σ_k w_k J_kᵀ f`` because a material point's Jacobian is affine in its phalanx-frame
position.  With one contact on the phalanx (every circle with capsules) that is the contact itself.

Stops: a joint that sits at a stop when the brakes lock can take torque
against that stop without its brake (an upper stop holds τ ≥ 0, a lower
stop τ ≤ 0); the brake takes only the rest.  τ above is the joint's total
holding torque; ``brake_torque`` applies this split.

Worst case: for a given γ the holding torque is affine in λ, so over the
friction box λ_k ∈ [−μ, μ] its extremes lie at vertices — ``λ_k = ∓μ·sign(a_t,ik)``
— and so do those of the brake torque (the stop split is monotone in τ).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pandas is imported where a table is made (it costs 0.2 s at start-up)
    import pandas as pd
from ..model.design import FingerDesign, design_vector
from ..model.load import LoadCase
from ..statics.equilibrium import Equilibrium
from ..statics.residual import joint_load_function
from .brake_errors import LoadCaseError, LockPostureError, ObjectPlacementError


@dataclass
class BrakeCoefficients:
    """The affine map from grip load to joint holding torque at the locked posture.

    Attributes
    ----------
    q : ndarray, shape (n,)
        Locked joint angles [rad].
    tendon : float
        [N]
    phalanges : ndarray of int, shape (K,)
        Phalanx (1-based) of each active contact.
    normal_force : ndarray, shape (K,)
        Equilibrium normal forces f_n,k [N].
    constant : ndarray, shape (n,)
        b [N·m].
    normal, tangential : ndarray, shape (n, K)
        a_n and a_t [N·m].
    stop : ndarray of int, shape (n,)
        +1 / −1 where the joint sits at its upper / lower stop when locked, else 0.
    palm_to_contact : ndarray, shape (K, 2, 2)
        Rows: the contact's unit normal and tangent in the palm frame (for
        explicit extra forces).
    JR : ndarray, shape (n, 2K)
        J_kᵀ R_k columns (normal, tangential) per contact [m].
    """

    q: np.ndarray
    tendon: float
    phalanges: np.ndarray
    normal_force: np.ndarray
    constant: np.ndarray
    normal: np.ndarray
    tangential: np.ndarray
    stop: np.ndarray
    palm_to_contact: np.ndarray
    JR: np.ndarray

    @property
    def n(self) -> int:
        return self.q.size

    def centroid_weights(self, phalanx: int) -> tuple[np.ndarray, np.ndarray]:
        """``(contacts, weights)``: the contacts (indices into K) on ``phalanx`` (1-based) and their
        weights ``f_n,k / Σ f_n`` in its force-weighted contact centroid (equal where all are 0)."""
        hit = np.flatnonzero(self.phalanges == phalanx)
        if hit.size == 0:
            raise LoadCaseError(
                f"extra force on phalanx {phalanx}: that phalanx has no contact at the locked "
                f"posture (contacts on {', '.join(map(str, self.phalanges)) or 'none'})"
            )
        if hit.size == 1:
            return hit, np.ones(1)
        fn = self.normal_force[hit]
        total = fn.sum()
        return hit, (fn / total if total > 0 else np.full(hit.size, 1.0 / hit.size))

    def extra_torque(self, extra_forces: dict) -> np.ndarray:
        """Joint torques (n,) of extra forces on the object {phalanx: (fx, fy)} [N·m], each applied at
        its phalanx's force-weighted contact centroid (the module docstring)."""
        out = np.zeros(self.n)
        for ph, f in extra_forces.items():
            hit, weights = self.centroid_weights(ph)
            for k, w in zip(hit, weights):
                fc = self.palm_to_contact[k] @ np.asarray(f, float)  # (normal, tangential)
                tau = self.JR[:, 2 * k : 2 * k + 2] @ fc
                out += tau if hit.size == 1 else w * tau
        return out

    def holding_torque(self, gamma: float, lam, extra_forces: dict | None = None) -> np.ndarray:
        """Total holding torque τ (n,) of brakes and stops for one load [N·m]."""
        lam = np.broadcast_to(np.asarray(lam, float), self.phalanges.shape)
        tau = self.constant - gamma * (self.normal.sum(axis=1) + self.tangential @ lam)
        if extra_forces:
            tau = tau - self.extra_torque(extra_forces)
        return tau

    def brake_torque(self, tau) -> np.ndarray:
        """The part of holding torque(s) τ (…, n) the brakes carry, the stops taking theirs."""
        tau = np.asarray(tau, float)
        return np.where(self.stop > 0, np.minimum(tau, 0.0), np.where(self.stop < 0, np.maximum(tau, 0.0), tau))

    def worst_case(self, case: LoadCase):
        """Worst brake torque per joint over the friction box of one load case.

        Returns
        -------
        required : ndarray, shape (n,)
            max |brake torque| over λ ∈ [−μ, μ]^K [N·m].
        signed : ndarray, shape (n,)
            The brake torque at the worst vertex [N·m].
        lam : ndarray, shape (n, K)
            The worst vertex per joint.
        """
        c = self.holding_torque(case.gamma, 0.0, case.extra_forces)
        sgn = np.where(self.tangential >= 0, 1.0, -1.0)  # (n, K)
        spread = case.gamma * case.mu * np.abs(self.tangential).sum(axis=1)
        hi = self.brake_torque(c + spread)  # reached at λ = −μ sign(a_t)
        lo = self.brake_torque(c - spread)  # reached at λ = +μ sign(a_t)
        take_hi = np.abs(hi) >= np.abs(lo)
        lam = np.where(take_hi[:, None], -case.mu * sgn, case.mu * sgn) + 0.0  # no -0.0
        signed = np.where(take_hi, hi, lo)
        return np.abs(signed), signed, lam


def brake_coefficients(design: FingerDesign, eq: Equilibrium) -> BrakeCoefficients:
    """Eqs. 30–32 at a converged equilibrium, every joint then locked.

    Parameters
    ----------
    design : FingerDesign
    eq : Equilibrium
        Converged; its contacts and forces are the reference load (γ = 1).
    """
    if not eq.converged:
        error = LockPostureError if eq.valid else ObjectPlacementError
        raise error(f"the lock posture is not a converged equilibrium: {eq.reason}", eq.reason)
    n = design.n
    # contact k of phalanx j takes slot s·n + j, s its rank on the phalanx (one slot per phalanx
    # against a circle with capsules: today's single-contact Function)
    per = max([sum(c.phalanx == j + 1 for c in eq.contacts) for j in range(n)] + [1])
    u, v, phi = np.zeros(per * n), np.zeros(per * n), np.zeros(per * n)
    seen = [0] * n
    ks = []
    for c in eq.contacts:
        j = c.phalanx - 1
        s = seen[j] * n + j
        seen[j] += 1
        u[s], v[s], phi[s] = c.u, c.v, c.phi
        ks.append(s)
    fn_jl = joint_load_function(n) if per == 1 else joint_load_function(n, per)
    hold_free, JR = fn_jl(eq.q, design_vector(design), u, v, phi, eq.tendon)
    hold_free = np.asarray(hold_free).ravel()
    JR = np.asarray(JR)
    fn = np.array([c.normal_force for c in eq.contacts])
    a_n = JR[:, [2 * k for k in ks]] * fn[None, :] if ks else np.zeros((n, 0))
    a_t = JR[:, [2 * k + 1 for k in ks]] * fn[None, :] if ks else np.zeros((n, 0))
    cols = [j for k in ks for j in (2 * k, 2 * k + 1)]
    frames = []
    for c in eq.contacts:
        nrm = np.asarray(c.normal, float)
        # the contact-frame tangent is the normal turned −90° in the finger's own
        # sense; for a mirrored (cw) finger that is +90° in the palm frame.
        t = design.mirror * np.array([nrm[1], -nrm[0]])
        frames.append(np.stack([nrm, t]))
    stop = np.array([{"upper": 1, "lower": -1}.get(a, 0) for a in eq.at_limit], int)
    return BrakeCoefficients(
        q=eq.q.copy(),
        tendon=eq.tendon,
        phalanges=np.array([c.phalanx for c in eq.contacts], int),
        normal_force=fn,
        constant=hold_free,
        normal=a_n,
        tangential=a_t,
        stop=np.where(eq.locked, 0, stop),
        palm_to_contact=np.array(frames).reshape(-1, 2, 2),
        JR=JR[:, cols],
    )


def gamma_curve(coef: BrakeCoefficients, gammas, mu: float) -> pd.DataFrame:
    """Brake torque versus γ per joint: frictionless, and the band over λ ∈ [−μ, μ]."""
    rows = []
    for g in np.asarray(gammas, float):
        base = coef.brake_torque(coef.holding_torque(g, 0.0))
        req, _, _ = coef.worst_case(LoadCase(gamma=g, mu=mu))
        c = coef.holding_torque(g, 0.0)
        spread = g * mu * np.abs(coef.tangential).sum(axis=1)
        lo, hi = coef.brake_torque(c - spread), coef.brake_torque(c + spread)
        for i in range(coef.n):
            rows.append(
                {
                    "gamma": float(g),
                    "joint": i + 1,
                    "torque_Nm": float(base[i]),
                    "low_Nm": float(min(lo[i], hi[i])),
                    "high_Nm": float(max(lo[i], hi[i])),
                    "required_Nm": float(req[i]),
                }
            )
    import pandas as pd

    return pd.DataFrame(rows)


__all__ = ["BrakeCoefficients", "brake_coefficients", "gamma_curve"]
