"""The history maps' temporary file (hipwear.map_spill): the same bits, read-only, no file left."""

from __future__ import annotations

import gc
import os
from pathlib import Path

import numpy as np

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
