"""Errors of the workflow; each command line turns one into one line on
stderr and a :class:`rundir.exits.ExitStatus`."""


class SceneError(ValueError):
    """An invalid scene value: the message names the key, its value and the
    allowed range, e.g. ``materials.al.eta = 1.5: must be in [0, 1]``."""


class EnvironmentProblem(RuntimeError):
    """The machine lacks what a run needs (driver, mpirun), checked before
    anything is written."""


def bad(key, value, allowed):
    """Return a SceneError naming ``key``, its ``value`` and what is allowed."""
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return SceneError(f"{key} = {text}: {allowed}")
