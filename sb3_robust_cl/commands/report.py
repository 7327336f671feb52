"""``sb3-robust-cl report DIR [DIR ...] -o OUT``: the paper's tables and plots from the results
of one sweep, or of several in one report (the paper's three games: three sweep folders).

Writes ``OUT/report.md`` and PNG plots beside it (contents in ``docs/sweeps.md``):

- per game and kind, the paper's Table 1 form: success mean +- std at each level for the
  baseline (trained at that level) and the curriculum (its model evaluated at that level);
  reward noise as converged yes/no; the highest mastered level per method in bold;
- two kinds at once: the levels each curriculum run reached, and the (obs, action) success grid;
- bar plots of the highest mastered level per kind and method with 95% bootstrap confidence
  intervals over seeds (the mean; the interquartile mean with 4 seeds or more, as rliable);
  when the rows record both success rules (held and the paper's any-step rule, from the same
  episodes), the highest mastered rows and table under each;
- the model selection the rows were made with, and, when curriculum runs evaluated their last
  confirmed model beside the returned one, both at the mastered levels;
- success against noise level per method; curriculum level against timesteps (from
  ``curriculum_state.json``); training curves read back from TensorBoard logs (tbparse).

It also writes ``OUT/figures.json``, every number the report states by name; ``--check-page
PAGE`` then checks the numbers a page quotes from it (:mod:`sb3_robust_cl.report.figures`).

A storage URI (``sweep --storage s3://bucket/prefix``) stands for a folder too
(:mod:`sb3_robust_cl.report.writer`, which writes the report atomically).

Success mean +- std pools the evaluation episodes of every seed (the paper's "0.94 +- 0.2" is
over episodes); the confidence intervals are over seeds. matplotlib is imported only here.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sb3_robust_cl.commands.arguments import PROG, CliError, add_verbose, check_folder

__all__ = ["EXAMPLE", "SUMMARY", "add_arguments", "run"]

SUMMARY = "tables and plots from one sweep folder or several (one report)"
EXAMPLE = f"{PROG} report sweeps/smoke -o sweeps/smoke/report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``report``'s flags."""
    parser.add_argument(
        "folders",
        metavar="DIR",
        nargs="+",
        help="sweep folders (sweep -f DIR) or storage URIs (sweep --storage URI), one or more",
    )
    parser.add_argument("-o", "--output", required=True, metavar="OUT", help="report folder")
    parser.add_argument(
        "--check-page",
        action="append",
        default=[],
        metavar="PAGE",
        help="then check the numbers a Markdown PAGE quotes from reports (its <!--fig ...--> "
        "marks) against their figures.json; exit code 2 if one differs (repeatable)",
    )
    add_verbose(parser)


def run(args: argparse.Namespace) -> int:
    """Check the folders and OUT, then write the report (atomically: ``write_report``)."""
    from sb3_robust_cl.report.figures import FIGURES_FILE, check_page, page_sources
    from sb3_robust_cl.report.writer import write_report
    from sb3_robust_cl.run.storage import Storage, is_uri

    for folder in args.folders:
        if is_uri(folder):
            Storage(folder)  # an unknown scheme: one line, exit 2
        elif not Path(folder).is_dir():
            raise CliError(f"report: sweep folder {folder!r} not found")
    out = check_folder(args.output, "-o/--output")
    for page in args.check_page:
        if not Path(page).is_file():
            raise CliError(f"report: --check-page {page!r} not found")
    write_report(args.folders, out)
    print(f"written: {out / 'report.md'}")
    written = (out / FIGURES_FILE).resolve()
    for page in args.check_page:
        if written not in page_sources(page).values():
            raise CliError(
                f"report: --check-page {page} quotes no figures of this report ({written} is "
                "not among the figures files it names): it would check other reports"
            )
        problems = check_page(page)
        if problems:
            raise CliError(
                f"report: {len(problems)} figure(s) on {page} differ from the reports: "
                + "; ".join(problems)
            )
        print(f"checked: every figure {page} quotes is the report's")
    return 0
