# SPDX-License-Identifier: GPL-2.0-or-later
"""A case's sandbox (:class:`Ctx`) and the session it runs in."""
from pathlib import Path
import re

from .process import PY, REPO, run
from .scene_text import toml_text


class Session:
    """Where this session's cases and fixtures live: ``root`` (``$TMP`` in
    the table) holds ``cases/``, one directory per case; ``shared`` is what
    the processes running the session's cases share (``root`` itself, or
    one directory for the workers of a parallel pytest): the prepared run
    directories in ``shared/fixtures`` and the locks."""
    root = None
    shared = None
    fixtures = None


SESSION = Session()


class NotRun(Exception):
    """The case cannot run on this machine (e.g. no root for tmpfs)."""


class Ctx:
    """A case's sandbox: ``dir`` is its own temporary directory; run
    directories it names (``allow``) may be written, nothing else."""

    def __init__(self, root, slug):
        self.dir = Path(root) / slug
        self.dir.mkdir(parents=True)
        self.slug = slug
        self.allowed = [self.dir / "run"]
        self.made = set()
        self.copy = None
        self.subs = {}
        self._snapshot_made()

    # ---- files the case itself makes
    def _snapshot_made(self):
        for p in self.dir.rglob("*"):
            self.made.add(p)

    def scene(self, data, name="scene.toml"):
        p = self.dir / name
        p.write_text(toml_text(data) if isinstance(data, dict) else data)
        self.made.add(p)
        return p

    def raw(self, name, data: bytes):
        p = self.dir / name
        p.write_bytes(data)
        self.made.add(p)
        return p

    def mkdir(self, name):
        p = self.dir / name
        p.mkdir(parents=True, exist_ok=True)
        self._snapshot_made()
        return p

    def allow(self, *paths):
        self.allowed += [Path(p) for p in paths]

    def settle(self):
        """Everything now in the sandbox was made by the case itself (after a
        setup step)."""
        self._snapshot_made()

    @property
    def run_dir(self):
        return self.dir / "run"

    # ---- the tools
    def wf(self, *args, timeout=60.0, env=None, cwd=REPO):
        return run([PY, "-m", "workflow", *args], timeout=timeout, env=env, cwd=cwd)

    def an(self, *args, timeout=60.0, env=None, cwd=REPO):
        return run([PY, "-m", "analysis", *args], timeout=timeout, env=env, cwd=cwd)

    def touched(self):
        """Paths in the sandbox outside the allowed run directories that the
        case did not make itself."""
        bad = []
        for p in sorted(self.dir.rglob("*")):
            if p in self.made or p.name.startswith(".bg") or any(
                    p == a or a in p.parents for a in self.allowed):
                continue
            if any(p in a.parents for a in self.allowed):   # a parent of a run dir
                continue
            bad.append(p)
        return bad

    def show(self, text):
        """``text`` with the sandbox and repository paths shortened."""
        text = str(text)
        for k, v in self.subs.items():
            text = text.replace(k, v)
        text = text.replace(str(self.dir) + "/", "").replace(str(self.dir), "$CASE")
        if SESSION.fixtures is not None:     # outside root when pytest workers share them
            text = text.replace(str(SESSION.fixtures), "$TMP/fixtures")
        if SESSION.root is not None:
            text = text.replace(str(SESSION.root), "$TMP")
        text = text.replace(PY + " -m ", "python -m ").replace(PY, "python")
        text = text.replace(str(REPO) + "/", "").replace(str(REPO), ".")
        return re.sub(r"(.)\1{15,}", lambda m: m.group(1) * 4 + f"[x{len(m.group(0))}]", text)
