"""The report as a clinician gets it: `ppclmp run --report` rendered by a real headless Chromium
(the screenshot shows each figure: the image decoded, laid out, and its pixels are a plot with the
right leg's colour), printed to PDF (pages with the text and the figures as images), and its text
(units, words beside symbols and verdicts, provenance, no repository paths)."""
from __future__ import annotations

import io
import json
import os
import re
import unicodedata
from pathlib import Path

import numpy as np
import pytest

from pipeline import style
from pipeline.batch_browser import dump_dom, find_chromium, html_to_pdf, screenshot
from pipeline.cli import main
from pipeline.report import sha256_file

pytestmark = pytest.mark.slow  # the whole `ppclmp run` (fit) and a browser

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data" / "dorschky_p01_walk.mcap"  # four IMUs: every figure
WIDTH = 1100

if find_chromium() is None:
    if os.environ.get("PPCLMP_REQUIRE_CHROMIUM"):
        raise RuntimeError("PPCLMP_REQUIRE_CHROMIUM is set but no chromium is on PATH (.ci/run installs it)")
    pytest.skip("no Chromium on PATH (apt-get install chromium); .ci/run installs it", allow_module_level=True)

PROBE = """<script>window.addEventListener('load',function(){var r=[];document.querySelectorAll('img').forEach(function(i){
var b=i.getBoundingClientRect();r.push({x:b.left+scrollX,y:b.top+scrollY,w:b.width,h:b.height,nw:i.naturalWidth,
ok:i.complete&&i.naturalWidth>0,alt:i.alt})});var p=document.createElement('pre');p.id='probe';
p.textContent=JSON.stringify({imgs:r,height:document.documentElement.scrollHeight});document.body.appendChild(p)});</script>"""


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    path = d / "report.html"
    assert main(["run", str(SAMPLE), "--report", str(path), "--quiet", "-o", str(d / "run.txt")]) == 0
    return path


def _layout(html_path: Path, tmp: Path) -> dict:
    """Where the browser put each image, from a copy of the page with a probe script (the probe
    sits at the very end, so the layout above it is the report's)."""
    probe = tmp / f"probe-{html_path.name}"
    probe.write_text(html_path.read_text().replace("</body>", PROBE + "</body>"))
    dom = dump_dom(probe, WIDTH, 2000)
    m = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.S)
    assert m, dom[-500:]
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def _figures_seen(html_path: Path, tmp: Path) -> list[dict]:
    import matplotlib.image as mpimg

    lay = _layout(html_path, tmp)
    png = tmp / f"{html_path.stem}.png"
    screenshot(html_path, png, WIDTH, int(lay["height"]) + 20)
    img = (mpimg.imread(png)[..., :3] * 255).round().astype(int)
    green = np.array(style.side_rgb("right"))
    out = []
    for r in lay["imgs"]:
        x0, y0 = int(r["x"]), int(r["y"])
        reg = img[y0:y0 + int(r["h"]), x0:x0 + int(r["w"])]
        if reg.size == 0:
            out.append({**r, "ink": 0.0, "green": 0, "grey_band": 0})
            continue
        ink = float(np.mean(np.any(reg < 235, axis=-1)))  # share of pixels that are not (near) white
        near = np.all(np.abs(reg - green) <= 12, axis=-1).sum()  # the right leg's model line
        band = np.all(np.abs(reg - np.array(style.MEASURED_BAND_RGB)) <= 6, axis=-1).sum()  # measured ± SD band
        out.append({**r, "ink": ink, "green": int(near), "grey_band": int(band)})
    return out


def _looks_like_a_plot(f: dict) -> bool:
    """Axes, lines and bands (not blank, not a solid block), the model's right-leg line (green) and
    the measured / normative ± SD band (light grey) in the figure's region of the screenshot."""
    return 0.04 < f["ink"] < 0.6 and f["green"] > 300 and f["grey_band"] > 2000


def test_screenshot_shows_every_figure(report, tmp_path):
    seen = _figures_seen(report, tmp_path)
    assert len(seen) == 2  # fitted vs measured (four IMUs), joint angles vs Winter (the unfitted cycle does not walk)
    for f in seen:
        assert f["ok"] and f["nw"] >= 800, f  # decoded, at full resolution
        assert f["w"] >= 800 and f["h"] >= 250, f  # laid out at a readable size
        assert _looks_like_a_plot(f), f
        assert len(f["alt"]) > 60 and f["alt"] != "figure"


def test_the_check_fails_when_the_figures_do_not_render(report, tmp_path):
    """The same page with its images broken: the pixels in their place are no plot (the test above
    can fail for the right reason)."""
    text = report.read_text()
    broken = tmp_path / "broken.html"
    broken.write_text(re.sub(r'src="data:image/png;base64,[^"]+"', 'src="data:image/png;base64,AAAA" '
                             'style="width:900px;height:300px"', text))
    for f in _figures_seen(broken, tmp_path):
        assert not f["ok"] and f["green"] == 0 and not _looks_like_a_plot(f), f


def test_pdf_pages_hold_the_text_and_the_figures(report, tmp_path):
    pypdf = pytest.importorskip("pypdf", reason="pypdf is in the [test] extra")
    pdf = tmp_path / "report.pdf"
    html_to_pdf(report, pdf)
    reader = pypdf.PdfReader(io.BytesIO(pdf.read_bytes()))
    assert 2 <= len(reader.pages) <= 12
    text = " ".join(p.extract_text() for p in reader.pages)
    flat = " ".join(unicodedata.normalize("NFKC", text).split())  # "toe-oﬀ": the PDF's ligatures as letters
    for words in ("Research use only", "not a diagnosis", "left hip angle (deg)", "Initial conditions at right toe-off",
                  "E, global error (Eq. 17)", sha256_file(SAMPLE)[:16]):
        assert words in flat, words
    images = [im for p in reader.pages for im in p.images]
    assert len(images) >= 2
    for im in images[:2]:
        a = np.asarray(im.image.convert("RGB"), dtype=int)
        assert min(a.shape[:2]) >= 250 and float(np.mean(np.any(a < 235, axis=-1))) > 0.04
    w, h = (float(v) for v in reader.pages[0].mediabox.upper_right)
    assert (w, h) == pytest.approx((595.3, 841.9), abs=2)  # A4 (the report's @page rule)


def test_report_text_is_readable(report):
    text = report.read_text()
    assert text.startswith("<!doctype html>") and "<title>ppclmp report" in text
    for words in ("left hip angle (deg)", "right knee angular velocity (deg/s)", "θ₁₁", "side 1 is the left leg",
                  "Research use only", "not a diagnosis", "95 % range", "95 % ellipsoid is the region",
                  "E, the global error (the paper's Eq. 17)", "measured by the sensors",
                  "x-axis: % of the stride from right toe-off", "x-axis: % gait cycle from right heel strike",
                  "software", "SHA-256", sha256_file(SAMPLE), "Data quality", "strides found", "CV (%)",
                  "the swing toe hit the ground before heel strike", "agreement"):
        assert words in text, words
    assert 'alt="figure"' not in text and 'alt="angles"' not in text
    assert "docs/" not in text and ".md" not in text  # no pointers at repository files
    assert "PRIOR-DOMINATED" not in text and "mostly from the" in text
    # every figure names its one x-axis origin in its title
    titles = re.findall(r"<p class='figtitle'><strong>(.*?)</strong>", text)
    assert len(titles) == 2
    for title in titles:
        assert "x-axis:" in title and ("0 = right toe-off" in title or "from right toe-off" in title) != ("right heel strike" in title), title
