"""The ``finger-opt`` commands, one module each; :mod:`finger_opt.cli` holds their table."""
