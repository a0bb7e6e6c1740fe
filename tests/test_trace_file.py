"""trace.csv read back (afsmc.output.read_trace): where `afsmc sil` ran in the VM, the host
draws the figures from the trace the guest wrote, so the file must give back the values."""

from __future__ import annotations

import numpy as np
import pytest

from afsmc.output import read_trace, write_trace
from afsmc.sim import TRACE_COLUMNS, Trace


def _trace(n: int) -> Trace:
    cols = {c: np.arange(n, dtype=float) * (i + 1) / 7.0 for i, c in enumerate(TRACE_COLUMNS)}
    return Trace(**cols, z_d_dot=np.zeros(n), z_d_ddot=np.zeros(n))


def test_a_written_trace_reads_back_to_its_nine_significant_digits(tmp_path):
    tr = _trace(5)
    write_trace(tmp_path / "trace.csv", tr)
    back = read_trace(tmp_path / "trace.csv")
    for c in TRACE_COLUMNS:
        np.testing.assert_allclose(getattr(back, c), getattr(tr, c), rtol=5e-9, atol=0)  # %.9g: half a unit of the 9th digit
    assert f"{back.t[3]:.9g}" == "0.428571429"


def test_a_one_row_trace_reads_back_as_arrays_of_one(tmp_path):
    write_trace(tmp_path / "trace.csv", _trace(1))
    assert read_trace(tmp_path / "trace.csv").z.shape == (1,)


def test_a_file_that_is_not_a_trace_is_refused_by_name(tmp_path):
    p = tmp_path / "other.csv"
    p.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="other.csv: not a trace"):
        read_trace(p)
