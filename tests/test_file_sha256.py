"""csvio.file_sha256: one hash for the files and folders every result file records."""

from __future__ import annotations

import hashlib

from pocketnav.csvio import file_sha256


def test_a_file_hashes_as_its_bytes_even_over_several_blocks(tmp_path):
    data = bytes(range(256)) * 9000  # 2.2 MiB: three 1 MiB blocks
    (tmp_path / "f").write_bytes(data)
    assert file_sha256(tmp_path / "f") == hashlib.sha256(data).hexdigest()


def test_a_folder_hashes_its_files_by_relative_path_in_sorted_order(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for root, order in ((a, ("x", "sub/y")), (b, ("sub/y", "x"))):  # made in other orders
        for name in order:
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            (root / name).write_text(name)
    want = hashlib.sha256(b"sub/y\0sub/y" + b"x\0x").hexdigest()
    assert file_sha256(a) == file_sha256(b) == want
    (b / "x").rename(b / "z")  # a renamed file is another folder
    assert file_sha256(b) != want
