"""figures.save_figure: files, formats and metadata (the book's provenance), outside a book build."""

import json

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from flapping_formations import figures  # noqa: E402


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
    assert meta == {"label": "demo", "functions": ["solve_leader"], "revision": "abc1234",
                    "parameters": {"gamma": 1.0, "d": [0.3, 0.6], "note": "a (b) c"}}
    subject = _pdf_string((out / "demo.pdf").read_bytes(), b"/Subject")
    assert subject is not None and json.loads(subject) == meta
    assert (out / "demo.csv").read_text().startswith("# " + json.dumps(meta, sort_keys=True))
    assert "flapping_formations.solve_leader" in prov and "gamma = 1" in prov and "abc1234" in prov
    cap = figures.caption("demo", "Text.", prov).data
    assert "`figures/demo.png`, `.pdf`, `.csv`" in cap
    plt.close(fig)


def test_png_only_removes_a_stale_pdf_and_says_so_in_the_caption(out, monkeypatch):
    (out / "demo.pdf").write_bytes(b"%PDF- stale")
    monkeypatch.setenv(figures.FORMATS_ENV, "png")
    fig, _ = _figure()
    prov = figures.save_figure(fig, "demo", functions=["f"], params={"a": 1})
    assert (out / "demo.png").exists() and not (out / "demo.pdf").exists()
    assert "Files: `figures/demo.png`." in figures.caption("demo", "T.", prov).data
    plt.close(fig)


def test_saving_freezes_the_layout_without_moving_anything(out):
    """The constrained layout runs once and is then frozen; the PNG is the one a plain ``savefig``
    (layout engine active, laid out again while saving) writes, pixel for pixel."""
    fig, _ = _figure()
    figures.save_figure(fig, "one", functions=["f"], params={"a": 1}, formats=("png",))
    assert fig.get_layout_engine() is None or type(fig.get_layout_engine()).__name__ == "PlaceHolderLayoutEngine"
    fig2, _ = _figure()
    fig2.savefig(out / "two.png")
    a = np.asarray(Image.open(out / "one.png").convert("RGB"), dtype=int)
    b = np.asarray(Image.open(out / "two.png").convert("RGB"), dtype=int)
    assert a.shape == b.shape and np.array_equal(a, b)
    plt.close(fig)
    plt.close(fig2)


@pytest.mark.parametrize("bad", ["pdf", "png,svg", "", "jpeg"])
def test_bad_formats_are_refused_with_the_allowed_values(out, monkeypatch, bad):
    monkeypatch.setenv(figures.FORMATS_ENV, bad)
    with pytest.raises(ValueError, match="png,pdf"):
        figures.figure_formats()
    fig, _ = _figure()
    with pytest.raises(ValueError, match="formats must be"):
        figures.save_figure(fig, "x", functions=["f"], params={}, formats=("pdf",))
    plt.close(fig)
