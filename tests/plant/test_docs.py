"""The README carries the parameter table rendered from PARAM_SPECS, and every option."""

import dataclasses
from pathlib import Path

from bldc_sim_pkg.plant import PlantOptions
from bldc_sim_pkg.plant.params import parameter_table_markdown

README = Path(__file__).parents[2] / 'README.md'


def test_readme_has_the_current_parameter_table():
    assert parameter_table_markdown() in README.read_text(), (
        'README.md is out of date: run tests/sync_readme_tables.py')


def test_readme_names_every_plant_option():
    text = README.read_text()
    for field in dataclasses.fields(PlantOptions):
        assert f'| `{field.name}` |' in text, f'README.md lacks option {field.name}'
