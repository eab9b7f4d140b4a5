"""The report: Markdown and self-contained HTML with embedded figures; the balance section."""

from __future__ import annotations

import base64
import re

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from gyrover.report import Report, Section  # noqa: E402
from gyrover.report.experiments import balance_section  # noqa: E402


def test_report_markdown_and_html(tmp_path):
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    png = tmp_path / "f.png"
    fig.savefig(png)
    plt.close(fig)
    r = Report("T", "intro `code`")
    r.add(Section("S").text("para with |pipe|").figure(png, "cap").table(["a|b", "c"],
                                                                          [[1.5, True]]))
    md = r.write(tmp_path)
    text = md.read_text()
    assert "![cap](f.png)" in text and "a\\|b" in text and "| 1.5 | yes |" in text
    html = (tmp_path / "report.html").read_text()
    assert base64.b64encode(png.read_bytes()).decode()[:200] in html
    assert "<code>code</code>" in html


def test_balance_section_measures_the_closed_form(tmp_path):
    sec = balance_section(tmp_path, quick=True)
    figs = [b[1] for b in sec.blocks if b[0] == "figure"]
    assert len(figs) == 3 and all(f.exists() and f.stat().st_size > 10_000 for f in figs)
    # the numbers the section reports are the measured ones, and they show Prop. 1's claim:
    # every start in D follows the closed form (continuous control) and ends upright
    tables = [b for b in sec.blocks if b[0] == "table"]
    headers, rows = tables[0][1], tables[0][2]
    col = {h: i for i, h in enumerate(headers)}
    assert len(rows) == 4
    for r in rows:
        assert r[col["in D"]] is True and r[col["σ"]] < np.pi / 2
        assert r[col["max |e − closed form|"]] < 1e-5
        assert r[col["fell"]] is False
        assert r[headers.index(next(h for h in headers if h.endswith(", 1 ms")))] < 1e-2
    text = " ".join(b[1] for b in sec.blocks if b[0] == "text")
    dev = float(re.search(r"closed-form solution of .* to \*\*([0-9.e+-]+) rad\*\*", text)[1])
    assert 0 < dev < 1e-5
    # the k1 table: Sec. 7.1's start lies outside D, as the text says
    k_headers, k_rows = tables[1][1], tables[1][2]
    assert [r[0] for r in k_rows] == [1.0, 3.0, 10.0]
    assert all(r[k_headers.index("in D")] is False for r in k_rows)


def test_turn_section_reports_both_laws(tmp_path):
    from gyrover.report.experiments import turn_section
    from gyrover.studies import turns as ts

    sec = turn_section(tmp_path, quick=True)
    figs = [b[1] for b in sec.blocks if b[0] == "figure"]
    assert len(figs) == 1 and figs[0].exists() and figs[0].stat().st_size > 10_000
    (_, headers, rows), = [b for b in sec.blocks if b[0] == "table"]
    assert len(rows) == 3 * 2 + 2 and all(len(r) == len(headers) for r in rows)
    text = " ".join(b[1] for b in sec.blocks if b[0] == "text")
    before, planned = rows[-2], rows[-1]  # the totals, as in the text
    assert before[1] == "before issue 15" and planned[1] == "planned turns"
    assert f"**{float(before[2]):.2f} m**" in text and f"**{planned[2]} m**" in text
    assert float(before[2]) > ts.CRITERION >= float(planned[2])
