# SPDX-License-Identifier: GPL-2.0-or-later
"""Read-only and full disks: tmpfs mounts (root only), always unmounted."""
from contextlib import contextmanager
import os
from pathlib import Path
import shutil
import subprocess

from .context import NotRun
from .process import kill_all, processes_under

#: tmpfs mount points still mounted by this process.
MOUNTS = []


def can_mount():
    return os.geteuid() == 0 and shutil.which("mount") is not None


@contextmanager
def tmpfs(path, size):
    """A tmpfs of ``size`` bytes at ``path``, unmounted afterwards."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={int(size)},mode=0755", "tmpfs",
                        str(path)], capture_output=True, text=True)
    if r.returncode != 0:
        raise NotRun(f"mount failed: {r.stderr.strip()}")
    MOUNTS.append(path)
    try:
        yield path
    finally:
        umount(path)


def umount(path):
    kill_all(processes_under(path))
    for args in (["umount", str(path)], ["umount", "-l", str(path)]):
        if subprocess.run(args, capture_output=True).returncode == 0:
            break
    if path in MOUNTS:
        MOUNTS.remove(path)


def umount_under(path):
    """Unmount every tmpfs of ours at or below ``path`` (everything: None)."""
    for m in list(MOUNTS):
        if path is None or Path(path) in m.parents:
            umount(m)


def remount_ro(path):
    r = subprocess.run(["mount", "-o", "remount,ro", str(path)], capture_output=True, text=True)
    if r.returncode != 0:
        raise NotRun(f"remount ro failed: {r.stderr.strip()}")


def du(path):
    """Bytes a directory takes on a tmpfs (whole pages)."""
    total = 0
    for p in Path(path).rglob("*"):
        if p.is_file():
            total += (p.stat().st_size + 4095) // 4096 * 4096 + 4096
    return total
