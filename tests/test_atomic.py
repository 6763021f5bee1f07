"""The one atomic-write helper that every file jaxflight writes goes through."""

import os
import stat

import pytest

from jaxflight import _atomic


def test_write_replaces_whole_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "out.json"
    path.write_text("old")
    _atomic.write_text(path, "new ünïcode")
    assert path.read_text(encoding="utf-8") == "new ünïcode"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask  # not the temporary file's private 0600


def test_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "out.npz"
    path.write_bytes(b"old")
    with pytest.raises(TypeError):
        _atomic.write_bytes(path, "not bytes")  # fails inside the write, after the temporary exists
    assert path.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.npz"]


def test_figure_is_written_whole_in_its_suffix_format(tmp_path):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 2))
    fig.add_subplot().plot([0, 1], [1, 0])
    _atomic.write_figure(tmp_path / "plot.png", fig, dpi=50)
    assert (tmp_path / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    _atomic.write_figure(tmp_path / "plot.svg", fig, dpi=50)
    assert b"<svg" in (tmp_path / "plot.svg").read_bytes()[:1000]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plot.png", "plot.svg"]
