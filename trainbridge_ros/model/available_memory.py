"""How much memory this process can still take: the machine's MemAvailable, or less under a cgroup limit.

In a container (docker --memory, a Kubernetes limit) /proc/meminfo shows the host's memory, so a check on it
alone would let a run start that the kernel kills part-way through.
"""

from __future__ import annotations

from pathlib import Path

UNLIMITED = 1 << 60  # cgroup v1 writes about 2**63 for "no limit"


def meminfo_available(meminfo: Path) -> int | None:
    """MemAvailable of a /proc/meminfo (what can be allocated without swapping), in bytes."""
    try:
        for line in meminfo.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def read_int(path: Path) -> int | None:
    """An integer file of the cgroup tree; None if absent, unreadable or 'max' (no limit)."""
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def ancestors(base: Path, rel: str) -> list[Path]:
    """base/rel and each folder above it up to base: a parent's limit binds its children too."""
    parts = [p for p in rel.split("/") if p]
    return [base.joinpath(*parts[:n]) for n in range(len(parts), -1, -1)]


def cgroup_dirs(proc_cgroup: Path, root: Path) -> list[tuple[Path, str, str]]:
    """(folder, limit file, usage file) of this process's memory cgroups, v2 and v1, with their parents; inside
    a container the path in /proc/self/cgroup may not exist under /sys/fs/cgroup, whose root is then its own."""
    try:
        lines = proc_cgroup.read_text().splitlines()
    except OSError:
        return []
    found = []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        _, controllers, rel = parts
        if controllers == "":
            found += [(folder, "memory.max", "memory.current") for folder in ancestors(root, rel)]
        elif "memory" in controllers.split(","):
            found += [(folder, "memory.limit_in_bytes", "memory.usage_in_bytes")
                      for folder in ancestors(root / "memory", rel)]
    return found


def available_memory_bytes(proc: Path = Path("/proc"), cgroup_root: Path = Path("/sys/fs/cgroup")) -> int | None:
    """The least of MemAvailable and every memory cgroup limit's headroom (limit - usage); None if unknown."""
    candidates = [meminfo_available(proc / "meminfo")]
    for folder, limit_file, usage_file in cgroup_dirs(proc / "self" / "cgroup", cgroup_root):
        limit, usage = read_int(folder / limit_file), read_int(folder / usage_file)
        if limit is not None and usage is not None and limit < UNLIMITED:
            candidates.append(max(limit - usage, 0))
    known = [c for c in candidates if c is not None]
    return min(known) if known else None
