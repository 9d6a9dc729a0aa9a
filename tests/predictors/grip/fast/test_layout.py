"""The C library's tables and constants are checked against the Python model before use."""

import ctypes
import shutil

import pytest

from predictors.base import TF, PredictorError
from predictors.grip.fast import layout, native
from predictors.grip.model import GripConfig, GripNet
from predictors.grip.predictor import GripPredictor


@pytest.fixture
def unloaded(monkeypatch):
    """No library loaded in this process yet (the built one is loaded from the cache again)."""
    monkeypatch.setattr(native, "_loaded", {})


def _one_line(exc: pytest.ExceptionInfo) -> str:
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


def test_the_library_reports_the_python_layout():
    lib = native.kernels(32, TF)
    assert lib is not None
    fn = ctypes.CDLL(str(lib.path)).grip_layout
    fn.restype = ctypes.c_char_p
    got = layout.parse(fn().decode())
    assert got == layout.expected(32, TF, lib.vector_width)
    assert got["weights"][:3] == ("edge.w", "edge.b", "in.w")


def test_a_python_table_in_another_order_is_refused(unloaded, monkeypatch):
    swapped = list(layout.WEIGHTS)
    swapped[2], swapped[3] = swapped[3], swapped[2]  # in.b where the C code reads in.w
    monkeypatch.setattr(layout, "WEIGHTS", tuple(swapped))
    with pytest.raises(PredictorError) as exc:
        native.kernels(32, TF)
    msg = _one_line(exc)
    assert "weights[2] is 'in.w' in the C library but 'in.b' in the Python model" in msg
    with pytest.raises(PredictorError):  # refused again, not cached as usable
        native.kernels(32, TF)
    with pytest.raises(PredictorError):  # a predictor cannot be built on it
        GripPredictor(GripNet(GripConfig(), members=1))


def test_a_python_constant_that_differs_is_refused(unloaded, monkeypatch):
    monkeypatch.setattr(layout, "C_EDGE", 6)  # a sixth pair feature the C code does not write
    with pytest.raises(PredictorError) as exc:
        native.kernels(32, TF)
    assert "edge_features[0] is '5' in the C library but '6'" in _one_line(exc)


def test_a_c_library_with_another_table_order_is_refused(unloaded, monkeypatch, tmp_path):
    # the C side reordered: its enum, hence the index its code reads in.w from, moves
    monkeypatch.setenv("PREDGUARD_CACHE", str(tmp_path / "cache"))
    csrc = tmp_path / "csrc"
    shutil.copytree(native.CSRC, csrc)
    header = csrc / "layout.h"
    text = header.read_text()
    order = 'X(IN_W, "in.w") X(IN_B, "in.b")'
    assert order in text
    header.write_text(text.replace(order, 'X(IN_B, "in.b") X(IN_W, "in.w")'))
    monkeypatch.setattr(native, "CSRC", csrc)
    monkeypatch.setattr(native, "SOURCES", tuple(csrc / p.name for p in native.SOURCES))
    monkeypatch.setattr(native, "HEADERS", tuple(csrc / p.name for p in native.HEADERS))
    monkeypatch.setattr(native, "FLAGS", ("-O0", *native.FLAGS[1:]))  # a quick build suffices
    with pytest.raises(PredictorError) as exc:
        native.kernels(32, TF)
    msg = _one_line(exc)
    assert "weights[2] is 'in.b' in the C library but 'in.w' in the Python model" in msg
    assert list((tmp_path / "cache").glob("grip_kernels_*.so"))  # it built; the check refused it


def test_check_names_missing_entries():
    want = layout.expected(32, TF, 16)
    text = "\n".join(f"{k} {' '.join(v)}" for k, v in want.items() if k != "inputs")
    with pytest.raises(PredictorError, match="'inputs' is missing from the C library"):
        layout.check(text, want, "lib.so")
    with pytest.raises(PredictorError, match="'extra' is missing from the Python model"):
        layout.check(text + "\ninputs " + " ".join(want["inputs"]) + "\nextra 1", want, "x")
    layout.check(text + "\ninputs " + " ".join(want["inputs"]), want, "lib.so")  # accepted
