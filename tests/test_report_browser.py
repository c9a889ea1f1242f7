"""REPORT.html as a reader sees it: rendered from a smoke results folder in headless
Chromium (Debian's ``chromium``, installed by ``./run_tests.sh``), every <img> decoded
(naturalWidth > 0), the verdict grid present, no Markdown left in the text; the
screenshot is kept under the results folder (REPORT_screenshot.png)."""
import json
import os
import re
import shutil
import subprocess

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Debian package 'chromium' is not installed "
                                                          "(./run_tests.sh installs it)")
PROBE = """<script>window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var r = {n_img: imgs.length, undecoded: imgs.filter(function (i) { return !(i.naturalWidth > 0); })
             .map(function (i) { return i.alt; }),
           grid: document.querySelectorAll('table.grid').length,
           grid_cells: document.querySelectorAll('table.grid .cell.ok, table.grid .cell.bad, table.grid .cell.none, table.grid .cell.unres').length,
           text: document.body.innerText.slice(0, 200000)};
  var pre = document.createElement('pre'); pre.id = 'probe-result';
  pre.textContent = JSON.stringify(r); document.body.appendChild(pre);
});</script>"""


def _chromium(*args, timeout=120):
    return subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           "--virtual-time-budget=10000", *args], capture_output=True, text=True, timeout=timeout)


def test_report_html_renders_in_chromium(smoke_results):
    page = smoke_results / "REPORT.html"
    html = page.read_text()
    probe = smoke_results / ".report_probe.html"
    probe.write_text(html.replace("</body>", PROBE + "</body>"))
    res = _chromium("--dump-dom", probe.as_uri())
    probe.unlink()
    m = re.search(r"<pre id=\"probe-result\">(.*?)</pre>", res.stdout, re.S)
    assert m, f"the probe did not run: {res.stderr[-1500:]}"
    r = json.loads(m.group(1).replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", '"'))
    assert r["n_img"] > 0 and r["undecoded"] == [], r["undecoded"]
    assert r["grid"] == 1 and r["grid_cells"] > 0
    assert "**" not in r["text"] and "](" not in r["text"], "Markdown left in the HTML text"
    shot = smoke_results / "REPORT_screenshot.png"
    res = _chromium(f"--screenshot={shot}", "--window-size=1280,2400", page.as_uri())
    assert shot.exists() and shot.stat().st_size > 10000, res.stderr[-1500:]
