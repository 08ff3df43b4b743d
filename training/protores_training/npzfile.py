"""The one deterministic ``.npz`` writer of datasets and eval sets."""
from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import Dict, Union

import numpy as np

__all__ = ["write_npz_deterministic"]

# The zip format's epoch: a fixed member timestamp keeps the bytes independent of the clock.
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def write_npz_deterministic(path: Union[str, Path], arrays: Dict[str, np.ndarray], compress: bool = False) -> None:
    """Write ``arrays`` as an ``.npz`` that ``np.load`` reads, byte-identical per content.

    Unlike ``np.savez`` (which stamps each member with the current time) every member gets
    the zip epoch and the names are written in the given order. ``compress`` deflates the
    members (eval sets, committed to git) instead of storing them (datasets, read often);
    the two give different bytes for the same arrays, so each format keeps its choice.
    """
    method = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(path, "w", compression=method, allowZip64=True) as archive:
        for name, array in arrays.items():
            buffer = io.BytesIO()
            array = np.asarray(array)
            # np.ascontiguousarray would make a 0-d array (a string, say) 1-d
            array = array if array.flags.c_contiguous else np.ascontiguousarray(array)
            np.lib.format.write_array(buffer, array, allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_EPOCH)
            info.compress_type = method
            info.external_attr = 0o644 << 16
            archive.writestr(info, buffer.getvalue())
