"""Check a report's index.html in a real headless Chromium, as a reader would open it.

    python benchmarks/report_browser_check.py REPORT_DIR [--screenshots]

At a desktop window (1400 x 900) and a phone's screen (390 x 844, emulated as a mobile device,
so that the page's viewport tag decides its layout), each with WebGL on and off, it checks:

- the page does not scroll sideways and no visible element sticks out of the screen (tables
  inside their own scrolling box are allowed to be wider);
- every interactive front is drawn (its points are in the page), also without WebGL;
- the console shows no error, and the page makes no network request (only files beside it);
- with videos: a play link of a videos table plays its video in the page's player, and a click
  on a point without a video clears the player again;

With ``--screenshots`` it keeps a full-page screenshot of each case in ``REPORT_DIR/checks/``.
Needs Chromium and chromedriver (Debian: ``apt-get install chromium chromium-driver``) and
selenium. Exit status 0 when every check passes, 1 otherwise (each failure printed).
"""

from __future__ import annotations

import argparse
import base64
import json
import shutil
import sys
import time
from pathlib import Path

CASES = (
    ("desktop", 1400, 900, False),
    ("phone", 390, 844, True),
)
CHROMIUM = ("chromium", "chromium-browser", "google-chrome")
CHROMEDRIVER = ("chromedriver",)

# Visible elements whose box leaves the screen, outside boxes that scroll on their own.
_CUT_OFF = """
const width = document.documentElement.clientWidth;
const out = [];
function scrolls(el) {
  for (let p = el.parentElement; p; p = p.parentElement) {
    const s = getComputedStyle(p);
    if (s.overflowX === 'auto' || s.overflowX === 'scroll' || s.overflowX === 'hidden') {
      return true;
    }
  }
  return false;
}
for (const el of document.querySelectorAll('body *')) {
  const r = el.getBoundingClientRect();
  if (r.width === 0 || r.height === 0) { continue; }
  const s = getComputedStyle(el);
  if (s.visibility === 'hidden' || s.display === 'none' || s.opacity === '0') { continue; }
  if (el.closest('defs, clipPath, .hoverlayer, #js-plotly-tester')) { continue; }
  if ((r.right > width + 1 || r.left < -1) && !scrolls(el)) {
    out.push(el.tagName.toLowerCase() + (el.id ? '#' + el.id : '') +
             (el.getAttribute('class') ? '.' + el.getAttribute('class').split(' ')[0] : '') +
             ' [' + Math.round(r.left) + ', ' + Math.round(r.right) + ']');
  }
}
return out.slice(0, 20);
"""

_FRONTS = """
return Array.from(document.querySelectorAll('.plotly-graph-div')).map(function (div) {
  return {id: div.id, points: div.querySelectorAll('.scatterlayer .point').length,
          webgl_box: /WebGL is not supported/.test(div.textContent),
          legend: div.querySelectorAll('.legend .traces').length};
});
"""


# Play the first video of the page from its table's link, then click (as plotly reports a click)
# a point of the same plot that has no video; say what the player showed after each step.
_PLAYER = """
const link = document.querySelector('details a[onclick]');
if (!link) { return null; }
const key = link.getAttribute('onclick').match(/omopsoPlay\\("([^"]+)"/)[1];
link.click();
const video = document.getElementById('video-' + key);
const caption = document.getElementById('caption-' + key);
const played = {shown: video.style.display, src: video.getAttribute('src') || '',
                caption: caption.textContent};
const plot = document.getElementById('front-' + key);
let cleared = null;
plot.data.forEach(function (trace) {
  if (cleared || !trace.customdata) { return; }
  const i = trace.customdata.findIndex(function (row) { return !row[4]; });
  if (i < 0) { return; }
  plot.emit('plotly_click', {points: [{data: trace, pointNumber: i}]});
  cleared = {shown: video.style.display, src: video.getAttribute('src') || '',
             caption: caption.textContent, empty: caption.getAttribute('data-empty')};
});
return {played: played, cleared: cleared};
"""


def find(names: tuple[str, ...]) -> str | None:
    """The first of ``names`` on the PATH."""
    return next((p for p in map(shutil.which, names) if p), None)


def missing_reason() -> str | None:
    """Why the check cannot run here (None: it can)."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed"
    if find(CHROMIUM) is None:
        return "no Chromium on the PATH (apt-get install chromium)"
    if find(CHROMEDRIVER) is None:
        return "no chromedriver on the PATH (apt-get install chromium-driver)"
    return None


def _driver(width: int, height: int, mobile: bool, webgl: bool):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = find(CHROMIUM)
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--mute-audio"):
        options.add_argument(flag)
    options.add_argument(f"--window-size={width},{height}")
    if not webgl:
        options.add_argument("--disable-webgl")
        options.add_argument("--disable-3d-apis")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(find(CHROMEDRIVER)))
    driver.execute_cdp_cmd("Network.enable", {})
    driver.execute_cdp_cmd(
        "Emulation.setDeviceMetricsOverride",
        {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": mobile},
    )
    return driver


def _wait_for_fronts(driver, expected: int, timeout: float = 30.0) -> list[dict]:
    fronts: list[dict] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        fronts = driver.execute_script(_FRONTS)
        if len(fronts) >= expected and all(f["points"] > 0 for f in fronts):
            break
        time.sleep(0.25)
    return fronts


def _screenshot(driver, path: Path) -> None:
    metrics = driver.execute_cdp_cmd("Page.getLayoutMetrics", {})
    size = metrics.get("cssContentSize") or metrics["contentSize"]
    shot = driver.execute_cdp_cmd(
        "Page.captureScreenshot",
        {
            "format": "png",
            "captureBeyondViewport": True,
            "clip": {"x": 0, "y": 0, "width": size["width"], "height": size["height"], "scale": 1},
        },
    )
    path.write_bytes(base64.b64decode(shot["data"]))


def check_case(
    page: Path, name: str, width: int, height: int, mobile: bool, webgl: bool, shots: Path | None
) -> list[str]:
    """Every failure of one case, as lines (empty: it passes)."""
    label = f"{name} {width}x{height}, WebGL {'on' if webgl else 'off'}"
    expected = page.read_text(encoding="utf-8").count('class="plotly-graph-div"')
    driver = _driver(width, height, mobile, webgl)
    failures = []
    try:
        driver.get(page.resolve().as_uri())
        fronts = _wait_for_fronts(driver, expected)
        time.sleep(0.5)  # let plotly's responsive relayout settle
        if len(fronts) != expected:
            failures.append(f"{label}: {len(fronts)} interactive fronts drawn of {expected}")
        for front in fronts:
            if front["points"] == 0 or front["webgl_box"]:
                failures.append(f"{label}: {front['id']} shows no points")
        inner = driver.execute_script("return window.innerWidth")
        scroll = driver.execute_script("return document.documentElement.scrollWidth")
        if scroll > inner:
            failures.append(f"{label}: the page scrolls sideways ({scroll} px for {inner} px)")
        failures += [f"{label}: cut off: {e}" for e in driver.execute_script(_CUT_OFF)]
        player = driver.execute_script(_PLAYER)
        if player is not None:
            played, cleared = player["played"], player["cleared"]
            if played["shown"] != "block" or not played["src"].endswith(".mp4"):
                failures.append(f"{label}: a video table's play link does not play: {played}")
            if cleared is not None and (
                cleared["shown"] != "none"
                or cleared["src"]
                or cleared["caption"] != cleared["empty"]
            ):
                failures.append(f"{label}: a point without a video leaves the player: {cleared}")
        for entry in driver.get_log("browser"):
            if entry["level"] == "SEVERE":
                failures.append(f"{label}: console error: {entry['message']}")
        for entry in driver.get_log("performance"):
            message = json.loads(entry["message"])["message"]
            if message.get("method") == "Network.requestWillBeSent":
                url = message["params"]["request"]["url"]
                if not url.startswith(("file:", "data:", "blob:")):
                    failures.append(f"{label}: network request {url}")
        if shots is not None:
            shots.mkdir(parents=True, exist_ok=True)
            _screenshot(driver, shots / f"{name}-{width}-webgl-{'on' if webgl else 'off'}.png")
    finally:
        driver.quit()
    return failures


def check_report(report_dir: str | Path, screenshots: bool = False) -> list[str]:
    """Every failure over every case (empty: the page passes)."""
    report_dir = Path(report_dir)
    page = report_dir / "index.html"
    shots = report_dir / "checks" if screenshots else None
    failures = []
    for name, width, height, mobile in CASES:
        for webgl in (True, False):
            failures += check_case(page, name, width, height, mobile, webgl, shots)
    return failures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("report_dir", help="a report folder (holding index.html)")
    parser.add_argument(
        "--screenshots", action="store_true", help="keep screenshots in REPORT_DIR/checks/"
    )
    args = parser.parse_args(argv)
    reason = missing_reason()
    if reason:
        print(f"cannot check in a browser: {reason}", file=sys.stderr)
        return 2
    if not (Path(args.report_dir) / "index.html").is_file():
        print(f"{args.report_dir}: no index.html", file=sys.stderr)
        return 2
    failures = check_report(args.report_dir, args.screenshots)
    for line in failures:
        print(line)
    cases = 2 * len(CASES)
    print(f"{cases} cases, {'every check passes' if not failures else f'{len(failures)} failures'}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
