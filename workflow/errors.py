"""Errors raised for invalid scene input, before anything runs."""


class SceneError(ValueError):
    """An invalid scene value: the message names the key, its value and the
    allowed range, e.g. ``materials.al.eta = 1.5: must be in [0, 1]``."""


def bad(key, value, allowed):
    """Return a SceneError naming ``key``, its ``value`` and what is allowed."""
    return SceneError(f"{key} = {value!r}: {allowed}")
