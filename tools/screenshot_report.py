"""Open an aeroride HTML report in headless Chromium, save a screenshot and check it renders.

    python tools/screenshot_report.py REPORT.html [--out report.png] [--width 1280 --height 4000]

Two Chromium runs, both offline (background networking, component updates, sync and QUIC off, a
throw-away profile): one saves the PNG screenshot; the other loads a copy of the page with a
small script appended that counts the images that failed to decode (``naturalWidth == 0``) and
dumps the DOM, from which the count is read. Exit status 0 when every image rendered, 1 when some
did not, 2 when Chromium is missing or fails. Chromium is Debian's ``chromium`` package
(``apt-get install chromium``); the test suite skips the check when it is absent.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "chrome")
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)

_PROBE = """
<script>
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var broken = imgs.filter(function (i) { return !i.complete || i.naturalWidth === 0; });
  var out = document.createElement("pre");
  out.id = "aeroride-probe";
  out.textContent = "images=" + imgs.length + " broken=" + broken.length;
  document.body.appendChild(out);
});
</script>
"""
_RESULT = re.compile(r"images=(\d+) broken=(\d+)")


def find_chromium() -> str | None:
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


def _run(exe: str, args: list[str], timeout: float) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="aeroride-chromium-") as profile:
        return subprocess.run(
            [exe, *FLAGS, f"--user-data-dir={profile}", *args],
            capture_output=True,
            text=True,
            timeout=timeout,
        )


def screenshot(
    html: Path, png: Path, *, width: int = 1280, height: int = 4000, timeout: float = 90.0
) -> Path:
    """Save a PNG screenshot of ``html`` (a file) in headless Chromium."""
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("chromium not found (apt-get install chromium)")
    png = Path(png).absolute()
    png.unlink(missing_ok=True)
    proc = _run(
        exe,
        [f"--screenshot={png}", f"--window-size={width},{height}", Path(html).absolute().as_uri()],
        timeout,
    )
    if not png.is_file():
        raise RuntimeError(f"chromium wrote no screenshot: {proc.stderr.strip()[-500:]}")
    return png


def count_images(html: Path, *, timeout: float = 90.0) -> tuple[int, int]:
    """(images, broken images) of the page once loaded, in headless Chromium."""
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("chromium not found (apt-get install chromium)")
    text = Path(html).read_text(encoding="utf-8")
    probed = text.replace("</body>", _PROBE + "</body>", 1)
    with tempfile.TemporaryDirectory(prefix="aeroride-probe-") as d:
        copy = Path(d) / "probe.html"  # same directory layout does not matter: all embedded
        copy.write_text(probed, encoding="utf-8")
        proc = _run(exe, ["--virtual-time-budget=10000", "--dump-dom", copy.as_uri()], timeout)
    m = _RESULT.search(proc.stdout)
    if m is None:
        raise RuntimeError(f"chromium did not run the page's probe: {proc.stderr.strip()[-500:]}")
    return int(m[1]), int(m[2])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("html", type=Path, help="the report.html to open")
    p.add_argument("--out", type=Path, default=None, help="screenshot PNG (default: next to it)")
    p.add_argument("--width", type=int, default=1280)
    p.add_argument("--height", type=int, default=4000)
    args = p.parse_args(argv)
    if not args.html.is_file():
        print(f"screenshot_report: {args.html}: no such file", file=sys.stderr)
        return 2
    out = args.out or args.html.with_name(args.html.stem + "-screenshot.png")
    try:
        png = screenshot(args.html, out, width=args.width, height=args.height)
        images, broken = count_images(args.html)
    except (FileNotFoundError, RuntimeError, subprocess.TimeoutExpired) as e:
        print(f"screenshot_report: {e}", file=sys.stderr)
        return 2
    print(f"screenshot: {png}")
    print(f"images: {images}, broken: {broken}")
    return 0 if broken == 0 and images > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
