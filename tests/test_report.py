"""`armrl reproduce`: the report has every section, real numbers, and embeds existing figures."""

from __future__ import annotations

import re

from armrl import cli, report


def test_reproduce_tiny_writes_complete_report(tmp_path, monkeypatch, capsys):
    tiny = {
        "seeds": 2,
        "trials": 8,
        "iterations": (2, 2),
        "force_seconds": 4.0,
        "tracking_overrides": ['methods=["pid_x2", "ilc"]'],  # every method: test_experiments_*
        "force_overrides": ["unseen_stiffness=[]", "null_control=false"],
    }
    monkeypatch.setattr(report, "QUICK", tiny)
    out = tmp_path / "report"
    assert cli.main(["reproduce", "--quick", "--out", str(out)]) == 0
    assert str(out / "index.html") in capsys.readouterr().out
    markdown = (out / "README.md").read_text()
    for heading in (
        "## Section 4",
        "## Section 5, experiment 1",
        "## Section 5, experiment 2",
        "## Section 5, experiment 1, armrl mode",
        "## Section 5, experiment 2, armrl mode",
        "## Force tracking, armrl mode: force-td",
        "## Force tracking, armrl mode: force-hybrid-pi",
        "## Run",
    ):
        assert heading in markdown
    for claim in report.CLAIMS.values():
        assert claim in markdown
    # Every figure the README names exists; the HTML embeds one image per figure.
    figures = re.findall(r"!\[.*\]\((.+)\)", markdown)
    assert figures and all((out / f).is_file() for f in figures)
    page = (out / "index.html").read_text()
    assert page.count("data:image/png;base64,") == len(figures)
    assert not re.search(r'src="(?!data:)', page)
    # Every command is given and every table cell holds numbers, not NaN.
    assert markdown.count("armrl force-tracking") == 4
    assert "armrl one-link" in markdown and "armrl two-link" in markdown
    assert markdown.count("armrl beyond-tracking") == 2
    assert markdown.count("armrl beyond-force") == 2
    assert "nan" not in markdown.lower().replace("nanmean", "")


def test_to_html_renders_tables_and_escapes(tmp_path):
    page = report.to_html(
        "# T <x>\n\n| a | b |\n|---|---|\n| 1 | **2** |\n\n    cmd --x\n", tmp_path
    )
    assert "<h1>T &lt;x&gt;</h1>" in page
    assert "<td><strong>2</strong></td>" in page and "<pre>cmd --x</pre>" in page
