"""The closed-loop table's layouts and chart, on a table of real entries (no simulator needed)."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.evaluation.cells import PAPER_CELLS, PAPER_SUCCESS
from causalnav.evaluation.table import ClosedLoopTable, Entry

ROWS = ("expert", "straight", "forward", "cnn", "lstm", "odernn", "ctgru", "ncp")


def full_table(successes: int = 30) -> ClosedLoopTable:
    """Every pilot in every Table 4 cell under both protocols; ``successes`` of 30."""
    table = ClosedLoopTable()
    for protocol in ("paper", "free"):
        for cell in PAPER_CELLS:
            for i, row in enumerate(ROWS):
                k = successes if successes >= 0 else (7 * i + len(cell)) % 31
                table.entries[(protocol, "forest", cell, row)] = Entry(k, 30, (row,))
    return table


@pytest.mark.parametrize("successes", [30, -1])
def test_the_legend_covers_no_bar(successes: int) -> None:
    """Bars at 100% (where a legend inside the axes would sit on them) and mixed heights: the
    legend's box, in display space, overlaps no bar of any panel."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    fig = full_table(successes).draw()
    try:
        fig.canvas.draw()
        legend = fig.legends[0].get_window_extent()
        bars = [p.get_window_extent() for ax in fig.axes for p in ax.patches if isinstance(p, Rectangle)]
        assert len(bars) == 2 * len(PAPER_CELLS) * len(ROWS)
        assert not any(legend.overlaps(b) for b in bars)
        assert not any(legend.overlaps(ax.get_window_extent()) for ax in fig.axes)
        assert len(fig.legends[0].get_texts()) == len(ROWS)
    finally:
        plt.close(fig)


def test_the_paper_layout_has_the_papers_ten_cells_and_families() -> None:
    table = ClosedLoopTable()
    table.entries[("free", "forest", "chase-fog", "ncp")] = Entry(12, 30, ("ncp-seed0",))
    table.entries[("free", "forest", "chase-fog", "forward")] = Entry(3, 30, ("forward",))
    table.entries[("free", "forest", "static-detour-clear", "ncp")] = Entry(1, 30, ("ncp-seed0",))
    header, body = table.grid("free", "forest", layout="paper")
    assert header == ["Pilot", *PAPER_CELLS] and len(header) == 11  # the detour cell is not the paper's
    assert [r[0] for r in body] == ["CNN", "LSTM", "ODE-RNN", "CT-GRU", "NCP", "Forward (ignores image)"]
    ncp = dict(zip(header, body[4], strict=True))
    assert ncp["chase-fog"] == f"40% [25, 58] n=30 ({PAPER_SUCCESS['ncp']['chase-fog']}%)"
    assert ncp["static-clear"] == f"- ({PAPER_SUCCESS['ncp']['static-clear']}%)"
    assert dict(zip(header, body[5], strict=True))["chase-fog"] == "10% [3, 26] n=30"
    text = table.markdown(layout="paper")
    assert "1 of the paper's 10 cells flown" in text and text.count("| Pilot |") == 1
    with pytest.raises(ValueError, match="unknown layout"):
        table.grid("free", "forest", layout="wide")
    assert np.isclose(table.entries[("free", "forest", "chase-fog", "ncp")].rate, 0.4)
