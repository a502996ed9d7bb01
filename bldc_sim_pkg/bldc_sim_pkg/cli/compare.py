"""bldc_compare: two or more recorded runs in, the ripple comparison table and a report with
plots out. The first bag is the reference the changes are given against.

Every warning about a run (one that never settled, missed its set-point, or was recorded in
part only) is printed on stderr. Exit 0 when the first two runs were compared, 1 when one of
them did not do what was asked and no change could be computed, 2 for a mistake (a missing or
damaged bag, one without telemetry, one of two drives mixed on one domain)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from ..analysis.bag_source import run_from_bag
from ..analysis.compare import (
    Analysis,
    compare,
    compared,
    comparison_rows,
    headline,
    point_differences,
    text_table,
)
from ..analysis.report import write_report
from ..analysis.runs import RunError, motor_differences
from ..argtypes import OneLineParser, nonnegative_float, user_error
from ..bag import BagError
from ..bag.errors import one_line
from .options import add_output
from .stopping import interruptible


def parse_args(argv: list[str]):
    ap = OneLineParser(prog='bldc_compare', description=__doc__)
    ap.add_argument('bags', nargs='+', type=Path, help='bag directories (or bare .mcap files)')
    ap.add_argument('--labels', default=None,
                    help='comma-separated names for the runs (default: the commutation mode)')
    ap.add_argument('--namespace', default=None,
                    help='the drive to analyse when a bag holds several (e.g. /left_wheel)')
    ap.add_argument('--start', type=nonnegative_float, default=None,
                    help='analyse from this time [s] instead of the detected steady state')
    ap.add_argument('--end', type=nonnegative_float, default=None,
                    help='analyse up to this time [s] (with --start)')
    add_output(ap, 'write report.md and its plots into this folder (created)', old=('--out',))
    args = ap.parse_args(argv)
    if len(args.bags) < 2:
        ap.error('a comparison needs two or more bags')
    labels = args.labels.split(',') if args.labels else [None] * len(args.bags)
    if len(labels) != len(args.bags):
        ap.error(f'--labels names {len(labels)} runs for {len(args.bags)} bags')
    if args.end is not None and (args.start is None or args.end <= args.start):
        ap.error('--end needs a --start before it')
    args.labels = labels
    return args


@interruptible
def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        runs = [run_from_bag(path, label=label, namespace=args.namespace)
                for path, label in zip(args.bags, args.labels, strict=True)]
        if len({run.label for run in runs}) != len(runs):      # e.g. two 6-Hall runs
            runs = [dataclasses.replace(run, label=f'{run.label} ({path.name})')
                    for run, path in zip(runs, args.bags, strict=True)]
        window = {} if args.start is None else {'t_start': args.start, 't_end': args.end}
        analyses = compare(runs, same_motor=False, **window)
    except (BagError, RunError) as exc:
        return user_error('bldc_compare', one_line(exc))
    except OSError as exc:
        return user_error('bldc_compare', f'{exc.filename or ""}: {exc.strerror or exc}')
    # Comparing other motors or other points can be the aim: said, never silent, not refused.
    for line in motor_differences(runs) + point_differences(analyses):
        print(f'note: {line}')
    for line in run_warnings(analyses):
        print(f'bldc_compare: warning: {line}', file=sys.stderr)
    print(text_table(comparison_rows(analyses)))
    print(headline(analyses))
    if args.output is not None:
        report = write_report(analyses, args.output, title='Ripple comparison',
                              notes=[f'bags: {", ".join(str(b) for b in args.bags)}'])
        print(f'report: {report}')
    return 0 if compared(analyses) else 1


def run_warnings(analyses: list[Analysis]) -> list[str]:
    """Each run's warnings, its label first: those that keep it from being compared, and a
    recording of a part of its run (its figures are of what was recorded)."""
    lines = [f'{a.run.label}: {w}' for a in analyses for w in a.warnings]
    for a in analyses:
        partial = a.run.notes.get('partial') or []
        if partial:
            lines.append(f'{a.run.label}: {a.run.source} is a part of its run only '
                         f'({"; ".join(partial)}): the figures are of what was recorded')
    return lines


if __name__ == '__main__':
    sys.exit(main())
