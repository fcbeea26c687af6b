"""The one gate for every string that reaches LAMMPS.

A scene file is untrusted: nothing in it may become a LAMMPS command, a
section of a data file or a path outside its run directory. Every string
written into ``system.data`` or ``settings.in``, or passed on the LAMMPS
command line, goes through one of the functions below:

* names (materials, bodies) are identifiers: :func:`identifier`;
* free text (the title) is printable single-line text (:func:`title`), and
  is only ever written as a LAMMPS comment by :func:`comment`, which escapes
  it as a JSON string: no newline, no ``&`` continuation at the end of the
  line, no ``$`` substitution that a reader could act on;
* paths given to LAMMPS (the run directory) hold only characters that
  LAMMPS's input parser passes through unchanged: :func:`lammps_path`.
"""
import json
import re

from .errors import SceneError, bad

__all__ = ["IDENTIFIER", "TITLE_MAX", "identifier", "title", "comment", "lammps_path"]

#: Names of materials and bodies: what a LAMMPS ID accepts, and short.
IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,31}")
TITLE_MAX = 200
# Characters LAMMPS's parser treats specially: $ (substitution), # (comment),
# & (continuation), quotes (grouping), whitespace (word split).
_PATH = re.compile(r"[A-Za-z0-9_./+,=@%:~-]+")


def identifier(key, value):
    """``value`` if it is an identifier (a letter, then up to 31 letters,
    digits or underscores), else a SceneError naming ``key``."""
    if not isinstance(value, str) or not IDENTIFIER.fullmatch(value):
        raise bad(key, value, "must be a name of 1-32 letters, digits or '_', "
                  "starting with a letter")
    return value


def title(key, value):
    """``value`` if it is printable single-line text of at most TITLE_MAX
    characters (any language; no control or line-separator characters)."""
    if not isinstance(value, str):
        raise bad(key, value, "must be a string")
    if len(value) > TITLE_MAX:
        raise bad(key, value, f"must be at most {TITLE_MAX} characters "
                  f"(has {len(value)})")
    if not value.isprintable():
        raise bad(key, value, "must be printable single-line text (no newline, "
                  "tab or control characters)")
    return value


def comment(text):
    """``text`` as the body of a LAMMPS comment that cannot end early: a
    JSON string (ASCII, escaped), so it always ends with a quote."""
    return json.dumps(str(text), ensure_ascii=True)


def lammps_path(label, path):
    """``str(path)`` if LAMMPS reads it back as the same path, else a
    SceneError naming ``label``."""
    text = str(path)
    if not _PATH.fullmatch(text):
        raise SceneError(f"{label} {text}: LAMMPS cannot use this path; use "
                         "only letters, digits and _ . / + , = @ % : ~ - "
                         "(no spaces, quotes, $, #, & or other characters)")
    return text
