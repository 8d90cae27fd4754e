"""figures.save_figure: files, formats and metadata (the book's provenance), outside a book build."""

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from flapping_formations.plotting import figures  # noqa: E402


def _pdf_string(pdf: bytes, key: bytes):
    """The literal string value of an entry of the PDF Info dictionary (balanced parentheses, escapes)."""
    i = pdf.find(key + b" (")
    if i < 0:
        return None
    i += len(key) + 2
    out, depth = bytearray(), 1
    while i < len(pdf):
        ch = pdf[i:i + 1]
        if ch == b"\\":
            out += pdf[i + 1:i + 2]
            i += 2
            continue
        depth += {b"(": 1, b")": -1}.get(ch, 0)
        if depth == 0:
            return out.decode("latin-1")
        out += ch
        i += 1
    return None


@pytest.fixture
def out(tmp_path, monkeypatch):
    monkeypatch.setenv("FLAPPING_FORMATIONS_OUTPUT", str(tmp_path))
    monkeypatch.setenv("FLAPPING_FORMATIONS_REVISION", "abc1234")
    monkeypatch.delenv(figures.FORMATS_ENV, raising=False)
    return tmp_path


def _figure():
    figures.apply_style()
    fig, ax = plt.subplots(figsize=(4, 3))
    t = np.linspace(0, 1, 50)
    ax.plot(t, np.cos(2 * np.pi * t))
    ax.set_xlabel("$t$ (with (parentheses) and \\ backslash)")
    return fig, t


def test_png_and_pdf_carry_the_same_metadata(out):
    fig, t = _figure()
    params = {"gamma": 1.0, "d": [0.3, 0.6], "note": "a (b) c"}
    prov = figures.save_figure(fig, "demo", functions=["solve_leader"], params=params,
                               data={"t": t, "V": np.cos(2 * np.pi * t)})
    meta = json.loads(Image.open(out / "demo.png").info["Description"])
    assert meta["min_font_pt"] == pytest.approx(10.5) and meta.pop("width_in") == 4.0  # tick labels, apply_style()
    assert meta.pop("legend_overflow_px") == 0.0 and meta.pop("tick_overlap_px") == 0.0
    meta_rest = {k: v for k, v in meta.items() if k != "min_font_pt"}
    assert meta_rest == {"label": "demo", "functions": ["solve_leader"], "revision": "abc1234",
                         "parameters": {"gamma": 1.0, "d": [0.3, 0.6], "note": "a (b) c"}}
    meta["width_in"] = 4.0
    meta["legend_overflow_px"] = meta["tick_overlap_px"] = 0.0
    subject = _pdf_string((out / "demo.pdf").read_bytes(), b"/Subject")
    assert subject is not None and json.loads(subject) == meta
    assert (out / "demo.csv").read_text().startswith("# " + json.dumps(meta, sort_keys=True))
    assert "flapping_formations.solve_leader" in prov and "gamma = 1" in prov and "abc1234" in prov
    plt.close(fig)


def _published(monkeypatch, fig, label, caption, **kw):
    """The Markdown that publish() displays (captured from IPython's display)."""
    shown = []
    monkeypatch.setattr("IPython.display.display", lambda obj: shown.append(obj))
    assert figures.publish(fig, label, caption, **kw) is None
    assert len(shown) == 1
    return shown[0]._repr_mimebundle_()


def test_publish_makes_a_numbered_figure_linking_functions_and_files(out, monkeypatch):
    import flapping_formations as ff
    from flapping_formations.analysis import asymptotics, floquet
    monkeypatch.chdir(out.parent)
    fig, t = _figure()
    bundle = _published(monkeypatch, fig, "demo", "A $\\gamma$ caption.",
                        functions=[ff.solve_leader, ff.Leader.U_fourier, floquet.block_sweep, asymptotics],
                        params={"gamma": 1.0}, data={"t": t})
    md = bundle["text/markdown"]
    rel = f"{out.name}/demo"
    assert md.startswith(f"::::{{figure}} {rel}.png\n:name: demo\n") and md.rstrip().endswith("::::")
    assert "A $\\gamma$ caption." in md
    for shown, target in (("solve_leader", "flapping_formations.analysis.solo.solve_leader"),
                          ("Leader.U_fourier", "flapping_formations.model.leader.Leader.U_fourier"),
                          ("analysis.floquet.block_sweep", "flapping_formations.analysis.floquet.block_sweep"),
                          ("analysis.asymptotics", "flapping_formations.analysis.asymptotics")):
        assert f"{{py:obj}}`flapping_formations.{shown} <{target}>`" in md
    # the image is the PNG (a width makes it link to its full-size file); the downloads are the other two
    assert f"Files: {{download}}`PDF <{rel}.pdf>`, {{download}}`CSV <{rel}.csv>`." in md and "`PNG <" not in md
    assert ":alt: A γ caption.\n:width: 100%\n" in md
    assert "image/png" not in bundle and f'src="{rel}.png"' in bundle["text/html"]
    assert not plt.fignum_exists(fig.number)
    meta = json.loads(Image.open(out / "demo.png").info["Description"])
    assert meta["functions"] == ["solve_leader", "Leader.U_fourier", "analysis.floquet.block_sweep", "analysis.asymptotics"]


def test_publish_png_only_lists_the_files_written(out, monkeypatch):
    (out / "demo.pdf").write_bytes(b"%PDF- stale")
    monkeypatch.setenv(figures.FORMATS_ENV, "png")
    import flapping_formations as ff
    fig, _ = _figure()
    md = _published(monkeypatch, fig, "demo", "T.", functions=[ff.simulate], params={"a": 1})["text/markdown"]
    assert (out / "demo.png").exists() and not (out / "demo.pdf").exists()
    assert "Files:" not in md and "PDF <" not in md and "CSV <" not in md     # the PNG is the image itself


@pytest.mark.parametrize("functions", [["solve_leader"], "solve_leader", [np.sin], [print], []])
def test_publish_refuses_names_and_foreign_functions(out, monkeypatch, functions):
    fig, _ = _figure()
    with pytest.raises(ValueError, match="functions must"):
        _published(monkeypatch, fig, "demo", "T.", functions=functions, params={"a": 1})
    plt.close(fig)


@pytest.mark.parametrize("x, digits, text", [
    (0.01, 3, "0.01"), (9430.4, 4, "9430"), (12345.6, 4, "$1.235\\times10^{4}$"), (1.5e-7, 2, "$1.5\\times10^{-7}$"),
    (-2.5e-4, 2, "$-2.5\\times10^{-4}$"), (1e-10, 2, "$10^{-10}$"), (0.0, 3, "0"), (99.99, 3, "100"),
    (0.00123, 3, "0.00123"), (3.0, 2, "3")])
def test_number_never_prints_e_notation(x, digits, text):
    assert figures.number(x, digits) == text
    assert "e" not in figures.number(x, digits).replace("times", "")


@pytest.mark.parametrize("bad, match", [((float("nan"), 3), "x must be"), ((1.0, 0), "digits must")])
def test_number_refuses_bad_input(bad, match):
    with pytest.raises(ValueError, match=match):
        figures.number(*bad)


def test_equation_breaks_long_sums_only_at_top_level_signs():
    import sympy as sp
    x, y = sp.symbols("x y")
    long = sum(sp.sin(k * x) * sp.exp(-k * y) / (k + 1) for k in range(1, 9))
    short = figures.equation("V", x + 1).data
    assert short == "V = x + 1"
    tex = figures.equation("V", long, width=60).data
    assert tex.startswith(r"\begin{aligned} V ={} & ") and tex.count(r"\\") >= 1
    lines = tex[len(r"\begin{aligned}"):-len(r"\end{aligned}")].split(r"\\")
    assert all(figures._visual_length(line) <= 60 + 8 for line in lines)
    # every term printed once, in order, joined by its sign
    body = "".join(line.split("&", 1)[1].replace(r"\quad", "").strip() for line in lines)
    assert body == "+".join(sp.latex(t) for t in long.as_ordered_terms())
    with pytest.raises(ValueError, match="width"):
        figures.equation("V", long, width=3)


def test_every_public_name_resolves_from_the_package():
    """Every function and class of every public module: the caption name, looked up as
    ``flapping_formations.<name>``, is the object itself."""
    import importlib
    import inspect
    import pkgutil
    import pydoc

    import flapping_formations as ff
    n = 0
    for info in pkgutil.walk_packages(ff.__path__, ff.__name__ + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        mod = importlib.import_module(info.name)
        for name, obj in vars(mod).items():
            if name.startswith("_") or not (inspect.isfunction(obj) or inspect.isclass(obj)) \
                    or obj.__module__ != mod.__name__:
                continue
            targets = [obj] + [m for k, m in vars(obj).items() if inspect.isclass(obj) and not k.startswith("_")
                               and inspect.isfunction(m)]
            for target in targets:
                found = pydoc.locate(f"flapping_formations.{figures.public_name(target)}")   # import path, then attributes
                assert getattr(found, "__func__", found) is target, figures.public_name(target)
                n += 1
    assert n > 50


def test_saving_freezes_the_layout_without_moving_anything(out):
    """The constrained layout runs once and is then frozen; the PNG is the one a plain ``savefig``
    (layout engine active, laid out again while saving) writes, pixel for pixel."""
    fig, _ = _figure()
    figures.save_figure(fig, "one", functions=["f"], params={"a": 1}, formats=("png",))
    assert fig.get_layout_engine() is None
    fig2, _ = _figure()
    figures._save_png(fig2, out / "two.png", {})      # a plain savefig (the layout engine active), same palette step
    a = np.asarray(Image.open(out / "one.png").convert("RGB"), dtype=int)
    b = np.asarray(Image.open(out / "two.png").convert("RGB"), dtype=int)
    assert a.shape == b.shape and np.array_equal(a, b)
    plt.close(fig)
    plt.close(fig2)


def test_a_legend_wider_than_its_panel_is_measured(out):
    """Five entries in one row over the left of two panels stick out of it (over the axis labels and
    towards the other panel); in two rows, or anchored below the axes on purpose, they do not count."""
    def make(ncol, anchored=False):
        figures.apply_style()
        fig, (ax, _) = plt.subplots(1, 2, figsize=(9, 3.5))
        for k in range(5):
            ax.plot([0, 1], [k, k + 1], label=f"curve {k}")
        kw = {"bbox_to_anchor": (0.5, -0.15), "loc": "upper center"} if anchored else {"loc": "upper center"}
        ax.legend(ncol=ncol, **kw)
        return fig
    meta = {}
    for name, fig in (("wide", make(5)), ("rows", make(2)), ("below", make(5, anchored=True))):
        figures.save_figure(fig, name, functions=["f"], params={}, formats=("png",))
        meta[name] = json.loads(Image.open(out / f"{name}.png").info["Description"])["legend_overflow_px"]
        plt.close(fig)
    assert meta["wide"] > 50 and meta["rows"] < 1.0 and meta["below"] < 1.0, meta


def test_saving_draws_each_file_once(out, monkeypatch):
    """One draw per file written, none for the font check or before each file: a figure with a
    constrained layout (which lays itself out with draws of its own) is laid out once, then drawn
    once for the PNG and once for the PDF."""
    fig, _ = _figure()
    draws = []
    original = type(fig).draw
    monkeypatch.setattr(type(fig), "draw", lambda self, renderer: (draws.append(type(renderer).__name__),
                                                                  original(self, renderer))[1])
    figures.save_figure(fig, "once", functions=["f"], params={"a": 1}, formats=("png", "pdf"))
    assert draws == ["RendererAgg", "MixedModeRenderer"], draws   # the PDF backend draws through MixedModeRenderer
    plt.close(fig)


def test_saving_lays_out_each_label_once_for_the_png(out, monkeypatch):
    """The PNG is drawn with the renderer its layout used, so no $...$ label is parsed twice at the
    PNG's resolution (a renderer made in between at another dpi made savefig parse them all again)."""
    import functools
    from collections import Counter
    from matplotlib import mathtext
    parses = Counter()
    inner = mathtext.MathTextParser._parse_cached.__wrapped__

    def counted(self, s, dpi, prop, *rest):
        parses[(self._output_type, s, float(dpi), hash(prop), rest)] += 1
        return inner(self, s, dpi, prop, *rest)
    monkeypatch.setattr(mathtext.MathTextParser, "_parse_cached", functools.lru_cache(50)(counted))
    fig, axes = plt.subplots(1, 2, figsize=(8, 3))
    for ax in axes:
        ax.semilogy([1, 2, 3], [1e-6, 1e-3, 1.0], label=r"$|d_n-d|$")
        ax.set_xlabel(r"$t$ (periods)")
        ax.set_ylabel(r"$\gamma\,\chi$")
        ax.legend(loc="upper left")
    figures.save_figure(fig, "labels_once", functions=["f"], params={}, formats=("png",))
    plt.close(fig)
    at_png = {k: n for k, n in parses.items() if k[2] == float(plt.rcParams["savefig.dpi"])}
    assert at_png and max(at_png.values()) == 1, sorted(at_png.items(), key=lambda kv: -kv[1])[:3]


@pytest.mark.parametrize("bad", ["pdf", "png,svg", "", "jpeg"])
def test_bad_formats_are_refused_with_the_allowed_values(out, monkeypatch, bad):
    monkeypatch.setenv(figures.FORMATS_ENV, bad)
    with pytest.raises(ValueError, match="png,pdf"):
        figures.figure_formats()
    fig, _ = _figure()
    with pytest.raises(ValueError, match="formats must be"):
        figures.save_figure(fig, "x", functions=["f"], params={}, formats=("pdf",))
    plt.close(fig)


def test_perturbed_gaps_fits_the_column_and_keeps_every_run(monkeypatch, out):
    """Figure numerical_stability's layout: blocks of 3 panels per gamma, at most 10 inches wide,
    every run's gap in the data; bad input named."""
    from types import SimpleNamespace

    from flapping_formations.plotting import plots
    t = np.linspace(0, 1, 5)
    d = np.repeat([0.1, 0.2, 0.3, 0.4], 4)

    def runs(scale):
        return SimpleNamespace(t=t, d=d, sigma=np.tile([1, 1, -1, -1], 4), epsilon=np.tile([1e-4, -1e-4], 8),
                               gap=scale * np.outer(d, np.ones_like(t)))
    plot = plots.perturbed_gaps({1.0: runs(1.0), 10.0: runs(2.0)})
    fig = plot.figure
    assert fig.get_figwidth() <= plots.PAGE_WIDTH_IN
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == 8 and len(fig.axes) == 12          # 2 gammas x 2 rows x 3 columns, 4 unused
    assert len(plot.data) == 1 + 2 * 16 and figures.min_font_size(fig) >= 9
    with pytest.raises(ValueError, match="share their separations"):
        bad = runs(1.0)
        bad.d = d + 0.01
        plots.perturbed_gaps({1.0: runs(1.0), 10.0: bad})
    with pytest.raises(ValueError, match="ncols"):
        plots.perturbed_gaps({1.0: runs(1.0)}, ncols=0)
    with pytest.raises(ValueError, match="at least one"):
        plots.perturbed_gaps({})
    with pytest.raises(ValueError, match="data must not be given"):
        figures.publish(plot, "x", "T.", functions=[plots.perturbed_gaps], params={}, data={"a": [1]})


def test_large_data_is_written_compressed_and_complete(out, monkeypatch):
    import gzip

    import flapping_formations as ff
    monkeypatch.setattr(figures, "CSV_GZIP_BYTES", 2000)
    fig, t = _figure()
    big = np.linspace(0, 1, 400)
    shown = []
    monkeypatch.setattr("IPython.display.display", lambda obj: shown.append(obj))
    figures.publish(fig, "big", "T.", functions=[ff.simulate], params={"a": 1}, data={"x": big, "y": big ** 2})
    assert not (out / "big.csv").exists()
    rows = gzip.decompress((out / "big.csv.gz").read_bytes()).decode().splitlines()
    assert rows[1] == "x,y" and len(rows) == 2 + 400 and float(rows[-1].split(",")[1]) == 1.0
    assert "{download}`CSV.GZ <" in shown[0]._repr_mimebundle_()["text/markdown"]
    fig2, _ = _figure()
    figures.publish(fig2, "big", "T.", functions=[ff.simulate], params={"a": 1}, data={"x": [1.0, 2.0]})
    assert (out / "big.csv").exists() and not (out / "big.csv.gz").exists()   # no stale copy of an older run


def test_wide_figures_get_type_legible_at_the_column_width(out):
    """A 13-inch figure with 7-8 pt text: every text object, tick labels included (they are
    re-created on each draw), is shown at >= 9 CSS px in the book's column after saving; a
    narrow figure keeps its sizes."""
    from matplotlib.text import Text
    figures.apply_style()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3))
    for ax in axes:
        ax.plot([0, 1], [0, 1], label="line")
        ax.legend(fontsize=7)
        ax.tick_params(labelsize=8)
        ax.set_title("title", fontsize=8)
    figures.save_figure(fig, "wide", functions=["f"], params={}, formats=("png",))
    fig.savefig(out / "again.png")                      # a later draw keeps the sizes
    texts = [t for t in fig.findobj(Text) if t.get_visible() and t.get_text().strip()]
    assert len(texts) > 20
    shown = [t.get_fontsize() * figures.COLUMN_PX / (72 * 13) for t in texts]
    assert min(shown) >= figures.MIN_TEXT_PX
    meta = json.loads(Image.open(out / "wide.png").info["Description"])
    assert meta["min_font_pt"] * figures.COLUMN_PX / (72 * meta["width_in"]) >= figures.MIN_TEXT_PX
    plt.close(fig)
    fig, _ = _figure()                                  # 4 inches: 10.5 pt is legible, untouched
    figures.save_figure(fig, "narrow", functions=["f"], params={}, formats=("png",))
    assert figures.min_font_size(fig) == pytest.approx(10.5)
    plt.close(fig)


def _labelled_and_in_the_column(plot):
    fig = plot.figure
    from flapping_formations.plotting.style import PAGE_WIDTH_IN
    assert fig.get_figwidth() <= PAGE_WIDTH_IN
    for ax in fig.axes:
        assert ax.get_xlabel() and ax.get_ylabel()
    assert figures.min_font_size(fig) >= 9


def test_ring_figures_are_drawn_from_ring_results(out):
    """plotting.rings: each figure of the rings chapter from (fake) result objects, labelled, in the column,
    with the data it shows."""
    from types import SimpleNamespace as NS

    from flapping_formations.plotting import rings as rp
    q = np.linspace(0, np.pi, 5)
    states = [NS(gap=g, mean_speed=1 + g) for g in (0.2, 0.7)]
    fam = NS(states=states, q=q, spectra={0.2: np.c_[1 + q, 1 + 0 * q], 0.7: np.c_[1 - q / 9, 0.5 + 0 * q]},
             worst=np.array([2.0, 0.9]))
    p = rp.symmetric_states(fam, solo_speed=1.0, lattice_gap=0.18, show=[0.2, 0.7], n_ring=4)
    _labelled_and_in_the_column(p)
    assert list(p.data) == ["d", "U_over_Usolo", "worst_multiplier", "q", "mu_max_d0.2", "mu_max_d0.7"]
    fam.stable = fam.worst < 1
    fam.stable_intervals = lambda: [(0.7, 0.7)]
    assert rp.stable_gaps_text(fam) == "Stable symmetric states exist at the sampled gaps $0.7$"
    fam.stable = np.array([False, False])
    assert rp.stable_gaps_text(fam).startswith("No sampled gap")
    with pytest.raises(ValueError, match="show must name gaps"):
        rp.symmetric_states(fam, solo_speed=1.0, lattice_gap=0.18, show=[0.5], n_ring=4)
    t = np.arange(4) + 0.5
    runs = [NS(gap=0.3, k=1, t=t, amplitude=1e-7 * 1.1 ** t, multiplier=1.1, growth=1.1, drift=0.0, mean_speed=1.3,
               difference=0.0)]
    tab = rp.bloch_table(runs, speeds=True, name="tab-y", caption="Y.")
    assert "ring speed" in tab.rows[0] and "| 0.3 | 1.30000 | 1 | 1.100000 | 1.100000 | +0.000 % |" == tab.rows[2]
    p = rp.bloch_check(runs)
    _labelled_and_in_the_column(p)
    assert np.allclose(p.data["A_d0.3_k1"], 1.1 ** (t - t[0]))
    with pytest.raises(ValueError, match="at least one BlochRun"):
        rp.bloch_check([])
    comp = NS(ring_cost=0.6, line_cost=0.7, ring_max_abs=0.9, line_max_abs=1.2, ring_stable=True, line_stable=False)
    p = rp.separation_comparison([0.4, 0.9], {"in-phase": [comp, comp], "out-of-phase": [comp, comp]})
    _labelled_and_in_the_column(p)
    assert len(p.data) == 9
    with pytest.raises(ValueError, match="one entry per gap"):
        rp.separation_comparison([0.4, 0.9], {"in-phase": [comp]})
    odd = [NS(rms=lambda: np.array([0.5, 0.6, 0.7]), signs=np.array([1, -1, 1]))]
    even = NS(rms=lambda: np.full(4, 0.55), signs=np.array([1, -1, 1, -1]))
    p = rp.odd_alternating(odd, even)
    _labelled_and_in_the_column(p)
    assert list(p.data) == ["rms_N3"]
    tab = rp.odd_table(odd, [NS(max_abs=np.array([1.5]))], even, NS(max_abs=np.array([0.9, 0.3])), name="tab-x",
                       caption="X.")
    assert len(tab.rows) == 4 and "+−+" in tab.rows[2]


def test_png_palette_only_when_faithful(tmp_path, monkeypatch):
    """A line plot is stored with a palette, every pixel within the tolerance of the full-colour
    rendering but for the stated fraction (reference: matplotlib's own RGBA PNG of the same figure);
    an image of thousands of unrelated colours keeps every colour."""
    from PIL import Image
    monkeypatch.setenv("FLAPPING_FORMATIONS_OUTPUT", str(tmp_path))
    t = np.linspace(0, 1, 400)
    for name, draw, mode in (("lines", lambda ax: [ax.plot(t, np.sin(k * t)) for k in range(1, 6)], "P"),
                             ("noise", lambda ax: ax.imshow(np.random.default_rng(1).random((80, 80, 3))), "RGBA")):
        fig, ax = plt.subplots(figsize=(6, 3))
        draw(ax)
        figures.save_figure(fig, name, functions=["solve_leader"], params={"n": 1})
        fig.savefig(tmp_path / f"{name}-ref.png")       # what savefig alone writes (same size, same dpi)
        got = Image.open(tmp_path / f"{name}.png")
        assert got.mode == mode, name
        a = np.asarray(got.convert("RGB"), dtype=int)
        b = np.asarray(Image.open(tmp_path / f"{name}-ref.png").convert("RGB"), dtype=int)
        assert a.shape == b.shape
        off = np.abs(a - b).max(axis=2) > figures.PNG_TOLERANCE
        assert off.mean() <= figures.PNG_OFF_FRACTION, (name, off.mean())
        assert json.loads(got.info["Description"])["label"] == name


def test_alt_text_is_the_captions_first_sentence_in_plain_text():
    cap = (r"Separation-preserving flapping in phase ($\sigma_n=+1$) behind a leader with $V_1=\cos 2\pi t$, "
           r"see {numref}`figA` and {doc}`the model <model>`. Rows: $\gamma=1$, $10$.")
    alt = figures.alt_text(cap)
    assert alt == "Separation-preserving flapping in phase (σ_n=+1) behind a leader with V_1=cos 2π t, see figA " \
                  "and the model."
    assert "$" not in alt and "\\" not in alt and "{" not in alt
    assert figures.alt_text("x " * 400).endswith(" ….") and len(figures.alt_text("x " * 400)) < 250


def test_colliding_minor_log_labels_are_dropped(tmp_path, monkeypatch):
    """A log axis spanning less than a decade labels its minor ticks (3x10^-2, 4x10^-2, ...); in a
    narrow panel they run into each other.  save_figure drops the minor labels of such an axis only,
    and records the overlap left (none); an axis whose labels fit keeps them."""
    monkeypatch.setenv("FLAPPING_FORMATIONS_OUTPUT", str(tmp_path))
    figures.apply_style()
    fig, (narrow, wide) = plt.subplots(1, 2, figsize=(6, 3), width_ratios=[1, 4])
    from matplotlib.ticker import LogFormatterSciNotation
    for ax in (narrow, wide):
        ax.semilogx([0.02, 0.09], [0, 1])
        ax.xaxis.set_minor_formatter(LogFormatterSciNotation(labelOnlyBase=False))   # every minor tick labelled
    wide.xaxis.set_minor_formatter(LogFormatterSciNotation(labelOnlyBase=False, minor_thresholds=(2, 0.4)))
    fig.canvas.draw()
    assert figures.tick_label_overlap(fig) > 0        # the independent measurement, before saving
    kept = [t.get_text() for t in wide.xaxis.get_ticklabels(minor=True) if t.get_text()]
    figures.save_figure(fig, "ticks", functions=["solve_leader"], params={"n": 1})
    meta = json.loads(Image.open(tmp_path / "ticks.png").info["Description"])
    assert meta["tick_overlap_px"] == 0.0
    assert not [t.get_text() for t in narrow.xaxis.get_ticklabels(minor=True) if t.get_text()]
    assert kept and [t.get_text() for t in wide.xaxis.get_ticklabels(minor=True) if t.get_text()] == kept
