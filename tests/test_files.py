"""The one door for files (safetykit/files.py): only regular files are read, never more than
the cap, and every refusal says why in the file's role. Source of truth: POSIX file kinds (a
FIFO nobody writes blocks an ordinary open; /dev/zero never ends)."""

from __future__ import annotations

import os
import socket

import pytest

from safetykit.files import FileRefused, read_capped, size_text


def refused(path, cap=1 << 20, what="map file") -> str:
    with pytest.raises(FileRefused) as caught:
        read_capped(path, cap, what)
    return caught.value.reason


def test_a_regular_file_reads_whole_up_to_the_cap(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_bytes(b"x" * 1024)
    assert read_capped(path, 1024, "spec file") == b"x" * 1024
    assert refused(path, cap=1023, what="spec file") == "the spec file is larger than 1,023 bytes"


def test_special_files_are_refused_before_a_byte_is_read(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)  # nobody writes: a blocking open would hang here
    assert refused(fifo) == "is a FIFO (named pipe), not a regular map file"
    assert refused("/dev/zero") == "is a character device, not a regular map file"
    assert refused(tmp_path) == "is a folder, not a map file"
    if len(str(tmp_path / "s")) < 100:
        with socket.socket(socket.AF_UNIX) as server:
            server.bind(str(tmp_path / "s"))
            assert refused(tmp_path / "s") == "is a socket, not a regular map file"


def test_a_sparse_file_larger_than_the_cap_is_refused_unread(tmp_path):
    big = tmp_path / "big.pgm"
    with open(big, "wb") as handle:
        handle.truncate(8 << 30)  # 8 GiB of holes
    assert refused(big, cap=64 << 20, what="map image") == "the map image is larger than 64 MiB"


def test_missing_paths_say_which_part_is_missing(tmp_path):
    assert refused(tmp_path / "nowhere.yaml") == "no such map file"
    (tmp_path / "f").write_text("")
    assert "a part of the path is a file" in refused(tmp_path / "f" / "x.yaml")
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    assert refused(loop).startswith("cannot read the map file: ")


def test_sizes_are_stated_in_the_largest_exact_unit():
    assert [size_text(n) for n in (1 << 20, 256 << 20, 1536, 1 << 30)] == [
        "1 MiB",
        "256 MiB",
        "1,536 bytes",
        "1 GiB",
    ]
