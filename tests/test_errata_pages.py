"""One vocabulary of verdicts: the index, the errata and the reproduction report agree on words and counts.

Uses the shared quick build of the book (``quick_book`` in conftest.py).  Each page's own listing is
counted independently of the printed sentence of counts: the errata's entries per section, the index's
check table, the report's claim table.
"""

import re
from collections import Counter

import pytest
from bs4 import BeautifulSoup

from flapping_formations.errata import REPORT, SEVERITIES
from flapping_formations.errata.pages import ERRATA_SECTION

COUNTS = re.compile(r"(\d+) checks: (\d+) agrees, (\d+) substantive error, (\d+) typo, (\d+) imprecise wording, "
                    r"(\d+) notation; reproduction report: (\d+) reproduced, (\d+) corrected, "
                    r"(\d+) differs\.")
# the errata speak only in severities: their sentence of counts stops before the report's words
SEVERITY_COUNTS = re.compile(r"(\d+) checks: (\d+) agrees, (\d+) substantive error, (\d+) typo, "
                             r"(\d+) imprecise wording, (\d+) notation\.")
PAGES = ("index", "errata", "reproduction")


@pytest.fixture(scope="module")
def pages(quick_book):
    assert quick_book.proc.returncode == 0, quick_book.log[-4000:]
    return {p: BeautifulSoup((quick_book.html / f"{p}.html").read_text(), "html.parser") for p in PAGES}


def _text(soup):
    return re.sub(r"\s+", " ", soup.get_text(" "))


def _table(soup, header):
    """Rows (lists of cell texts) of the table whose first header cell is ``header``."""
    for table in soup.find_all("table"):
        th = [c.get_text(" ", strip=True) for c in table.find_all("th")]
        if th and th[0] == header:
            return [[td.get_text(" ", strip=True) for td in tr.find_all("td")] for tr in table.find_all("tr")
                    if tr.find_all("td")]
    raise AssertionError(f"no table headed {header!r}")


def test_same_sentence_of_counts_on_every_page(pages):
    found = {p: COUNTS.findall(_text(pages[p])) for p in ("index", "reproduction")}
    for p, f in found.items():
        assert f, f"{p}: no sentence of counts"
    assert len({f[0] for f in found.values()}) == 1, found
    total, *sev_rep = map(int, found["index"][0])
    sev, rep = sev_rep[:5], sev_rep[5:]
    assert sum(sev) == sum(rep) == total
    # the errata: the same severity counts, and none of the report's words
    errata = SEVERITY_COUNTS.findall(_text(pages["errata"]))
    assert errata and tuple(map(int, errata[0])) == (total, *sev), errata
    assert "reproduction report:" not in _text(pages["errata"])


def test_counts_match_each_pages_own_listing(pages):
    total, *nums = map(int, COUNTS.search(_text(pages["index"])).groups())
    sev = dict(zip(SEVERITIES, nums[:5]))
    rep = dict(zip(("reproduced", "corrected", "differs"), nums[5:]))
    # errata: entries (anchored) in each section
    errata = {}
    for s, sec in ERRATA_SECTION.items():
        node = pages["errata"].find(id=sec)
        assert node is not None, sec
        errata[s] = len(node.select('[id^="check-"]'))
    assert errata == sev
    # index: the check table's status column holds the severity
    assert Counter(r[1] for r in _table(pages["index"], "check")) == Counter({k: v for k, v in sev.items() if v})
    # report: the claim table's status and severity columns, mapped by REPORT
    rows = _table(pages["reproduction"], "claim")
    assert len(rows) == total
    assert Counter(r[1] for r in rows) == Counter({k: v for k, v in rep.items() if v})
    assert all(REPORT[r[2]] == r[1] for r in rows)


def test_report_links_resolve(pages):
    ids = {t["id"] for t in pages["errata"].find_all(id=True)}
    links = [a["href"] for a in pages["reproduction"].find_all("a", href=True) if a["href"].startswith("errata.html#")]
    assert len(links) >= len(_table(pages["reproduction"], "claim"))
    missing = [h for h in links if h.split("#", 1)[1] not in ids]
    assert not missing, missing[:5]
    figs = _table(pages["reproduction"], "figure")
    assert {r[3] for r in figs} <= {"reproduced", "corrected", "differs", "extended"}
    assert any(r[0].startswith("paper Fig. 6") and r[3] == "corrected" for r in figs)   # the phase lag
    assert all(r[0].startswith("paper Fig.") for r in figs)
    own = _table(pages["reproduction"], "book figure")     # the book's own figures: what each shows, where
    assert len(own) > 20 and all(r[0].startswith("Figure") and r[1] and r[1] != "beyond the paper" and r[2]
                                 for r in own), own[:3]
