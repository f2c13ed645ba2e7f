"""A test metric that holds its design until released (imported by the fault tests' subprocesses only).

``held_tendon_N`` returns the design's tendon force.  With ``FINGER_OPT_TEST_HOLD_DIR``
set it first leaves a marker ``held-<tendon>-<pid>`` there and waits until a file
``release`` appears, so a test knows which process evaluates which design *now*
and signals it there, instead of guessing with sleeps.
"""

import os
import time
from pathlib import Path

from finger_opt.objectives.registry import metric

HOLD_DIR = "FINGER_OPT_TEST_HOLD_DIR"


@metric(
    "held_tendon_N",
    quantity="tendon force",
    unit="N",
    direction="maximize",
    kinds=("finger", "hand"),
    doc="the tendon force (a test metric: with FINGER_OPT_TEST_HOLD_DIR set it waits for a release file)",
)
def held_tendon(design, arg):
    t = float(design.data["tendon_N"])
    d = os.environ.get(HOLD_DIR)
    if d:
        (Path(d) / f"held-{t:g}-{os.getpid()}").touch()
        while not (Path(d) / "release").exists():
            time.sleep(0.02)
    return t
