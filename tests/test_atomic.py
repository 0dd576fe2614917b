"""Whole-file writes (sintercal.atomic): a reader sees the old file or the new one, never half."""

import pytest

from sintercal.atomic import write_atomically


def test_a_write_replaces_the_file_whole_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "sub" / "table.csv"
    seen = []

    def write(tmp):
        seen.append(tmp)
        assert tmp.parent == target.parent and tmp.name.startswith(".table.csv.") and not target.exists()
        tmp.write_text("a,b\n1,2\n")

    assert write_atomically(target, write) == target
    assert target.read_text() == "a,b\n1,2\n"
    assert list(target.parent.iterdir()) == [target] and not seen[0].exists()


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "run.h5"
    target.write_text("old")

    def half_then_fail(tmp):
        tmp.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_atomically(target, half_then_fail)
    assert target.read_text() == "old" and list(tmp_path.iterdir()) == [target]


def test_two_writes_never_share_a_temporary(tmp_path):
    names = []
    for _ in range(2):
        write_atomically(tmp_path / "x", lambda tmp: names.append(tmp.name) or tmp.write_text("x"))
    assert names[0] != names[1]
