"""The paper's published numbers (evaluation/paper_numbers.yaml), shown beside ours in the tables.

Each table is `rows: {row: {metric: value}}` plus an optional `average`, values kept as the
paper prints them ("1.260"); `PaperTable.get` returns that text or None where the paper left
the cell empty.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import field_validator

from evmoseg.config import Config, load_config

PAPER_NUMBERS = Path(__file__).with_name("paper_numbers.yaml")

Cells = dict[str, str]


def _check_numbers(cells: Cells) -> Cells:
    for key, value in cells.items():
        try:
            float(value)
        except ValueError as e:
            raise ValueError(f"{key}: {value!r} is not a number") from e
    return cells


class PaperTable(Config):
    """One table of the paper: its LaTeX label, its rows and (tables 6, 7) the printed average."""

    label: str
    rows: dict[str, Cells]
    average: Cells | None = None

    @field_validator("rows")
    @classmethod
    def _rows_are_numbers(cls, rows: dict[str, Cells]) -> dict[str, Cells]:
        for cells in rows.values():
            _check_numbers(cells)
        return rows

    @field_validator("average")
    @classmethod
    def _average_is_numbers(cls, average: Cells | None) -> Cells | None:
        return None if average is None else _check_numbers(average)

    def get(self, row: str, metric: str) -> str | None:
        """The printed value of `metric` in `row`, or None (no such row, or an empty cell)."""
        return self.rows.get(row, {}).get(metric)


class PaperNumbers(Config):
    """All tables of the paper with numbers (1-7)."""

    dsec_mots: PaperTable
    evimo: PaperTable
    evimo_backgrounds: PaperTable
    ablation: PaperTable
    keypoints: PaperTable
    odometry_vs_lidar: PaperTable
    odometry_vs_gt: PaperTable


def load_paper_numbers(path: Path = PAPER_NUMBERS) -> PaperNumbers:
    """Read and validate the transcription (ConfigError naming the file when it is malformed)."""
    return load_config(PaperNumbers, path)
