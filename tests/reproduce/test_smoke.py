"""The README's first command, end to end: `reproduce --preset smoke` into a temp folder.

Every stage runs for real on tiny sizes (collection on the simulator, training, closed-loop
flights, saliency, attention, causal coefficients, the report); the tests check what it wrote,
that a rerun reuses all of it, and that the report renders in a real browser.
"""

from __future__ import annotations

import html
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from causalnav.reproduce import Result, load_preset, reproduce
from causalnav.reproduce.pipeline import STAGES

pytestmark = pytest.mark.slow  # the smoke preset end to end: minutes


@pytest.fixture(scope="module")
def smoke(tmp_path_factory: pytest.TempPathFactory) -> Result:
    return reproduce(load_preset("smoke"), tmp_path_factory.mktemp("smoke") / "results", progress=False)


def test_every_artifact_exists(smoke: Result) -> None:
    out = smoke.out
    for yaw in ("target", "velocity"):
        assert (out / "data" / f"static-forest-yaw-{yaw}" / "manifest.json").is_file()
        for model in ("ncp", "cnn"):
            run = out / "runs" / f"yaw-{yaw}" / "static-forest" / model / "seed0"
            assert (run / "best.ckpt").is_file() and json.loads((run / "summary.json").read_text())["finished"]
        assert (out / "tables" / f"yaw-{yaw}" / "validation.md").is_file()
    cells = {p.parent.relative_to(out / "evals") for p in (out / "evals").rglob("episodes.csv")}
    for pilot in ("expert", "straight", "forward", "ncp-seed0-static-forest", "cnn-seed0-static-forest"):
        for protocol in ("paper", "free"):
            filed = "any" if pilot in ("expert", "straight") else protocol  # they fly protocol-free
            for cell in ("static-clear", "static-detour-clear", "static-clear+move-target"):
                assert Path(pilot) / filed / "forest" / cell in cells, (pilot, protocol, cell)
    assert list((out / "evals").rglob("videos/trial000.mp4"))
    analysis = out / "analysis"
    assert len(list(analysis.glob("explain/*/episode*-figure.png"))) >= 2
    assert len(list(analysis.glob("explain/*/episode*-saliency.mp4"))) >= 2
    assert len(list(analysis.glob("attention/*/attention.csv"))) == 2
    assert len(list(analysis.glob("causal/*/causal.npz"))) == 2  # the ncp runs only
    assert smoke.report == out / "report" / "report.html" and (out / "report" / "report.md").is_file()
    assert set(smoke.seconds) == set(STAGES)
    assert json.loads((out / "timings.json").read_text())["runs"][-1]["seconds"].keys() == set(STAGES)


def test_tables_have_the_expected_rows_and_columns(smoke: Result) -> None:
    from causalnav.evaluation.table import build_closed_loop_table

    table = build_closed_loop_table(smoke.out / "evals")
    assert table.groups() == [("free", "forest"), ("paper", "forest")]
    for protocol, world in table.groups():
        assert table.rows(protocol, world) == ["expert", "straight", "forward", "cnn", "ncp"]
        assert table.cells(protocol, world) == ["static-clear", "static-clear+move-target", "static-detour-clear"]
        assert all(e.n == 2 for e in table.entries.values())
    text = (smoke.out / "report" / "report.md").read_text()
    for heading in ("## Findings", "## Setup", "## Worlds and weathers", "## Offline", "## Closed loop",
                    "## What the networks look at", "### Attention on the target", "### Causal coefficients"):
        assert heading in text, heading
    assert "Best constant" in text or "best constant" in text
    glance = text.split("## At a glance", 1)[1].split("\n## ", 1)[0]  # the first screen
    assert "Side by side with the paper's Table 4" in glance and "(48%)" in glance  # the paper's NCP number beside ours
    assert "supports" in glance or "cannot tell apart" in glance or "contradicts" in glance
    for verdict in ("supports", "contradicts", "cannot tell apart", "no data"):
        if verdict in text:
            break
    else:
        pytest.fail("no verdict in the findings")


def test_the_attention_claim_is_paired_on_the_frames_the_analysis_scored(smoke: Result) -> None:
    import numpy as np

    from causalnav.report.findings import attention_findings
    from causalnav.report.sections import _attention_rows

    rows = _attention_rows(smoke.out)
    trained = [r for r in rows if not r["label"].endswith("/untrained")]
    assert trained and all(len(r["scores"]) == int(r["n"]) for r in trained)  # every trained row, every frame
    assert not any("scores" in r for r in rows if r["label"].endswith("/untrained"))
    folder = smoke.out / "analysis" / "attention" / "static-forest-yaw-velocity"
    with np.load(folder / "attention_scores.npz") as npz:
        first = next(r for r in trained if r["group"].startswith(folder.name) and r["label"] == str(npz["labels"][0]))
        j = [str(w) for w in npz["weathers"]].index(first["group"].split(", ")[1])
        assert first["scores"] == npz["scores"][0, j].astype(float).tolist()
    assert "paired on" in attention_findings(rows).reason()


def test_a_rerun_reuses_everything(smoke: Result) -> None:
    out = smoke.out
    watched = [*out.rglob("*.ckpt"), *out.rglob("episodes.jsonl"), *out.glob("data/*/manifest.json"),
               *out.rglob("causal.npz"), *out.rglob("attention.csv")]
    before = {p: p.stat().st_mtime_ns for p in watched}
    again = reproduce(load_preset("smoke"), out, progress=False)
    assert {p: p.stat().st_mtime_ns for p in watched} == before
    assert len(json.loads((out / "timings.json").read_text())["runs"]) == 2
    assert again.report is not None and again.report.is_file()


#: Measures the rendered page in the browser and leaves the result on <body data-probe="...">.
PROBE = """<script>
window.addEventListener('load', () => {
  const rect = el => { const r = el.getBoundingClientRect(); return [r.top, r.bottom]; };
  const table = document.querySelector('.verdicts table');
  const img = document.querySelector('img.glance');
  document.body.setAttribute('data-probe', JSON.stringify({
    height: window.innerHeight, width: document.documentElement.clientWidth,
    table: table ? rect(table) : null, figure: img ? rect(img) : null,
    tableRight: table ? table.getBoundingClientRect().right : 0,
    loaded: !!img && img.complete && img.naturalHeight > 0,
    verdicts: table ? table.querySelectorAll('tbody tr').length : 0,
    headings: [...document.querySelectorAll('h1,h2,h3,h4,h5,h6')].map(h => h.textContent.trim()),
    details: document.querySelectorAll('details').length,
    open: [...document.querySelectorAll('details')].filter(d => d.open).length,
    paper: [...document.querySelectorAll('h4')].filter(h => h.textContent.trim().endsWith('paper layout'))
      .map(h => { let t = h.nextElementSibling; while (t && t.tagName !== 'TABLE') t = t.nextElementSibling;
                  return t ? t.querySelectorAll('thead th').length : 0; })}));
});
</script>"""


def test_the_report_renders_in_chromium(smoke: Result, tmp_path: Path) -> None:
    import imageio.v3 as iio

    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    assert browser, "Debian's chromium is needed (.ci/run installs it)"
    flags = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--no-first-run", "--disable-sync", "--hide-scrollbars",
             f"--user-data-dir={tmp_path / 'profile'}"]
    url = smoke.report.as_uri()  # type: ignore[union-attr]
    dom = subprocess.run([*flags, "--dump-dom", url], capture_output=True, text=True, timeout=120).stdout
    assert dom.count("<table") >= 4 and dom.count('src="data:image/png;base64,') >= 5
    shot = tmp_path / "report.png"
    subprocess.run([*flags, "--window-size=1280,2400", f"--screenshot={shot}", url],
                   capture_output=True, timeout=120, check=True)
    pixels = iio.imread(shot)[..., :3].astype(np.float64)
    assert pixels.shape[0] >= 2000
    assert pixels.std() > 20  # text, tables and figures, not a blank page
    assert (np.abs(np.diff(pixels, axis=0)).sum(-1) > 30).mean() > 0.01  # many edges: rendered content

    # the answer at a glance: in a 1280 x 960 window the first screen holds the verdict table and
    # the chart; the evidence is folded; every heading is unique; Table 4 has its ten cell columns
    probed = tmp_path / "probed.html"
    probed.write_text(smoke.report.read_text().replace("</body>", PROBE + "</body>"))  # type: ignore[union-attr]
    dom = subprocess.run([*flags, "--window-size=1280,960", "--virtual-time-budget=5000", "--dump-dom",
                          probed.as_uri()], capture_output=True, text=True, timeout=120).stdout
    found = re.search(r'data-probe="([^"]*)"', dom)
    assert found, dom[-2000:]
    probe = json.loads(html.unescape(found.group(1)))
    assert probe["table"] and probe["figure"] and probe["loaded"]
    assert 0 < probe["table"][0] < probe["table"][1] <= probe["figure"][0] < probe["figure"][1] <= probe["height"]
    assert probe["tableRight"] <= probe["width"]  # the verdicts wrap: no line runs off the screen
    claims = probe["verdicts"]
    assert claims >= 4 and probe["details"] == claims and probe["open"] == 0
    headings = probe["headings"]
    assert len(headings) > 20 and len(set(headings)) == len(headings), [h for h in headings if headings.count(h) > 1]
    assert probe["paper"] == [11, 11]  # Pilot + ten cells, one table per protocol


def test_a_failing_stage_stops_the_run_and_keeps_what_finished(smoke: Result, monkeypatch: pytest.MonkeyPatch,
                                                                tmp_path: Path) -> None:
    import causalnav.reproduce.stages as stages

    seen: list[dict] = []

    def broken(plan: object, view: object) -> None:
        # what a run killed here (SIGKILL: no finally runs) would leave on disk
        seen.append(json.loads((smoke.out / "timings.json").read_text()))
        raise RuntimeError("analysis exploded")

    monkeypatch.setattr(stages, "stage_analysis", broken)
    runs = len(json.loads((smoke.out / "timings.json").read_text())["runs"])
    with pytest.raises(RuntimeError, match="analysis exploded"):
        reproduce(load_preset("smoke"), smoke.out, progress=False)
    (during,) = seen
    assert len(during["runs"]) == runs + 1 and during["runs"][-1]["finished"] is None
    assert set(during["runs"][-1]["seconds"]) == {"collect", "train", "validation", "evaluate", "dagger"}
    timings = json.loads((smoke.out / "timings.json").read_text())
    assert len(timings["runs"]) == runs + 1 and "analysis" in timings["runs"][-1]["seconds"]
    assert timings["runs"][-1]["finished"] and timings["total_seconds"]["analysis"] >= timings["runs"][-1]["seconds"]["analysis"]
    assert all((smoke.out / "runs" / "yaw-target" / "static-forest" / m / "seed0" / "best.ckpt").is_file()
               for m in ("ncp", "cnn"))


def test_a_dataset_without_frames_to_score_is_skipped_and_said(smoke: Result, monkeypatch: pytest.MonkeyPatch,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    """Attention needs frames that show the target (>= 4 px); a dataset with none (the hiking
    markers at 64 px) is skipped with its reason, which the report shows, and the run finishes."""
    import causalnav.analysis.attention_eval as attention_eval

    def nothing_to_score(config: object) -> None:
        raise attention_eval.NoTargetFramesError("none of the sampled frames shows the target")

    folder = smoke.out / "analysis" / "attention" / "static-forest-yaw-velocity"
    shutil.rmtree(folder)
    monkeypatch.setattr(attention_eval, "attention_on_target", nothing_to_score)
    again = reproduce(load_preset("smoke"), smoke.out, progress=False)
    assert (folder / attention_eval.SKIPPED_FILE).read_text().startswith("Skipped: none of the sampled")
    assert "attention of static-forest-yaw-velocity skipped" in capsys.readouterr().err  # said without bars too
    report = (again.out / "report" / "report.md").read_text()
    assert "#### Data static-forest-yaw-velocity\n\nSkipped: none of the sampled frames" in report
