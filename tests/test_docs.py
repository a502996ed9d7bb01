"""The docs stay true: generated tables current, relative links resolving, the front page short,
and every plant option and node parameter named where it belongs."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest
import sync_doc_tables

from bldc_commutator_pkg import SPECS, CurrentLoopParams
from bldc_commutator_pkg.control.drive import COMMUTATOR_NODE_SPECS
from bldc_sim_pkg.cosim.plant_run import NODE_OPTIONS, PLANT_RUN_SPECS
from bldc_sim_pkg.plant import PARAM_SPECS, PlantOptions

ROOT = Path(__file__).parents[1]
README = ROOT / 'README.md'
PAGES = sorted((ROOT / 'docs').glob('*.md'))
DOCUMENTS = [README, *PAGES]
README_MAX_LINES = 300
FENCE = re.compile(r'^\s*(```|~~~)')
LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')
INLINE_CODE = re.compile(r'`[^`]*`')


def text_of(name: str) -> str:
    return (ROOT / name).read_text()


def prose_lines(text: str) -> list[str]:
    """The lines outside fenced code blocks."""
    lines, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            lines.append(line)
    return lines


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lowercase, punctuation other than '-' and '_' dropped,
    spaces to '-'."""
    return re.sub(r'[^\w\- ]', '', heading.strip().lower()).replace(' ', '-')


def anchors(path: Path) -> set[str]:
    """Every heading's anchor in a Markdown file (a repeated heading gets -1, -2, ...)."""
    found: set[str] = set()
    seen: dict[str, int] = {}
    for line in prose_lines(path.read_text()):
        m = re.match(r'^#{1,6}\s+(.*?)\s*#*\s*$', line)
        if not m:
            continue
        base = slug(m.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        found.add(base if n == 0 else f'{base}-{n}')
    return found


def links(path: Path) -> list[str]:
    """The link targets in a Markdown file's prose (not in code blocks or inline code)."""
    found = []
    for line in prose_lines(path.read_text()):
        found += LINK.findall(INLINE_CODE.sub('', line))
    return found


# (a) generated tables ---------------------------------------------------------------------------
def test_every_page_with_generated_tables_exists():
    for page in sync_doc_tables.PAGES:
        assert (ROOT / page).is_file(), f'{page} is missing (tests/sync_doc_tables.py PAGES)'


def table_after_marker(text: str, name: str) -> str:
    """The lines starting with '|' right after a table's marker ('' if there is no marker)."""
    _, marker, rest = text.partition(f'<!-- table: {name} -->\n')
    rows = []
    for line in rest.splitlines() if marker else []:
        if not line.startswith('|'):
            break
        rows.append(line)
    return '\n'.join(rows)


@pytest.mark.parametrize('page', sorted(sync_doc_tables.PAGES))
def test_the_generated_tables_are_current(page):
    text = text_of(page)
    tables = sync_doc_tables.generated_tables()
    stale = [name for name in sync_doc_tables.PAGES[page]
             if table_after_marker(text, name) != tables[name]]
    assert not stale, (f'{page} is out of date ({", ".join(stale)}): run '
                       '.venv/bin/python tests/sync_doc_tables.py')
    assert sync_doc_tables.sync(text, page, tables) == text


def test_no_other_document_has_a_table_marker():
    for path in DOCUMENTS:
        page = path.relative_to(ROOT).as_posix()
        if page not in sync_doc_tables.PAGES:
            assert not sync_doc_tables.MARKER.search(path.read_text()), (
                f'{page} has a generated-table marker, but tests/sync_doc_tables.py PAGES does '
                'not list it')


# (b) links ------------------------------------------------------------------------------------
def test_slugs_follow_github():
    assert slug('Safety: interlock and Hall faults') == 'safety-interlock-and-hall-faults'
    assert slug('Where 6 Halls help: `bldc_map`') == 'where-6-halls-help-bldc_map'
    assert slug("Which figure is the paper's") == 'which-figure-is-the-papers'
    assert slug('Fidelity options (all ideal by default)') == (
        'fidelity-options-all-ideal-by-default')


@pytest.mark.parametrize('path', DOCUMENTS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(path):
    bad = []
    for target in links(path):
        if re.match(r'^[a-z][a-z0-9+.-]*:', target):      # https:, mailto:, ...
            continue
        file_part, _, anchor = target.partition('#')
        linked = (path.parent / file_part).resolve() if file_part else path
        if not linked.exists():
            bad.append(f'{target}: no such file')
            continue
        if anchor:
            if linked.suffix != '.md' or not linked.is_file():
                bad.append(f'{target}: an anchor into a file that is not Markdown')
            elif anchor not in anchors(linked):
                bad.append(f'{target}: no heading with anchor #{anchor} in {linked.name}')
    assert not bad, f'{path.relative_to(ROOT)}: broken links:\n  ' + '\n  '.join(bad)


def test_the_front_page_links_every_docs_page():
    targets = {t.partition('#')[0] for t in links(README)}
    missing = [p.name for p in PAGES if f'docs/{p.name}' not in targets]
    assert not missing, f'README.md links no {", ".join(missing)}'


# (c) the front page ---------------------------------------------------------------------------
def test_the_front_page_is_short():
    n = len(README.read_text().splitlines())
    assert n <= README_MAX_LINES, (f'README.md has {n} lines, at most {README_MAX_LINES}: move '
                                   'the reference into docs/')


# (d) everything named where it belongs --------------------------------------------------------
def test_the_plant_page_names_every_parameter_and_option():
    text = text_of('docs/plant-model.md')
    for spec in PARAM_SPECS:
        assert f'| `{spec.name}` |' in text, f'docs/plant-model.md lacks parameter {spec.name}'
    for field in dataclasses.fields(PlantOptions):
        assert f'| `{field.name}` |' in text, f'docs/plant-model.md lacks option {field.name}'


def test_the_nodes_page_names_every_node_parameter():
    page = 'docs/nodes-and-protocol.md'
    text = text_of(page)
    for spec in [*NODE_OPTIONS, *PLANT_RUN_SPECS.values()]:
        assert f'| `{spec.name}` |' in text, f'{page}: the plant node lacks {spec.name}'
    for name in COMMUTATOR_NODE_SPECS:
        assert f'| `{name}` |' in text, f'{page}: the commutator node lacks {name}'


def test_the_commutator_page_carries_every_table():
    from bldc_commutator_pkg.control.docs_tables import all_markdown
    text = text_of('docs/commutator.md')
    for name, table in all_markdown().items():
        assert table in text, (f'docs/commutator.md is out of date: {name} (run '
                               '.venv/bin/python tests/sync_doc_tables.py)')
    for name in [*SPECS, *(f.name for f in dataclasses.fields(CurrentLoopParams))]:
        assert f'| `{name}` |' in text, f'docs/commutator.md lacks parameter {name}'


def test_the_guide_shows_its_example_as_it_is():
    page = text_of('docs/write-your-own-commutator.md')
    code = text_of('docs/examples/six_step_commutator.py')
    assert f'```python\n{code}```\n' in page
    assert len(code.splitlines()) <= 80


def test_the_layout_page_names_every_folder_and_every_path_it_names_exists():
    layout = text_of('docs/layout.md')
    named = set(re.findall(r'`([^`\s]+)`', layout))
    folders = {f'{p.relative_to(ROOT)}/' for root in sync_doc_tables.PACKAGE_ROOTS
               for p in [ROOT / root, *(ROOT / root).rglob('*')]
               if p.is_dir() and p.name != '__pycache__'}
    folders |= {f'tests/{p.name}/' for p in (ROOT / 'tests').iterdir()
                if p.is_dir() and p.name not in ('__pycache__', '.hypothesis')}
    folders |= {f'{p.name}/' for p in ROOT.iterdir() if p.is_dir() and p.name in
                ('bags', 'docs', 'bldc_interfaces')}
    missing = sorted(folders - named)
    assert not missing, f'docs/layout.md names no {", ".join(missing)}'
    rooted = [n for n in named if '/' in n and '*' not in n
              and n.split('/')[0] in ('bags', 'docs', 'tests', 'bldc_interfaces',
                                      'bldc_commutator_pkg', 'bldc_sim_pkg')]
    gone = sorted(n for n in rooted if not (ROOT / n).exists())
    assert not gone, f'docs/layout.md names paths that do not exist: {", ".join(gone)}'
