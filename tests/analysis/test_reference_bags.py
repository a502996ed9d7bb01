"""The reference bags in bags/: rosbag2 bags an independent reader opens, whose analysis gives
the figures bags/README.md states; the runs recorded before bldc_interfaces (and before the
speed loop's integral took the Hall angle, tests/fixtures/legacy_bags/) read through the legacy
reader give the figures their README states."""

from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader

from bldc_sim_pkg.analysis.bag_source import run_from_bag
from bldc_sim_pkg.analysis.compare import analyse, comparison_rows, headline, markdown_table

BAGS = Path(__file__).parents[2] / 'bags'
LEGACY = Path(__file__).parents[1] / 'fixtures' / 'legacy_bags'


def test_the_reference_bags_give_the_figures_their_readme_states():
    analyses = [analyse(run_from_bag(BAGS / name)) for name in ('rated_3hall', 'rated_6hall')]
    assert all(a.valid for a in analyses)
    assert markdown_table(comparison_rows(analyses)) in (BAGS / 'README.md').read_text(), (
        'bags/README.md does not state what the bags give: run bags/make_reference_bags.py')
    assert 'p-p ripple 6-Hall vs 3-Hall: -15.3 %' in headline(analyses)


def test_an_independent_reader_opens_them():
    for name in ('rated_3hall', 'rated_6hall'):
        with Reader(BAGS / name) as reader:
            topics = {c.topic for c in reader.connections}
            assert topics == {'/telemetry', '/plant_description', '/commutator_description',
                              '/hall', '/gates'}
            assert sum(1 for _ in reader.messages()) > 60


def test_a_legacy_recording_reads_as_the_typed_ones_do():
    for name in ('rated_3hall', 'rated_6hall'):
        typed, legacy = run_from_bag(BAGS / name), run_from_bag(LEGACY / name)
        assert typed.columns.keys() == legacy.columns.keys()
        for column, values in typed.columns.items():
            assert values.dtype == legacy.columns[column].dtype, column
            assert legacy.columns[column].shape == legacy.columns['t'].shape, column
        assert np.all(np.diff(legacy.columns['t']) > 0)
        assert typed.params == legacy.params and typed.hall_count == legacy.hall_count


def test_a_legacy_recording_compares_as_it_did():
    analyses = [analyse(run_from_bag(LEGACY / name)) for name in ('rated_3hall', 'rated_6hall')]
    assert markdown_table(comparison_rows(analyses)) in (LEGACY / 'README.md').read_text()
    assert 'p-p ripple 6-Hall vs 3-Hall: -14.3 %' in headline(analyses)
