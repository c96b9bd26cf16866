"""Outputs are written whole or not at all, and a failed write names the file and leaves no temporary behind."""

import errno
import os
import stat

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from trainbridge_ros.atomic_files import replace_atomically, save_figure_atomic, write_atomic  # noqa: E402


def test_text_replaces_the_old_content_with_the_umasks_permissions(tmp_path):
    p = tmp_path / "summary.json"
    p.write_text("old")
    write_atomic(p, "new ✓")
    assert p.read_text(encoding="utf-8") == "new ✓" and os.listdir(tmp_path) == ["summary.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask


def test_a_failing_write_keeps_the_old_file_names_it_and_leaves_no_temporary(tmp_path):
    p = tmp_path / "sweep.csv"
    p.write_text("complete old table")

    def full_disk(fh):
        fh.write(b"half a ")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with pytest.raises(OSError) as exc:
        replace_atomically(p, full_disk)
    assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(p) and "sweep.csv" in str(exc.value)
    assert p.read_text() == "complete old table" and os.listdir(tmp_path) == ["sweep.csv"]


def test_an_interrupted_write_leaves_no_temporary(tmp_path):
    def interrupted(fh):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        replace_atomically(tmp_path / "a.md", interrupted)
    assert os.listdir(tmp_path) == []


def test_figure_format_from_the_suffix(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    save_figure_atomic(fig, tmp_path / "f.png", dpi=50)
    save_figure_atomic(fig, tmp_path / "f.svg")
    plt.close(fig)
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (tmp_path / "f.svg").read_bytes()[:400]
    assert sorted(os.listdir(tmp_path)) == ["f.png", "f.svg"]
