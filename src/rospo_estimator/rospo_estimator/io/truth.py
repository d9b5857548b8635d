"""A simulator's truth.npz, read row by row: an hour of truth never sits in memory at once.

An .npz is a zip of .npy files; each member is decompressed as a stream and cut into rows by
its header's shape, so only a chunk of rows per array is held.
"""
import zipfile
from collections.abc import Iterator

import numpy as np

ROW_KEYS = ("stamps_ns", "v_c", "omega", "z_i", "z_c")
SCALAR_KEYS = ("mass", "inertia")


def _header(member):
    version = np.lib.format.read_magic(member)
    read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
    shape, fortran_order, dtype = read(member)
    return shape, fortran_order, dtype


def shapes(path) -> dict[str, tuple[int, ...]]:
    """Each array's shape, from the headers alone."""
    out = {}
    with zipfile.ZipFile(path) as z:
        for name in z.namelist():
            if name.endswith(".npy"):
                with z.open(name) as member:
                    out[name[:-4]] = _header(member)[0]
    return out


def scalars(path) -> dict[str, float]:
    with np.load(path) as truth:
        return {k: float(truth[k]) for k in SCALAR_KEYS}


def _rows(z: zipfile.ZipFile, key: str, chunk: int) -> Iterator[np.ndarray]:
    with z.open(f"{key}.npy") as member:
        shape, fortran_order, dtype = _header(member)
        if fortran_order and len(shape) > 1:
            raise ValueError(f"truth array {key} is in Fortran order; rospo writes C order")
        row_shape = shape[1:]
        row_bytes = int(np.prod(row_shape, dtype=np.int64)) * dtype.itemsize
        left = shape[0]
        while left > 0:
            count = min(chunk, left)
            data = member.read(count * row_bytes)
            block = np.frombuffer(data, dtype=dtype).reshape((count, *row_shape))
            yield from block
            left -= count


def rows(path, chunk: int = 4096) -> Iterator[tuple[int, np.ndarray, float, np.ndarray, np.ndarray]]:
    """(stamp ns, v_c, omega, z_i (n, 2), z_c) per truth sample, in order."""
    with zipfile.ZipFile(path) as z:
        streams = [_rows(z, key, chunk) for key in ROW_KEYS]
        for stamp, v_c, omega, z_i, z_c in zip(*streams):
            yield int(stamp), v_c, float(omega), z_i, z_c
