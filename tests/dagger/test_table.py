"""The DAgger table and figure from rows (what dagger_rows reads back from evaluate's folders)."""

from __future__ import annotations

from causalnav.dagger.table import Row, figure, markdown


def test_the_table_and_figure_show_rounds_and_baselines_with_zero_and_full_success(tmp_path):
    rows = [Row("start (round 0)", 0, "static-clear", 0, 50, {"collision": 50}),
            Row("DAgger round 1", 1, "static-clear", 7, 50, {"ok": 7}, beta=0.5, labelled=3000),
            Row("expert", None, "static-clear", 50, 50, {"ok": 50}),
            Row("forward", None, "static-clear", 6, 50, {"ok": 6})]
    text = markdown(rows)
    assert "| start (round 0) |  |  | 0% [0, 7] (n=50) |" in text
    assert "| DAgger round 1 | 0.5 | 3000 | 14% [7, 26] (n=50) |" in text
    assert "| expert |  |  | 100% [93, 100] (n=50) |" in text
    assert figure(rows, tmp_path / "d.png").stat().st_size > 1000
