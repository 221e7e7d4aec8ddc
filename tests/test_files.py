"""runner.core.files.atomic_write: the target is either the old or the complete new file."""
import os

import pytest

from legcosim.runner.core.files import atomic_write


def _write(text):
    def w(p):
        with open(p, "w") as f:
            f.write(text)
    return w


def test_replaces_whole_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "a.txt"
    atomic_write(target, _write("old"))
    atomic_write(str(target), _write("new"))
    assert target.read_text() == "new"
    assert os.listdir(tmp_path) == ["a.txt"]


@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_a_failing_writer_keeps_the_old_file(tmp_path, exc):
    target = tmp_path / "a.txt"
    target.write_text("old")

    def half(p):
        with open(p, "w") as f:
            f.write("ne")
        raise exc
    with pytest.raises(type(exc)):
        atomic_write(target, half)
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["a.txt"]


def test_permissions_follow_the_umask(tmp_path):
    old = os.umask(0o027)
    try:
        atomic_write(tmp_path / "a.txt", _write("x"))
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640
