"""The history maps' temporary file (hipwear.map_spill): the same bits, read-only, no file left."""

from __future__ import annotations

import gc
import os
from pathlib import Path

import numpy as np
import pytest

from hipwear.map_spill import MapSpill


def test_kept_arrays_are_read_only_maps_with_the_same_bits(tmp_path: Path) -> None:
    rng = np.random.default_rng(7)
    spill = MapSpill(str(tmp_path))
    arrays = [rng.standard_normal((33, 33)), rng.standard_normal((17, 32)), np.arange(5.0)[::2]]
    kept = [spill.keep(a) for a in arrays]
    assert spill.nbytes == sum(a.nbytes for a in arrays)
    for a, k in zip(arrays, kept, strict=True):
        assert isinstance(k, np.memmap) and spill.holds(k) and not k.flags.writeable
        assert k.dtype == a.dtype and k.shape == a.shape
        assert np.array_equal(k, a) and k.tobytes() == np.ascontiguousarray(a).tobytes()
    assert spill.keep(kept[0]) is kept[0]  # already in the file: as it is
    assert spill.nbytes == sum(a.nbytes for a in arrays)
    assert not spill.holds(arrays[0]) and not MapSpill(str(tmp_path)).holds(kept[0])
    assert os.listdir(tmp_path) == []  # the file has no name: nothing to clean up after a kill
    del spill
    gc.collect()
    assert np.array_equal(kept[1], arrays[1])  # the maps outlive the spill object


def _resident_kib(inode: int) -> int:
    """Resident KiB of this process's mappings of the file with ``inode`` (/proc/self/smaps)."""
    total, inside = 0, False
    with open("/proc/self/smaps") as smaps:
        for line in smaps:
            fields = line.split()
            if "-" in fields[0] and len(fields) >= 5 and fields[0][0] in "0123456789abcdef":
                inside = fields[4] == str(inode)
            elif inside and fields[0] == "Rss:":
                total += int(fields[1])
    return total


@pytest.mark.skipif(not os.path.exists("/proc/self/smaps"), reason="needs Linux's /proc/self/smaps")
def test_release_hands_the_pages_read_back_and_the_maps_stay_valid(tmp_path: Path) -> None:
    """Each update's results write reads its maps, whose pages then stayed in the resident set (88 MB
    after 33 updates of a fresh 257-node run, session 37); release() hands them back."""
    spill = MapSpill(str(tmp_path))
    inode = os.fstat(spill._file.fileno()).st_ino
    values = np.random.default_rng(3).standard_normal((4, 257, 512))  # 4.2 MB
    kept = [spill.keep(a) for a in values]
    assert _resident_kib(inode) < 1024  # written, not read: the file cache's pages, not ours
    assert sum(float(k.sum()) for k in kept) == sum(float(a.sum()) for a in values)
    assert _resident_kib(inode) > 3000  # read: mapped in
    assert spill.release() == 4
    assert _resident_kib(inode) < 1024
    assert all(np.array_equal(k, a) for k, a in zip(kept, values, strict=True))  # read again
    del kept[1:]
    gc.collect()
    assert spill.release() == 1  # the maps no longer referenced are forgotten
