"""Every page of the built book, rendered in headless Chromium with the network cut off.

The pages are served by a local ``http.server`` on 127.0.0.1; Chromium resolves every
other host name to nothing (``--host-resolver-rules``), so a page that needed a CDN
would lose its math or styles here.  For each page: MathJax has typeset every math
node (``mjx-container``, no ``merror``), no raw TeX delimiters are left in the visible
text, every image has loaded (``naturalWidth > 0``), every resource came from
127.0.0.1, and the console shows no errors.  Screenshots go to ``_build/screenshots/``.

Nothing may be cut off or unreadable: no element of the article overflows its box (clipped
or scrolled math, tables, equations wider than the column), the prose shows no ASCII math
(``pi*rho``, ``**``, ``Abs(``) and no e-notation numbers (``1e+03``), and every figure's
smallest text is at least 9 CSS px as displayed at the column width (its smallest font size
in points, recorded in the PNG by ``figures.save_figure``, times the PNG's pixels per point,
times displayed width over pixel width).

Needs the Debian packages chromium and chromium-driver (``make browser`` installs
them; ``make test`` runs it first).
"""

import functools
import os
import http.server
import re
import shutil
import sys
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "book" / "_tools"))
import figindex  # noqa: E402

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
SHOTS = ROOT / "_build" / "screenshots"
PAGES = figindex.toc_chapters(Path(os.environ.get("FLAPPING_BOOK_ROOT") or ROOT))

# raw TeX left in the visible text (outside code): display/inline delimiters, or $ before TeX
RAW_TEX = re.compile(r"\$\$|\\\(|\\\)|\\\[|\\\]|\$\\[A-Za-z]|\$[A-Za-z_^{]\S*\$|\\frac|\\gamma|\\mathrm")


# a Markdown table that did not render (e.g. a "|" inside $...$ in a cell splits it): its rule row shows
RAW_TABLE = re.compile(r"\|\s*(?:-{3,}|—+|–+)\s*\|")

# computer notation instead of mathematics in the prose (outside code and typeset math)
ASCII_MATH = re.compile(r"\w\*\*?[\w(]|\)\*\*|\b(?:Abs|sqrt|exp|cos|sin|log)\(|\w\^[\w({]|"
                        r"(?<![\w-])(?:rho|mu|gamma|chi|sigma|tau|pi|beta|epsilon)(?![\w-])")   # not inside a key like gamma-groups
# a number in e-notation (1e+03, 2.5e-07) in the prose
E_NOTATION = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?[eE][-+]?\d+\b")
MIN_FIGURE_TEXT_PX = 9.0


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def server(quick_book):
    assert quick_book.proc.returncode == 0, quick_book.log[-3000:]
    handler = functools.partial(_Quiet, directory=str(quick_book.html))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    assert Path(CHROMIUM).exists() and Path(CHROMEDRIVER).exists(), \
        "headless Chromium missing: run `make browser` (installs the Debian packages chromium, chromium-driver)"
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-dev-shm-usage", "--window-size=1280,1600", "--hide-scrollbars",
                 f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}",
                 # offline: every host except the local server resolves to nothing
                 "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    drv = webdriver.Chrome(options=opts, service=Service(CHROMEDRIVER))
    drv.set_page_load_timeout(60)
    drv.set_script_timeout(60)
    yield drv
    drv.quit()


WAIT_MATHJAX = """
const done = arguments[arguments.length - 1];
const finish = () => done(true);
if (!window.MathJax) { done(document.querySelector('.math') ? false : true); return; }  // no math: no MathJax
(MathJax.startup && MathJax.startup.promise ? MathJax.startup.promise : Promise.resolve())
    .then(() => document.fonts ? document.fonts.ready : null).then(finish).catch(e => done(String(e)));
"""

INSPECT = """
const main = document.querySelector('main') || document.body;
const maths = Array.from(main.querySelectorAll('.math'));
const clone = main.cloneNode(true);
// code, typeset math, signatures, and the parameter names of docstring field lists (identifiers, not prose)
clone.querySelectorAll('pre, code, script, style, mjx-container, mjx-assistive-mml, .MathJax, dt.sig, ' +
                       'dl.field-list li > p > strong:first-child, dl.field-list dd > p > strong:first-child').forEach(e => e.remove());
const imgs = Array.from(document.images);
// elements whose content is wider than their box (clipped, or hidden behind a scroll bar), or
// that stick out of the article's column; code listings (pre) scroll by design and are skipped
const article = document.querySelector('article') || main;
const right = article.getBoundingClientRect().right + 1;
const overflowing = [];
for (const el of article.querySelectorAll('*')) {
  if (el.closest('pre, .cell_input, .highlight, mjx-assistive-mml, script, style')) continue;
  if (el.parentElement && el.parentElement.closest('mjx-container')) continue;  // MathJax's own layout boxes
  const r = el.getBoundingClientRect();
  if (r.width === 0 && r.height === 0) continue;
  const cs = getComputedStyle(el);
  const clips = cs.overflowX !== 'visible';
  if ((clips && el.scrollWidth > el.clientWidth + 1) || r.right > right) {
    overflowing.push(el.tagName.toLowerCase() + (el.className && el.className.baseVal === undefined ?
      '.' + String(el.className).trim().split(/\\s+/).join('.') : '') + ': ' +
      (el.textContent || '').trim().slice(0, 70) + ` [${el.scrollWidth}>${el.clientWidth}, right ${Math.round(r.right)}>${Math.round(right)}]`);
  }
}
return {
  overflowing: overflowing,
  figures: Array.from(article.querySelectorAll('figure img')).map(i => [i.getAttribute('src'), i.naturalWidth,
                                                                       i.getBoundingClientRect().width]),
  math_nodes: maths.length,
  untypeset: maths.filter(m => !m.querySelector('mjx-container')).map(m => m.textContent.slice(0, 80)),
  mjx: document.querySelectorAll('mjx-container').length,
  merror: Array.from(document.querySelectorAll('mjx-merror')).map(e => e.textContent.slice(0, 80)),
  text: clone.innerText || clone.textContent,
  images: imgs.map(i => [i.getAttribute('src'), i.complete, i.naturalWidth]),
  resources: performance.getEntriesByType('resource').map(r => r.name),
  height: Math.ceil(document.documentElement.scrollHeight),
};
"""


def _screenshot(drv, path: Path, height: int):
    """Full-page PNG: the window is made as tall as the page (headless), then restored."""
    drv.set_window_size(1280, min(max(height, 800), 16000))
    drv.execute_script("window.scrollTo(0, 0)")
    drv.save_screenshot(str(path))
    drv.set_window_size(1280, 1600)


def _figure_text_px(page: Path, figures):
    """(src, smallest text in CSS px as displayed) for each figure image carrying figure metadata."""
    import json

    from PIL import Image
    out = []
    for src, natural, shown in figures:
        path = (page.parent / src).resolve()
        if not path.exists() or not natural:
            continue
        info = Image.open(path).info
        meta = json.loads(info.get("Description", "{}") or "{}")
        if "min_font_pt" not in meta:
            continue
        px_per_pt = natural / (meta["width_in"] * 72.0)   # PNG pixels per point
        out.append((src, meta["min_font_pt"] * px_per_pt * shown / natural))
    return out


def test_figure_text_rule_measures_displayed_size(tmp_path):
    """The legibility rule from known numbers: 9.5 pt at 160 dpi in a 10-inch figure shown 800 px wide."""
    import json

    from PIL import Image
    Image.new("RGB", (1600, 100)).save(tmp_path / "f.png", pnginfo=_pnginfo(json.dumps(
        {"min_font_pt": 9.5, "width_in": 10.0})))
    ((_, px),) = _figure_text_px(tmp_path / "page.html", [["f.png", 1600, 800.0]])
    assert px == pytest.approx(9.5 / 72 * 160 * 0.5)   # 10.56 px: legible; at 600 px wide it is 7.9 px
    ((_, px),) = _figure_text_px(tmp_path / "page.html", [["f.png", 1600, 600.0]])
    assert px < MIN_FIGURE_TEXT_PX


def _pnginfo(text):
    from PIL.PngImagePlugin import PngInfo
    info = PngInfo()
    info.add_text("Description", text)
    return info


def test_prose_rules_catch_ascii_math_and_e_notation():
    assert ASCII_MATH.search("the group pi*rho*A*f*c/mu") and ASCII_MATH.search("Abs(cos(2*pi*t))**(2/3)")
    assert ASCII_MATH.search("density in g/cm^3") and ASCII_MATH.search("with rho the density")
    assert not ASCII_MATH.search("the gap d = 0.6, flyer n = 2; 3 × 4; a *stressed* word")
    assert E_NOTATION.search("error 1e+03 here") and E_NOTATION.search("at 2.5e-07.")
    assert not E_NOTATION.search("figure 5e, version 3.2, 10^3, 1e") and not E_NOTATION.search("hash a1e3b")


# Layout faults measured on the quick book of 2026-12-16 and not yet mended (see the README).
KNOWN_LAYOUT_FAULTS: dict[str, set[str]] = {}


@pytest.mark.parametrize("page", PAGES)
def test_page_renders_offline(server, driver, quick_book, page):
    if not (quick_book.html / f"{page}.html").exists():
        pytest.fail(f"{page}.html was not built")
    driver.get_log("browser")  # drop messages from the previous page
    driver.get(f"{server}/{page}.html")
    assert driver.execute_async_script(WAIT_MATHJAX) is True, "MathJax did not load (served locally?)"
    info = driver.execute_script(INSPECT)

    if os.environ.get("FLAPPING_SCREENSHOTS"):     # full-page screenshots on request (they cost seconds a page)
        SHOTS.mkdir(parents=True, exist_ok=True)
        _screenshot(driver, SHOTS / f"{page}.png", info["height"])

    source = (quick_book.root / "book" / f"{page}.md").read_text()
    if "$" in source or info["math_nodes"]:
        assert info["math_nodes"] > 0 and info["mjx"] > 0, f"{page}: no typeset math (mjx-container)"
    assert not info["untypeset"], f"{page}: math left untypeset: {info['untypeset'][:5]}"
    assert not info["merror"], f"{page}: TeX errors in MathJax output: {info['merror'][:5]}"
    raw = [info["text"][max(0, m.start() - 60):m.end() + 20].replace("\n", " ") for m in RAW_TEX.finditer(info["text"])]
    assert not raw, f"{page}: raw TeX in the visible text: {raw[:5]}"
    tables = [info["text"][max(0, m.start() - 120):m.end()].replace("\n", " ") for m in RAW_TABLE.finditer(info["text"])]
    assert not tables, (f"{page}: Markdown table shown as text (escape '|' inside math as \\| or use \\lvert "
                        f"\\rvert): {tables[:3]}")

    layout = {
        "overflow": [str(o) for o in info["overflowing"][:6]],
        "ascii-math": [info["text"][max(0, m.start() - 50):m.end() + 20].replace("\n", " ")
                       for m in ASCII_MATH.finditer(info["text"])][:5],
        "e-notation": [info["text"][max(0, m.start() - 50):m.end() + 10].replace("\n", " ")
                       for m in E_NOTATION.finditer(info["text"])][:5],
        "figure-text": [f"{src}: {px:.1f} px" for src, px in _figure_text_px(quick_book.html / page, info["figures"])
                        if px < MIN_FIGURE_TEXT_PX],
    }
    # Each rule must hold on every page, except the faults recorded in KNOWN_LAYOUT_FAULTS (open
    # work of the "book reads like a paper" issue); a recorded fault that has gone away fails too,
    # so the list can only shrink.
    known = KNOWN_LAYOUT_FAULTS.get(page, set())
    unexpected = {rule: found for rule, found in layout.items() if found and rule not in known}
    fixed = sorted(rule for rule in known if not layout[rule])
    assert not unexpected, f"{page}: layout rules broken: {unexpected}"
    assert not fixed, f"{page}: recorded layout faults now fixed, remove them from KNOWN_LAYOUT_FAULTS: {fixed}"

    broken = [src for src, complete, width in info["images"] if not (complete and width > 0)]
    assert not broken, f"{page}: images that did not load: {broken}"
    n_fig = len(figindex.SAVE_FIGURE.findall(source))
    assert len(info["images"]) >= n_fig, f"{page}: {len(info['images'])} images for {n_fig} saved figures"

    foreign = [r for r in info["resources"] if not r.startswith(server)]
    assert not foreign, f"{page}: resources from other hosts: {foreign}"
    errors = [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE" and "favicon" not in
              e["message"] and any(k in e["message"] for k in ("Uncaught", "Failed to load", "net::", "MathJax"))]
    assert not errors, f"{page}: console errors: {errors[:5]}"
