"""The learning-curve plot of a cycle: both panels, or a note where a curve is missing (no warning)."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from stlctl.loop.curves import plot_learning


class _Run:
    def __init__(self, events: list[dict]) -> None:
        self.events = events

    def metrics(self) -> list[dict]:
        return self.events


MODEL = {"event": "model_curve", "cycle": 1, "train_loss": [1.0, 0.5, 0.25], "val_loss": [1.1, 0.6, 0.3]}
POLICY = {"event": "policy_curve", "cycle": 1, "objective": [-0.2, -0.1, 0.05]}


@pytest.mark.parametrize("events", [[MODEL, POLICY], [POLICY], [MODEL]], ids=["both", "policy only", "model only"])
def test_plot_written_without_warnings(tmp_path: Path, events: list[dict]) -> None:
    out = tmp_path / "cycle001_learning.png"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an empty legend is a UserWarning from matplotlib
        assert plot_learning(_Run(events), 1, out) == out
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_curves_no_plot(tmp_path: Path) -> None:
    other_cycle = _Run([{"event": "policy_curve", "cycle": 2, "objective": [0.1]}])
    assert plot_learning(other_cycle, 1, tmp_path / "x.png") is None
