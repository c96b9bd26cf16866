"""The memory a run may take: MemAvailable, or a cgroup limit's headroom where a container sets one."""

from pathlib import Path

from trainbridge_ros.model.available_memory import available_memory_bytes

GB = 1 << 30


def fake_machine(tmp_path: Path, cgroup_line: str, files: dict[str, str], available_kb: int = 24 * (1 << 20)):
    proc, root = tmp_path / "proc", tmp_path / "cgroup"
    (proc / "self").mkdir(parents=True)
    (proc / "meminfo").write_text(f"MemTotal: 25000000 kB\nMemFree: 1 kB\nMemAvailable: {available_kb} kB\n")
    (proc / "self" / "cgroup").write_text(cgroup_line + "\n")
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text + "\n")
    return proc, root


def test_no_limit_is_meminfo(tmp_path):
    proc, root = fake_machine(tmp_path, "0::/user.slice", {"user.slice/memory.max": "max",
                                                          "user.slice/memory.current": str(GB)})
    assert available_memory_bytes(proc, root) == 24 * GB


def test_cgroup_v2_limit_binds(tmp_path):
    proc, root = fake_machine(tmp_path, "0::/docker/abc", {"docker/abc/memory.max": str(2 * GB),
                                                          "docker/abc/memory.current": str(GB // 2)})
    assert available_memory_bytes(proc, root) == 2 * GB - GB // 2


def test_a_parents_limit_binds(tmp_path):
    """v1: the limit is set on the parent folder; the process's own folder has none."""
    proc, root = fake_machine(tmp_path, "4:memory:/kubepods/pod1/c1", {
        "memory/kubepods/pod1/c1/memory.limit_in_bytes": "9223372036854771712",
        "memory/kubepods/pod1/c1/memory.usage_in_bytes": str(GB),
        "memory/kubepods/pod1/memory.limit_in_bytes": str(3 * GB),
        "memory/kubepods/pod1/memory.usage_in_bytes": str(GB)})
    assert available_memory_bytes(proc, root) == 2 * GB


def test_container_namespace_root(tmp_path):
    """Inside a container the path of /proc/self/cgroup is absent; the mounted root is the container's own."""
    proc, root = fake_machine(tmp_path, "0::/", {"memory.max": str(GB), "memory.current": str(GB // 4)})
    assert available_memory_bytes(proc, root) == GB - GB // 4


def test_meminfo_smaller_than_the_limit(tmp_path):
    proc, root = fake_machine(tmp_path, "0::/a", {"a/memory.max": str(8 * GB), "a/memory.current": "0"},
                              available_kb=1 << 20)
    assert available_memory_bytes(proc, root) == GB


def test_nothing_readable_is_unknown(tmp_path):
    assert available_memory_bytes(tmp_path / "none", tmp_path / "none") is None
