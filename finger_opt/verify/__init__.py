"""``finger-opt verify``: a problem solved by finger-opt and settled in its exported MuJoCo model.

:mod:`.simulate` settles an exported model in MuJoCo and :mod:`.pull` pulls its object
out; :mod:`.branch` decides whether a posture is an equilibrium of finger-opt's own model;
:mod:`.compare` puts the two answers side by side; on shaped objects and profiled phalanges
finger-opt's answer is :mod:`.reference`'s IPOPT equilibrium.  Needs the ``sim`` extra (MuJoCo,
imported lazily); nothing in the package below this layer imports it.
"""

from .branch import PostureCheck, check_posture
from .compare import (
    field_sample,
    pullout_simulation,
    verify_design,
    verify_field,
    verify_finger,
    verify_problem,
    verify_pullout,
)
from .pull import PullResult, pull
from .reference import ReferenceEquilibrium, shape_equilibrium
from .simulate import SettleSettings, SimState, Simulation
from .verification import Row, Tolerances, Verification

__all__ = [
    "PostureCheck",
    "PullResult",
    "ReferenceEquilibrium",
    "Row",
    "SettleSettings",
    "SimState",
    "Simulation",
    "Tolerances",
    "Verification",
    "check_posture",
    "field_sample",
    "pull",
    "pullout_simulation",
    "shape_equilibrium",
    "verify_design",
    "verify_field",
    "verify_finger",
    "verify_problem",
    "verify_pullout",
]
