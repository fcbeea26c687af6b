"""Register the project's LAMMPS styles in a Python ``lammps`` instance.

Debian's LAMMPS has no ``plugin`` command, so the styles live in a shared
library (``build/libfragment_styles.so``) whose C entry point
``fragment_register_styles(void *lmp)`` inserts them into the style maps of
a LAMMPS instance. For runs from the shell use the driver ``build/lmp``,
which does the same before it reads its input.

Examples
--------
>>> from lammps import lammps
>>> from workflow.lammps_styles import load_styles
>>> lmp = lammps(cmdargs=["-log", "none", "-screen", "none"])
>>> load_styles(lmp)
"""

import ctypes
import os
from pathlib import Path

__all__ = ["build_dir", "driver_path", "library_path", "load_styles"]

_ENV_BUILD = "FRAGMENT_BUILD_DIR"


def build_dir():
    """Directory of the built styles: ``$FRAGMENT_BUILD_DIR`` or ``<repo>/build``."""
    env = os.environ.get(_ENV_BUILD)
    if env:
        return Path(env).resolve()
    return Path(__file__).resolve().parent.parent / "build"


def driver_path():
    """Path of the ``lmp`` driver that knows the project's styles."""
    path = build_dir() / "lmp"
    if not path.is_file():
        raise FileNotFoundError(f"LAMMPS driver {path} not found: run `make build` first")
    return path


def library_path():
    """Path of the shared library with the styles' registration entry point."""
    path = build_dir() / "libfragment_styles.so"
    if not path.is_file():
        raise FileNotFoundError(f"style library {path} not found: run `make build` first")
    return path


_library = None


def _load_library():
    global _library
    if _library is None:
        # RTLD_GLOBAL: the styles and the lammps module must share one liblammps
        lib = ctypes.CDLL(str(library_path()), mode=ctypes.RTLD_GLOBAL)
        lib.fragment_register_styles.argtypes = [ctypes.c_void_p]
        lib.fragment_register_styles.restype = ctypes.c_int
        lib.fragment_styles_version.restype = ctypes.c_char_p
        _library = lib
    return _library


def load_styles(lmp):
    """Register ``harmonic/break`` and ``hardcore/inelastic`` in ``lmp``.

    Parameters
    ----------
    lmp : lammps.lammps
        An open instance of the Python ``lammps`` module.

    Returns
    -------
    str
        The version of the styles.
    """
    handle = getattr(lmp, "lmp", None)
    if handle is None:
        raise TypeError("load_styles needs a lammps.lammps instance (with a .lmp handle)")
    if not isinstance(handle, ctypes.c_void_p):
        handle = ctypes.c_void_p(handle)
    lib = _load_library()
    if lib.fragment_register_styles(handle) != 0:
        raise RuntimeError("fragment_register_styles failed: the LAMMPS handle is null")
    return lib.fragment_styles_version().decode()
