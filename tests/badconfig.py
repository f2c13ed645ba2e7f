"""The one check every bad-input test makes: a :class:`ConfigError` on one line, naming the key path."""

from __future__ import annotations

import pytest

from finger_opt.errors import ConfigError


def assert_config_error(parse, source, key: str, *keywords: str) -> ConfigError:
    """``parse(source)`` must raise one :class:`ConfigError` line at ``key`` that names every keyword.

    ``key`` is the key path the message starts with (``finger.links_mm[1]``); an item of it may
    follow (``friction.mu`` also matches ``friction.mu[1]: ...``).  A ``key`` ending in ``:`` is the
    message's exact start.  Returns the error.
    """
    with pytest.raises(ConfigError) as exc:
        parse(source)
    msg = str(exc.value)
    assert "\n" not in msg, msg
    starts = (key,) if key.endswith(":") else (key + ":", key + "[")
    assert msg.startswith(starts), msg
    for kw in keywords:
        assert kw in msg, f"{kw!r} not in {msg!r}"
    return exc.value
