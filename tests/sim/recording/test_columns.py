"""The column buffer: what it sends reads back exactly as the SDK's own ``rec.log`` writes it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.chunk as rrc

from sim.recording.columns import ColumnBuffer


def _components(path: Path) -> dict[str, dict[str, list]]:
    """Per entity path: component name -> values, rows ordered by ``t``."""
    out: dict[str, dict[str, list]] = {}
    for chunk in rrc.RrdReader(path).store().stream().to_chunks():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if "t" not in batch.schema.names:
            continue
        order = np.argsort(batch.column("t").cast(pa.int64()).to_numpy())
        entry = out.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            if ":" in name:
                values = batch.column(name).to_pylist()
                entry.setdefault(name, []).extend(values[i] for i in order)
    return out


def test_buffered_rows_read_back_like_logged_ones(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    rows = [
        (rng.normal(size=(3, 6, 2)), rng.integers(0, 255, (3, 4)).astype(np.uint8)),
        (rng.normal(size=(0, 6, 2)), np.zeros((0, 4), np.uint8)),  # an empty frame
        (rng.normal(size=(2, 9, 2)), rng.integers(0, 255, (2, 4)).astype(np.uint8)),
    ]
    bars = [np.arange(4.0) / 4.0, np.linspace(0.0, 9.0, 30)]
    path = tmp_path / "columns.rrd"
    rec = rr.RecordingStream("test_columns")
    rec.save(path)
    buf = ColumnBuffer("t")
    for i, (strips, colors) in enumerate(rows):
        labels = [f"a{i}{k}" for k in range(len(strips))]
        buf.rows(
            "buf/strips",
            rr.LineStrips2D,
            i * 0.1,
            len(strips),
            strips=strips,
            colors=colors,
            labels=labels,
        )
        buf.rows(
            "buf/points", rr.Points2D, i * 0.1, len(strips), positions=strips[:, 0], colors=colors
        )
        rec.set_time("t", duration=i * 0.1)
        rec.log("log/strips", rr.LineStrips2D(strips, colors=colors, labels=labels))
        rec.log("log/points", rr.Points2D(strips[:, 0], colors=colors))
    for i, values in enumerate(bars):
        buf.rows("buf/bars", rr.BarChart, i * 0.1, 1, values=values)
        buf.rows("buf/log", rr.TextLog, i * 0.1, 1, text=[f"line {i}"], level=["WARN"])
        rec.set_time("t", duration=i * 0.1)
        rec.log("log/bars", rr.BarChart(values))
        rec.log("log/log", rr.TextLog(f"line {i}", level="WARN"))
    buf.scalars(("buf/a", "buf/b"), 0.0, [1.0, 2.0])
    buf.scalars(("buf/a", "buf/b"), 0.1, [3.0, float("nan")])
    buf.flush(rec)
    buf.flush(rec)  # nothing left: sends nothing twice
    rec.flush()
    rec.disconnect()
    data = _components(path)
    for layer in ("strips", "points", "bars", "log"):
        assert data[f"/buf/{layer}"] == data[f"/log/{layer}"], layer
    assert len(data["/buf/strips"]["LineStrips2D:strips"]) == 3
    assert data["/buf/strips"]["LineStrips2D:strips"][1] == []
    assert data["/buf/a"]["Scalars:scalars"] == [[1.0], [3.0]]
    assert data["/buf/b"]["Scalars:scalars"][0] == [2.0]
