"""``causalnav.files.write_atomic``: the one write-to-temp-then-rename every stage uses."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from causalnav.files import write_atomic


def test_text_is_written_as_given_and_no_temporary_file_stays(tmp_path: Path) -> None:
    path = tmp_path / "table.csv"
    text = "a,b\r\n1,2\r\n"  # csv's own line ends: kept, not translated
    assert write_atomic(path, text) == path
    assert path.read_bytes() == text.encode()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]


def test_bytes_and_durable_writes_replace_the_old_content(tmp_path: Path) -> None:
    path = tmp_path / "blob.bin"
    path.write_bytes(b"old")
    write_atomic(path, b"\x00\x01new", durable=True)
    assert path.read_bytes() == b"\x00\x01new"
    write_atomic(str(path), json.dumps({"k": 1}), durable=True)
    assert json.loads(path.read_text()) == {"k": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blob.bin"]


def test_a_failed_write_keeps_the_old_file_and_removes_the_temporary(tmp_path: Path) -> None:
    path = tmp_path / "manifest.json"
    path.write_text('{"old": true}\n')
    with pytest.raises(UnicodeEncodeError):
        write_atomic(path, "half \udc80 written")  # a lone surrogate cannot be encoded
    assert path.read_text() == '{"old": true}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["manifest.json"]


def test_write_csv_writes_a_header_and_the_rows_and_replaces_a_file_whole(tmp_path: Path) -> None:
    import csv

    from causalnav.files import write_csv

    path = tmp_path / "t.csv"
    path.write_text("old,contents\n1,2\n3,4\n5,6\n")
    assert write_csv(path, ["a", "b"], [{"a": 1, "b": "x, y"}, {"a": 2, "b": ""}]) == path
    with path.open(newline="") as f:
        assert list(csv.DictReader(f)) == [{"a": "1", "b": "x, y"}, {"a": "2", "b": ""}]
    assert [p.name for p in tmp_path.iterdir()] == ["t.csv"]  # no temporary file left beside it
