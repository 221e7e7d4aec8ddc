"""Float tables as pyarrow tables, without pandas (pyarrow imports pandas for ``pa.array``
of a numpy array; a run that only writes its folder never needs it)."""
from __future__ import annotations

import numpy as np


def float_table(columns: list[str], rows: np.ndarray):
    """A pyarrow table of float64 columns ``columns`` from the 2-D array ``rows`` (a row per
    sample); the columns are copied out of ``rows`` and owned by the table."""
    import pyarrow as pa

    cols = np.ascontiguousarray(np.asarray(rows, dtype=np.float64).reshape(-1, len(columns)).T)
    arrays = [pa.Array.from_buffers(pa.float64(), len(c), [None, pa.py_buffer(c)])
              for c in cols]
    return pa.Table.from_arrays(arrays, names=list(columns))
