"""Rewrite the generated tables of the docs pages from the data (specs and commutation tables).

Each generated table sits in its page right after a marker line `<!-- table: NAME -->`, and
PAGES says which tables each page carries. tests/test_docs.py fails when a table is out of
date; this script brings every page back in step:

    .venv/bin/python tests/sync_doc_tables.py
"""

from __future__ import annotations

import ast
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from bldc_commutator_pkg.control.docs_tables import all_markdown
from bldc_commutator_pkg.interface.specs import Spec, markdown_table

ROOT = Path(__file__).parents[1]
# page (relative to the repository) -> the generated tables it carries, in page order
PAGES: dict[str, tuple[str, ...]] = {
    'docs/plant-model.md': ('plant_params', 'plant_options'),
    'docs/commutator.md': ('six_state', 'twelve_state', 'commutator_params',
                           'speed_loop_params', 'current_loop_params'),
    'docs/nodes-and-protocol.md': ('plant_node_params', 'plant_node_live',
                                   'commutator_node_params', 'commutator_node_live'),
    'docs/base.md': ('base_params', 'base_node_params'),
    'docs/messages.md': tuple(f'msg_{p.stem}' for p in sorted(
        (ROOT / 'bldc_interfaces' / 'msg').glob('*.msg'))),
    'docs/layout.md': ('modules',),
}
# The Python packages whose every module docs/layout.md lists.
PACKAGE_ROOTS = ('bldc_commutator_pkg/bldc_commutator_pkg', 'bldc_sim_pkg/bldc_sim_pkg')
SENTENCE = re.compile(r'(.+?\.)(?:\s|$)')
MARKER = re.compile(r'^<!-- table: ([\w-]+) -->$', re.MULTILINE)


def live_table(specs: Iterable[Spec]) -> str:
    """The parameters a node lets change while it runs (the others are read-only)."""
    names = ', '.join(f'`{spec.name}`' for spec in specs if not spec.read_only)
    return f'| live: a change at run time takes effect |\n| --- |\n| {names} |'


def _plant_node_specs() -> list[Spec]:
    from bldc_sim_pkg.cosim.plant_run import NODE_OPTIONS, PLANT_RUN_SPECS
    return [*NODE_OPTIONS, *PLANT_RUN_SPECS.values()]


def _plant_node_live() -> str:
    from bldc_sim_pkg.plant import PARAM_SPECS
    return live_table([*PARAM_SPECS, *_plant_node_specs()])


def _commutator_node_specs() -> list[Spec]:
    from bldc_commutator_pkg.control.drive import COMMUTATOR_NODE_SPECS
    return list(COMMUTATOR_NODE_SPECS.values())


def _commutator_node_live() -> str:
    from bldc_commutator_pkg.control.drive import COMMUTATOR_PARAMETER_SPECS
    return live_table(COMMUTATOR_PARAMETER_SPECS.values())


def message_table(path: Path) -> str:
    """A .msg file as a table: each field and constant with its type and its comment (the
    unit in brackets where the file gives one)."""
    rows = ['| field | type | meaning |', '| --- | --- | --- |']
    for raw in path.read_text().splitlines():
        line, _, comment = raw.partition('#')
        line, comment = line.strip(), comment.strip()
        if not line:
            continue
        kind, _, rest = line.partition(' ')
        rest = rest.strip()
        if '=' in rest:                                        # a constant
            name, _, value = (part.strip() for part in rest.partition('='))
            rows.append(f'| `{name}` = {value} | {kind}, constant | {comment} |')
        else:
            rows.append(f'| `{rest}` | {kind.replace("|", "")} | {comment} |')
    return '\n'.join(rows)


def module_summary(path: Path) -> str:
    """The first sentence of a module's docstring, on one line."""
    doc = ast.get_docstring(ast.parse(path.read_text())) or ''
    paragraph = ' '.join(doc.split('\n\n')[0].split())
    found = SENTENCE.match(paragraph)
    return (found.group(1) if found else paragraph.rstrip(':')).replace('|', '\\|')


def modules_table() -> str:
    """Every module of the packages (not __init__ or __main__) with its docstring's first
    sentence: the layout page's part that cannot go stale."""
    rows = ['| module | what |', '| --- | --- |']
    for root in PACKAGE_ROOTS:
        for path in sorted((ROOT / root).rglob('*.py')):
            if path.name not in ('__init__.py', '__main__.py'):
                rows.append(f'| `{path.relative_to(ROOT)}` | {module_summary(path)} |')
    return '\n'.join(rows)


def generated_tables() -> dict[str, str]:
    """Every generated table by name."""
    from bldc_sim_pkg.plant.options import option_table_markdown
    from bldc_sim_pkg.plant.params import parameter_table_markdown
    makers: dict[str, Callable[[], str]] = {
        'plant_params': parameter_table_markdown,
        'plant_options': option_table_markdown,
        'plant_node_params': lambda: markdown_table(_plant_node_specs()),
        'plant_node_live': _plant_node_live,
        'commutator_node_params': lambda: markdown_table(_commutator_node_specs()),
        'commutator_node_live': _commutator_node_live,
        'modules': modules_table,
    }
    from bldc_sim_pkg.base.params import markdown_tables
    messages = {f'msg_{p.stem}': message_table(p) for p in sorted(
        (ROOT / 'bldc_interfaces' / 'msg').glob('*.msg'))}
    return {**{name: make() for name, make in makers.items()}, **all_markdown(),
            **markdown_tables(), **messages}


def sync(text: str, page: str, tables: dict[str, str]) -> str:
    """`text` (the page `page`) with each of its generated tables rewritten; SystemExit if a
    marker is missing, or one names a table the page does not carry."""
    wanted = PAGES[page]
    found = MARKER.findall(text)
    for name in found:
        if name not in wanted:
            raise SystemExit(f'{page}: marker of table {name!r}, which this page does not carry '
                             f'(its tables: {", ".join(wanted)}; see PAGES in {__file__})')
    for name in wanted:
        marker = f'<!-- table: {name} -->'
        if found.count(name) != 1:
            raise SystemExit(f'{page}: needs exactly one marker {marker}, has {found.count(name)}')
        # The marker, then the table: every following line that starts with '|'.
        block = f'{marker}\n{tables[name]}\n'
        text = re.sub(re.escape(marker) + r'\n(\|[^\n]*\n)*', lambda _, b=block: b, text)
    return text


def main() -> int:
    tables = generated_tables()
    for page in PAGES:
        path = ROOT / page
        text = path.read_text()
        new = sync(text, page, tables)
        if new != text:
            path.write_text(new)
            print(f'{page}: tables rewritten')
    return 0


if __name__ == '__main__':
    sys.exit(main())
