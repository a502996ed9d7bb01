"""The README names every parameter the two nodes declare beyond the library's tables."""

from pathlib import Path

from bldc_commutator_pkg import commutator_node
from bldc_sim_pkg.nodes import plant_node

README = (Path(__file__).parents[2] / 'README.md').read_text()


def test_the_readme_names_every_node_parameter():
    for name in plant_node.NODE_SPECS:
        assert f'| `{name}` |' in README, f'README.md: the plant node table lacks {name}'
    for name in commutator_node.NODE_SPECS:
        assert f'`{name}`' in README, f'README.md: the commutator node lacks {name}'
