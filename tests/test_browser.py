"""Every page of the built book, rendered in headless Chromium with the network cut off.

The pages are served by a local ``http.server`` on 127.0.0.1; Chromium resolves every
other host name to nothing (``--host-resolver-rules``), so a page that needed a CDN
would lose its math or styles here.  For each page: MathJax has typeset every math
node (``mjx-container``, no ``merror``), no raw TeX delimiters are left in the visible
text, every image has loaded (``naturalWidth > 0``), every resource came from
127.0.0.1, and the console shows no errors.  Screenshots go to ``_build/screenshots/``.

Nothing may be cut off or unreadable, at 1280 px and at a phone's 390 px (the same page load,
the viewport narrowed under it): no element of the article overflows its box or sticks out of
the column (clipped math, tables, equations spilling over the sidebar), no display equation is
wider than its box unless that box scrolls, no page scrolls sideways as a whole, and at 1280 px
no table needs a scroll bar and no display equation is wider than the column (``wide-math``);
no DOI link has a doubled ``https://doi.org/`` prefix; every animation player
(``plotting.animation``, ``figure.ff-animation``) has drawn its flyers from its embedded data, and
pressing play advances its frame, offline and without console errors; the prose shows no ASCII math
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
    drv.set_page_load_timeout(180)   # the API page (1.8 MB, MathJax) took 60 s on a loaded 2-core machine
    drv.set_script_timeout(180)
    # the client waits longer for chromedriver's answer than the page may take (Selenium's own default is
    # 120 s, less than the page-load allowance: a loaded machine timed the API page out in the client)
    drv.command_executor.client_config.timeout = 240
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
const article = document.querySelector('article') || main;
return {
  doi_links: Array.from(document.querySelectorAll('a[href*="doi.org/"]')).map(a => a.href),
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


# Nothing sticks out, at the width the script runs at (the driver's window: 1280 px, then 390 px).
# * "overflow": an element of the article whose content is wider than its box and clipped (overflow
#   hidden), or that sticks out of the article's column, to the right or (over the sidebar) to the
#   left; at 1280 px (``LAYOUT`` called with ``true``) also a table or output that has to scroll
#   sideways to be read.  What lies inside a box that scrolls can be reached and is not checked;
#   code listings scroll by design.
# * "equation": a display equation (MathJax's mjx-container, or Sphinx's div.math) wider than its
#   container that does not scroll (overflow-x visible or hidden), or whose box sticks out of its
#   container's (e.g. the theme's row-reverse flex box pushing a wide equation out to the left).
# * "page": the page scrolls sideways as a whole (document scrollWidth > window.innerWidth), with
#   the innermost elements that reach past the right edge of the window.
# * "wide-math": display equations that scroll at this width (wider than the column); reported,
#   not a fault of the page at 390 px; at 1280 px it is a rule of its own (recorded faults allowed).
LAYOUT = r"""
const STRICT = arguments[0] === true;
const W = window.innerWidth;
const article = document.querySelector('article') || document.querySelector('main') || document.body;
const ar = article.getBoundingClientRect();
const left = ar.left - 1, right = ar.right + 1;
const name = el => el.tagName.toLowerCase() + (el.className && el.className.baseVal === undefined && String(el.className).trim() ?
  '.' + String(el.className).trim().split(/\s+/).slice(0, 3).join('.') : '');
const text = el => (el.textContent || '').trim().replace(/\s+/g, ' ').slice(0, 60);
const scrolls = cs => cs.overflowX === 'auto' || cs.overflowX === 'scroll';
const EQ = 'mjx-container[display="true"], div.math';
const overflowing = [], equations = [], wide = [];
const SKIP = 'pre, .cell_input, .highlight, mjx-assistive-mml, script, style';
// depth-first through the article; inside a box that scrolls sideways nothing can be out of reach
const visit = (el, inScroller) => {
  if (el.matches(SKIP)) return;
  const r = el.getBoundingClientRect();
  const cs = getComputedStyle(el);
  if (cs.display === 'none' || cs.position === 'fixed') return;
  const shown = r.width > 0 || r.height > 0;
  const wider = el.scrollWidth > el.clientWidth + 1;
  const isEq = el.matches(EQ);
  if (shown && !inScroller) {
    const clipped = wider && cs.overflowX !== 'visible' && !scrolls(cs);
    const outside = r.right > right || r.left < left;
    // at the desktop width (STRICT) a table or output that scrolls is a fault too: it should fit
    const scrolled = STRICT && wider && scrolls(cs) && !isEq && !el.matches('div.math');
    if (clipped || outside || scrolled)
      overflowing.push(`${name(el)}: ${text(el)} [${el.scrollWidth}>${el.clientWidth}, overflow-x ${cs.overflowX}, ` +
                       `${Math.round(r.left)}..${Math.round(r.right)} of ${Math.round(left)}..${Math.round(right)}]`);
  }
  if (isEq && shown) {
    const box = el.parentElement.getBoundingClientRect();
    if ((wider && !scrolls(cs)) || r.left < box.left - 1 || r.right > box.right + 1)
      equations.push(`${name(el)}: ${text(el)} [${el.scrollWidth}>${el.clientWidth}, overflow-x ${cs.overflowX}, ` +
                     `${Math.round(r.left)}..${Math.round(r.right)} in ${Math.round(box.left)}..${Math.round(box.right)}]`);
    else if (wider && el.matches('mjx-container'))
      wide.push(`${text(el).slice(0, 40)} [${el.scrollWidth}>${el.clientWidth}]`);
  }
  if (el.matches('mjx-container')) return;       // MathJax's own layout boxes
  for (const c of el.children) visit(c, inScroller || scrolls(cs));
};
for (const c of article.children) visit(c, false);
// what makes the page scroll sideways: the innermost elements reaching past the window's right edge
// (the contents of a box that clips or scrolls, and fixed panels such as closed drawers, cannot)
const page = [];
const walk = el => {
  let inner = false;
  for (const c of el.children) {
    const cs = getComputedStyle(c);
    if (cs.display === 'none' || cs.position === 'fixed' || c.closest('mjx-assistive-mml')) continue;
    const hit = cs.overflowX === 'visible' ? walk(c) : false;
    const r = c.getBoundingClientRect();
    if (r.right > W + 1 && !hit && page.length < 6)
      page.push(`${name(c)}: ${text(c)} [right ${Math.round(r.right)} > ${W}]`);
    inner = inner || hit || r.right > W + 1;
  }
  return inner;
};
const sw = document.documentElement.scrollWidth;
if (sw > W + 1) { walk(document.body); page.unshift(`page ${sw} px wide in a ${W} px window`); }
return {width: W, overflow: overflowing, equation: equations, page: page, wide: wide};
"""
NARROW = (390, 900)     # a phone, portrait (CSS px)
WIDE = (1280, 1600)

def _screenshot(drv, path: Path, height: int):
    """Full-page PNG: the window is made as tall as the page (headless), then restored."""
    drv.set_window_size(1280, min(max(height, 800), 16000))
    drv.execute_script("window.scrollTo(0, 0)")
    drv.save_screenshot(str(path))
    drv.set_window_size(1280, 1600)


def _at_phone_width(drv, shot: str | None = None):
    """LAYOUT of the loaded page in a viewport as wide as a phone's (NARROW), then back to WIDE.

    The page is not loaded again: the viewport changes under it (Chrome's device-metrics override)
    and the browser lays it out anew, so each page costs one load for both widths.
    """
    w, h = NARROW
    drv.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                        {"width": w, "height": h, "deviceScaleFactor": 1, "mobile": False})
    try:
        drv.execute_async_script("const done = arguments[arguments.length - 1];"
                                 "requestAnimationFrame(() => requestAnimationFrame(() => done(true)));")
        found = drv.execute_script(LAYOUT)
        if shot:
            SHOTS.mkdir(parents=True, exist_ok=True)
            drv.execute_script("window.scrollTo(0, 0)")
            drv.save_screenshot(str(SHOTS / f"{shot}-{w}.png"))
        return found
    finally:
        drv.execute_cdp_cmd("Emulation.clearDeviceMetricsOverride", {})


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


def test_log_axis_tick_labels_never_overlap():
    """The book's log axes (plotting.style.apply_style) label minor ticks only where the labels have
    room: short axes spanning less than a decade, or a little more, give no "3×10⁻²4×10⁻²"."""
    import matplotlib.pyplot as plt
    import numpy as np

    from flapping_formations.plotting import style
    style.apply_style()
    spans = [(0.02, 0.09), (0.02, 0.2), (0.3, 0.7), (1e-3, 1e2), (0.05, 0.5), (2.0, 9.0), (0.011, 0.05), (1.5, 40.0)]
    for width in (6.0, 10.0):
        fig, axes = plt.subplots(2, 4, figsize=(width, 4.0))
        for ax, (a, b) in zip(axes.flat, spans):
            x = np.geomspace(a, b, 20)
            ax.loglog(x, x)
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in axes.flat:
            for axis in (ax.xaxis, ax.yaxis):
                lo, hi = sorted(axis.get_view_interval())
                n_major = len(axis.get_majorticklocs())
                ticks = axis.get_major_ticks()[:n_major] + axis.get_minor_ticks()[:len(axis.get_minorticklocs())]
                boxes = sorted(((t.get_loc(), t.label1.get_window_extent(renderer)) for t in ticks
                                if t.label1.get_visible() and t.label1.get_text() and lo <= t.get_loc() <= hi),
                               key=lambda lb: lb[0])
                where = f"{width} in wide, {axis.axis_name} axis {lo:g}..{hi:g}"
                clash = [(a[0], b[0]) for a, b in zip(boxes, boxes[1:]) if a[1].overlaps(b[1])]
                assert not clash, f"{where}: labels overlap at {clash}"
                assert boxes, f"{where}: no tick label"
                if width == 10.0 and hi / lo > 4:
                    assert len(boxes) >= 2, f"{where}: fewer than two labels"
        plt.close(fig)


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


# Every animation player on the page: drawn from its data (its script ran, one marker per flyer), and
# pressing play advances the frame; returns one line per player that fails, with the reason.
PLAY = r"""
const done = arguments[arguments.length - 1];
const players = Array.from(document.querySelectorAll('figure.ff-animation'));
const faults = [];
const start = players.map(p => {
  const n = Number(p.dataset.flyers), dots = p.querySelectorAll('svg circle').length;
  const btn = p.querySelector('button.ff-play');
  if (p.dataset.ready !== '1') faults.push(`${p.id}: its script did not run (no data-ready)`);
  else if (dots < n) faults.push(`${p.id}: ${dots} markers for ${n} flyers`);
  if (!btn) { faults.push(`${p.id}: no play button`); return null; }
  const f0 = Number(p.dataset.frame);
  btn.click();
  return f0;
});
setTimeout(() => {
  players.forEach((p, i) => {
    const f1 = Number(p.dataset.frame);
    if (start[i] !== null && !(f1 > start[i])) faults.push(`${p.id}: frame ${start[i]} -> ${f1} after play`);
    const btn = p.querySelector('button.ff-play');
    if (btn && btn.textContent === 'Pause') btn.click();        // leave it paused
  });
  done({count: players.length, faults: faults});
}, 1200);
"""


def test_animation_player_plays_offline(driver, tmp_path):
    """The player alone (no book needed), from a file with the network cut off: it draws one marker per flyer
    from its embedded data, play advances the frame, the slider moves it, and the console stays clean."""
    import numpy as np

    from flapping_formations.plotting import animation
    t = np.linspace(0, 4, 81)
    x = 1.3 * t[None] - 0.6 * np.arange(5)[:, None] + 0.01 * np.sin(2 * np.pi * t)[None] * np.arange(5)[:, None]
    v = np.cos(2 * np.pi * t)[None] * np.ones((5, 1))
    line = animation.formation_animation(t, x, v, 0.6, title="a test line", play_seconds=2)
    ring = animation.formation_animation(t, x, v, 0.6, circumference=3.0, title="a test ring")
    page = tmp_path / "player.html"
    page.write_text(f"<!DOCTYPE html><html><body><main><article>{line.html}{ring.html}</article></main></body></html>")
    driver.get_log("browser")
    driver.get(page.as_uri())
    found = driver.execute_async_script(PLAY)
    assert found["count"] == 2 and not found["faults"], found
    moved = driver.execute_script("""const p = document.querySelector('figure.ff-animation');
        const s = p.querySelector('input.ff-slider'); s.value = '40'; s.dispatchEvent(new Event('input'));
        return [p.dataset.frame, p.querySelector('.ff-time').textContent];""")
    assert moved == ["40", "t = 2.00"]
    errors = [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors


# Layout faults measured on the quick book and not yet mended, page -> rules (none since 2026-12-24:
# the errata's printed forms are broken over aligned rows by errata.prose.broken, the API page's
# docstring equations by hand, passive-chains' branch table has a column per lattice, and numbers
# and claims' evidence go through figures.number and rendered maths).  A fault found later is
# recorded here with the date it was measured, and mended at its cause.
KNOWN_LAYOUT_FAULTS: dict[str, set[str]] = {}


@pytest.mark.parametrize("page", PAGES)
def test_page_renders_offline(server, driver, quick_book, page):
    if not (quick_book.html / f"{page}.html").exists():
        pytest.fail(f"{page}.html was not built")
    driver.get_log("browser")  # drop messages from the previous page
    driver.get(f"{server}/{page}.html")
    assert driver.execute_async_script(WAIT_MATHJAX) is True, "MathJax did not load (served locally?)"
    info = driver.execute_script(INSPECT)
    wide = driver.execute_script(LAYOUT, True)
    narrow = _at_phone_width(driver, page if os.environ.get("FLAPPING_SCREENSHOTS") else None)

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

    assert wide["width"] == WIDE[0] and narrow["width"] == NARROW[0], (wide["width"], narrow["width"])
    layout = {
        "overflow": [f"{at['width']} px: {o}" for at in (wide, narrow) for o in at["overflow"]][:6],
        "equation": [f"{at['width']} px: {o}" for at in (wide, narrow) for o in at["equation"]][:6],
        "page": [f"{at['width']} px: {o}" for at in (wide, narrow) for o in at["page"]][:6],
        "wide-math": wide["wide"][:6],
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
    n_fig = len(figindex.published_labels(source))
    assert len(info["images"]) >= n_fig, f"{page}: {len(info['images'])} images for {n_fig} saved figures"

    doubled = [u for u in info["doi_links"] if u.count("doi.org/") > 1 or "doi.org/http" in u]
    assert not doubled, f"{page}: DOI links with a doubled resolver prefix: {doubled[:3]}"

    played = driver.execute_async_script(PLAY)
    assert not played["faults"], f"{page}: animations that did not load or play: {played['faults'][:3]}"
    if "animation." in source:      # a chapter that makes a player shows it (its data and script in the page)
        assert played["count"] >= source.count("animation.chain_animation(") + source.count("animation.run_animation("), \
            f"{page}: {played['count']} animation players for the chapter's calls"

    foreign = [r for r in info["resources"] if not r.startswith(server)]
    assert not foreign, f"{page}: resources from other hosts: {foreign}"
    errors = [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE" and "favicon" not in
              e["message"] and any(k in e["message"] for k in ("Uncaught", "Failed to load", "net::", "MathJax"))]
    assert not errors, f"{page}: console errors: {errors[:5]}"
