"""Comparing runs: the table, the report and its plots, and refusals of what cannot be compared."""

import re
from pathlib import Path

import pytest
from test_metrics import closed_loop

from bldc_sim_pkg.analysis.compare import (
    compare,
    comparison_rows,
    headline,
    text_table,
)
from bldc_sim_pkg.analysis.report import write_report
from bldc_sim_pkg.analysis.runs import RunError, from_samples
from bldc_sim_pkg.cli import compare as compare_cli
from bldc_sim_pkg.plant import load_params


@pytest.fixture(scope='module')
def rated_runs():
    runs = []
    for hall_count in (3, 6):
        samples, params = closed_loop(hall_count, 0.6)
        runs.append(from_samples(f'{hall_count}-Hall', samples, params, hall_count,
                                 speed_setpoint=params.rated_speed))
    return runs


def test_the_rated_point_comparison_and_report(rated_runs, tmp_path):
    analyses = compare(rated_runs)
    assert all(a.valid for a in analyses)
    line = headline(analyses)
    assert 'p-p ripple 6-Hall vs 3-Hall: -15.' in line and '-17 %' in line
    table = text_table(comparison_rows(analyses))
    assert 'copper loss' in table and 'efficiency' in table
    report = write_report(analyses, tmp_path / 'report', title='rated point')
    text = report.read_text()
    assert 'eq. 9 x I' in text and line in text
    for png in ('torque_vs_angle.png', 'commutation_currents.png', 'spectrum.png'):
        assert (tmp_path / 'report' / png).stat().st_size > 10_000
        assert png in text


def test_runs_of_different_motors_are_not_compared(rated_runs):
    samples, params = closed_loop(6, 0.05, load_params(resistance=0.3))
    other = from_samples('6-Hall', samples, params, 6, source='other.bag')
    with pytest.raises(RunError, match=r"other.bag and 3-Hall are runs of different motors "
                                       r"\(resistance 0.2 vs 0.3\)"):
        compare([rated_runs[0], other])


def test_a_run_without_torque_data_is_refused(rated_runs):
    columns = dict(rated_runs[0].columns)
    del columns['torque']
    with pytest.raises(RunError, match='no torque data'):
        from_samples('x', columns, load_params(), 3, source='x.bag')


def test_one_run_is_not_a_comparison(rated_runs):
    with pytest.raises(RunError, match='two or more runs'):
        compare(rated_runs[:1])


def test_a_run_that_never_settles_is_reported_as_such():
    samples, params = closed_loop(3, 0.1)
    analyses = compare([from_samples('a', samples, params, 3),
                        from_samples('b', samples, params, 3)])
    assert analyses[0].figures is None and 'never reached steady state' in analyses[0].warnings[0]
    assert headline(analyses).startswith('no comparison')


def test_the_command_writes_its_report_into_output(tmp_path, capsys):
    bags = Path(__file__).parents[2] / 'bags'
    report = tmp_path / 'report'
    code = compare_cli.main([str(bags / 'rated_3hall'), str(bags / 'rated_6hall'),
                             '-o', str(report)])
    out = capsys.readouterr().out
    assert code == 0 and 'p-p ripple 6-Hall vs 3-Hall: -15.' in out
    assert f'report: {report / "report.md"}' in out
    assert (report / 'torque_vs_angle.png').stat().st_size > 10_000


def test_runs_at_other_operating_points_are_compared_but_said_to_differ(rated_runs):
    from bldc_sim_pkg.analysis.compare import point_differences
    same = compare(rated_runs)
    assert point_differences(same) == []              # 3 vs 6 Halls at the rated point
    samples, params = closed_loop(6, 0.6, speed=150.0)
    slower = from_samples('6-Hall at 150', samples, params, 6, speed_setpoint=150.0)
    lines = point_differences(compare([rated_runs[0], slower]))
    # (the speed loop settles onto 150 from below: 149.9 or 150.0 in the window)
    assert len(lines) == 1 and re.search(r'mean speed 1(49\.9|50\.0) ', lines[0]) \
        and '-10.' in lines[0], lines


def test_the_command_says_above_the_table_when_the_runs_differ_and_compares_all_the_same(
        tmp_path, capsys):
    from test_bag_source import write_bag
    bags = Path(__file__).parents[2] / 'bags'
    samples, params = closed_loop(6, 0.6, speed=150.0)
    write_bag(tmp_path / 'at_150', samples, params, 6)
    other, other_params = closed_loop(6, 0.6, load_params(resistance=0.3))
    write_bag(tmp_path / 'other_motor', other, other_params, 6)
    code = compare_cli.main([str(bags / 'rated_6hall'), str(tmp_path / 'at_150'),
                             str(tmp_path / 'other_motor')])
    captured = capsys.readouterr()
    out = captured.out
    head, table = out.split('figure ', 1)
    notes = head.splitlines()
    assert 'p-p ripple' in out and 'copper loss' in table
    # The run at 150 rad/s was described with the rated set-point: it missed it, so no change
    # is computed; the warning the last line refers to is on stderr, and the exit code is 1.
    assert code == 1 and 'no comparison: 6-Hall (at_150) did not do what was asked' in out
    assert re.fullmatch(r'bldc_compare: warning: 6-Hall \(at_150\): speed not reached: '
                        r'1(49\.9|50\.0) rad/s against the set-point 167\.6', captured.err.strip())
    assert any(re.search(r'mean speed 1(49\.9|50\.0) ', n) and 'not the same operating point'
               in n for n in notes)
    assert any('runs of different motors (resistance 0.2 vs 0.3)' in n for n in notes), notes
    assert all(n.startswith('note: ') for n in notes)
    # The reference bags are one point and one motor: nothing to say.
    compare_cli.main([str(bags / 'rated_3hall'), str(bags / 'rated_6hall')])
    assert 'note:' not in capsys.readouterr().out
