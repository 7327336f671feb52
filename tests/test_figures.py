"""A report's figures (``figures.json``) and the check of a page that quotes them."""

import json
from pathlib import Path

import pytest

from sb3_robust_cl.cli import main
from sb3_robust_cl.report.figures import Figures, check_page, figure_key, load_figures
from sb3_robust_cl.report.statistics import RULES
from sb3_robust_cl.report.writer import write_report

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _page(tmp_path, body: str, figures: dict | None = None) -> Path:
    (tmp_path / "report").mkdir(exist_ok=True)
    if figures is not None:
        (tmp_path / "report" / "figures.json").write_text(json.dumps(figures))
    page = tmp_path / "page.md"
    page.write_text("<!--figures r=report/figures.json-->\n" + body)
    return page


def test_figure_keys_are_lower_case_parts_and_a_figure_has_one_text():
    assert figure_key("simple_spread_v3", "obs", "curriculum + SkipAhead", "level", 0.15, None) == (
        "simple_spread_v3/obs/curriculum_skipahead/level/0.15"
    )
    figures = Figures()
    assert figures("a/b", 3) == "3" and figures("a/b", "3") == "3"
    with pytest.raises(ValueError, match="'a/b' stated as '3' and as '4'"):
        figures("a/b", 4)


def test_a_page_check_finds_a_changed_number_a_missing_figure_and_an_unnamed_source(tmp_path):
    figures = {"masteries": "17 of 21", "cn/obs/iqm": "0.15"}
    page = _page(
        tmp_path,
        "**<!--fig r:masteries-->17 of 21<!--/fig-->** hold; obs <!--fig r:cn/obs/iqm-->0.15<!--/fig-->.\n",
        figures,
    )
    assert check_page(page) == []
    page.write_text(
        page.read_text().replace("-->0.15<", "-->0.2<")
        + "<!--fig r:gone-->1<!--/fig--> <!--fig other:masteries-->17 of 21<!--/fig-->\n"
    )
    problems = check_page(page)
    assert len(problems) == 3, problems
    assert problems[0] == f"{page}:2: r:cn/obs/iqm is '0.15' in the report, the page says '0.2'"
    assert "no figure 'gone'" in problems[1] and ":3:" in problems[1]
    assert "source 'other' is not named" in problems[2]


def test_a_page_without_marks_or_with_a_bad_figures_file_fails_the_check(tmp_path):
    assert "no figure marks" in check_page(_page(tmp_path, "no numbers marked\n", {}))[0]
    page = _page(tmp_path, "<!--fig r:a-->1<!--/fig-->\n")
    (tmp_path / "report" / "figures.json").write_text('{"a": 1}')  # not strings
    assert "not a JSON object of strings" in check_page(page)[0]
    with pytest.raises(ValueError, match="not a JSON object of strings"):
        load_figures(tmp_path / "report" / "figures.json")
    outside = tmp_path / "sub" / "page.md"
    outside.parent.mkdir()
    outside.write_text("<!--figures r=../report/figures.json-->\n<!--fig r:a-->1<!--/fig-->\n")
    problems = check_page(outside)
    assert "outside the page's folder" in problems[0] and "not named" in problems[1]


def test_the_report_states_its_figures_as_it_prints_them(smoke_results, tmp_path):
    text = write_report(smoke_results, tmp_path / "out").read_text()
    figures = load_figures(tmp_path / "out" / "figures.json")
    assert f"Runs: {figures['runs']} ({figures['runs/ok']} ok, 0 failed)" in text
    if "masteries" in figures:
        assert f"hold in the final evaluation: {figures['masteries']}" in text
    # the cells under each run's own rule are the tables'; those under each recorded rule
    # (key ending in the rule) are figures.json's alone
    own = {
        k: v
        for k, v in figures.items()
        if "/level/" in k and not set(k.split("/level/")[1].split("/")) & set(RULES)
    }
    assert own and all(v in text for v in own.values()), own
    assert any(k.endswith("/level/0/any") for k in figures)
    # a cell's pooled success alone, as the cell prints it
    cell = next(k for k in own if not k.endswith("/mean") and " +- " in own[k])
    assert figures[f"{cell}/mean"] == own[cell].split(" +- ")[0]
    iqm = [k for k in figures if "/level/" not in k and ({"iqm", "mean"} & set(k.split("/")))]
    assert iqm, sorted(figures)
    for key in iqm:  # the highest-mastered table's level cell
        assert f"| {figures[key]} (" in text, key
    row = next(k for k in figures if "/run/" in k and k.endswith("/success"))
    assert len(figures[row]) == 5 and 0 <= float(figures[row]) <= 1


def test_report_check_page_passes_on_the_reports_numbers_and_fails_with_one_line(
    smoke_results, tmp_path, capsys
):
    out = tmp_path / "out"
    write_report(smoke_results, out)
    runs = load_figures(out / "figures.json")["runs"]
    page = tmp_path / "results.md"
    page.write_text(
        f"<!--figures smoke=out/figures.json-->\nRuns: <!--fig smoke:runs-->{runs}<!--/fig-->.\n"
    )
    args = ["report", str(smoke_results), "-o", str(out), "--check-page", str(page)]
    assert main(args) == 0
    assert "checked" in capsys.readouterr().out
    page.write_text(page.read_text().replace(f"-->{runs}<", f"-->{int(runs) + 1}<"))
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"smoke:runs is '{runs}' in the report" in err
    # a report written elsewhere: the page quotes none of its figures, so nothing is checked
    other = ["report", str(smoke_results), "-o", str(tmp_path / "other"), "--check-page", str(page)]
    assert main(other) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "quotes no figures of this report" in err


@pytest.mark.parametrize("page", ["results.md", "results_first.md"])
def test_the_results_pages_quote_the_committed_reports_exactly(page):
    assert check_page(DOCS / page) == []


def test_the_committed_report_is_what_the_committed_rows_give(tmp_path, monkeypatch):
    """docs/results/paper: report.md and figures.json regenerate byte for byte from the old
    sweeps' committed folders, so a figure the page quotes rests on the rows."""
    monkeypatch.chdir(DOCS.parent)  # the report names its folders as given
    roots = [f"docs/results/{name}" for name in ("sweep_cn", "sweep_ka", "sweep_pd")]
    write_report(roots, tmp_path / "paper")
    for name in ("report.md", "figures.json"):
        committed = (DOCS / "results" / "paper" / name).read_text()
        assert (tmp_path / "paper" / name).read_text() == committed, name
