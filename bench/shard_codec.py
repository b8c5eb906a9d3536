"""A finished cell's shards, encoded where the cell ran (a worker): the parent, which
writes every shard (:meth:`bench.store.RunDirectory.write_encoded`), only writes bytes."""

from __future__ import annotations

from typing import Any, NamedTuple

import pandas as pd

from bench import schema
from bench.store import parquet_bytes


class EncodedCell(NamedTuple):
    """A finished cell's two shards, encoded where the cell ran (a worker), so that the
    parent, which writes every shard, only writes bytes.

    Attributes
    ----------
    cell_id
        The cell (for a job's shared shard, :func:`encode_cells`: the shard's name).
    steps, summary
        The steps and summary shards as Parquet bytes (see :func:`encode_cell`).
    cells
        The cells a shared shard holds; () for a cell's own.
    """

    cell_id: str
    steps: bytes
    summary: bytes
    cells: tuple[str, ...] = ()


def encode_cell(
    cell_id: str, steps: pd.DataFrame, summary: dict[str, Any], matrix_hash: str
) -> EncodedCell:
    """A cell's steps table and summary row as its two shards' bytes."""
    frame = schema.conform(pd.DataFrame([summary]), schema.SUMMARY_COLUMNS)
    return EncodedCell(
        cell_id,
        parquet_bytes(steps, matrix_hash, cell_id),
        parquet_bytes(frame, matrix_hash, cell_id),
    )


def encode_cells(outputs: list, matrix_hash: str) -> list[EncodedCell]:
    """The cells of one job (:class:`bench.recording.CellOutput`) as shards: each cell its
    own two, or, for a compiled-engine seed batch (several cells), one shared pair holding
    them all (a run of thousands of short cells would otherwise spend more time on files
    than on the cells). Resume treats the cells of a shared shard as one: done together."""
    if len(outputs) == 1:
        (output,) = outputs
        return [encode_cell(output.cell_id, output.steps, output.summary, matrix_hash)]
    if not all(output.summary.get("engine") == "compiled" for output in outputs):
        return [encode_cell(o.cell_id, o.steps, o.summary, matrix_hash) for o in outputs]
    cells = tuple(output.cell_id for output in outputs)
    name = f"{cells[0]}+{len(cells) - 1}"
    steps = pd.concat([output.steps for output in outputs], ignore_index=True)
    summary = schema.conform(pd.DataFrame([o.summary for o in outputs]), schema.SUMMARY_COLUMNS)
    return [
        EncodedCell(name, parquet_bytes(steps, matrix_hash, name),
                    parquet_bytes(summary, matrix_hash, name), cells)
    ]  # fmt: skip
