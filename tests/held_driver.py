"""``python tests/held_driver.py sweep …``: the CLI with the test metric of :mod:`held_metric` registered
(in the coordinator by this import, in worker processes by the metric's module name)."""

import sys

import held_metric  # noqa: F401 — registers held_tendon_N

from finger_opt.cli import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
