"""The one deterministic ``.npz`` writer of datasets and eval sets, and their reader."""
from __future__ import annotations

import io
import zipfile
from pathlib import Path
from typing import Dict, Optional, Sequence, Union

import numpy as np

from protores.errors import ProtoresError

__all__ = ["write_npz_deterministic", "read_npz"]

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


def read_npz(path: Union[str, Path], how_to_make: str, names: Optional[Sequence[str]] = None) -> Dict[str, np.ndarray]:
    """The arrays of an ``.npz`` (only ``names`` where given), read without unpickling.

    Raises :class:`ProtoresError` naming the file, in this module's words followed by
    ``how_to_make`` (how to make a file that loads): refused if an array holds Python
    objects (numpy's own message would point at ``allow_pickle``, which runs the file's
    code), unreadable if the archive is damaged or not an ``.npz``.
    """
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {name: archive[name] for name in archive.files if names is None or name in names}
    except ValueError as exc:
        # numpy refuses object arrays with advice to allow pickles; a file that is no zip
        # at all it takes for a pickle, refused with the same advice.
        if "Object arrays" in str(exc):
            raise ProtoresError(f"{path}: refused: it holds Python objects (pickled), not plain arrays; "
                                f"{how_to_make}") from None
        raise ProtoresError(f"{path}: cannot read: not a complete .npz archive (truncated, damaged or another "
                            f"kind of file); {how_to_make}") from None
    except Exception:  # zipfile/numpy raise many types for a damaged file
        raise ProtoresError(f"{path}: cannot read: not a complete .npz archive (truncated, damaged or another "
                            f"kind of file); {how_to_make}") from None
