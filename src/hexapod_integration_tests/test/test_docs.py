"""The repository's documentation holds together: links resolve, the contract is its own.

* Every relative Markdown link in the top README, ``docs/*.md``, the package READMEs and
  ``training/README.md`` points at a file (or folder) that exists; a ``#fragment`` must
  name a heading of the target Markdown file (GitHub's anchor rules).
* Nothing under ``src/``, ``training/``, ``benchmarks/``, and no README, refers
  to the upper-case design file that lived outside the repository: the contract is
  ``docs/design.md`` (cite it as ``docs/design.md §N``).

Pure file reading; no ROS, no timing.
"""

from __future__ import annotations

import functools
import os
import pathlib
import re
import urllib.parse

import pytest

from workspace_root import REPO_ROOT

ROOT = REPO_ROOT
DESIGN = ROOT / 'docs' / 'design.md'

#: The Markdown files whose links are checked.
LINKED_DOCS = sorted({ROOT / 'README.md', ROOT / 'training' / 'README.md',
                      *ROOT.glob('docs/*.md'), *ROOT.glob('src/*/README.md')})

#: The old name, as a word: ``DESIGN.md``, and ``DESIGN §7`` / ``DESIGN names`` alike.
OLD_DESIGN = re.compile(r'\bDESIGN(?:\.md)?\b')
SCANNED_TREES = ('src', 'training', 'benchmarks')
TEXT_SUFFIXES = {'.py', '.md', '.rst', '.txt', '.xml', '.yaml', '.yml', '.cfg', '.toml',
                 '.ini', '.json', '.service', '.sh', '.urdf'}
SKIPPED_DIRS = {'__pycache__', '.pytest_cache', '.hypothesis', 'build', 'install', 'log'}

_FENCE = re.compile(r'^\s*(```|~~~)')
_CODE_SPAN = re.compile(r'`[^`\n]*`')
_INLINE_LINK = re.compile(r'!?\[[^\]\n]*\]\(\s*<?([^)\s>]+)>?(?:\s+"[^"]*")?\s*\)')
_REFERENCE_DEF = re.compile(r'^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+"[^"]*")?\s*$')
_HEADING = re.compile(r'^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$')
_SCHEME = re.compile(r'^[a-zA-Z][a-zA-Z0-9+.-]*:')


def _rel(path: pathlib.Path) -> str:
    return path.relative_to(ROOT).as_posix()


def _prose_lines(text: str):
    """(line number, line) outside fenced code blocks, code spans blanked."""
    fenced = False
    for number, line in enumerate(text.splitlines(), start=1):
        if _FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            yield number, _CODE_SPAN.sub('code', line)


def _links(path: pathlib.Path) -> list[tuple[int, str]]:
    """(line number, target) of every inline link, image and reference definition."""
    found = []
    for number, line in _prose_lines(path.read_text(encoding='utf-8')):
        found += [(number, m.group(1)) for m in _INLINE_LINK.finditer(line)]
        ref = _REFERENCE_DEF.match(line)
        if ref:
            found.append((number, ref.group(1)))
    return found


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: markup dropped, lower case, punctuation removed,
    spaces to hyphens."""
    text = re.sub(r'!?\[([^\]]*)\]\([^)]*\)', r'\1', heading)
    text = text.replace('`', '').lower()
    text = re.sub(r'[^\w\- ]', '', text)
    return text.replace(' ', '-')


def _anchors(path: pathlib.Path) -> set[str]:
    """Every heading anchor of a Markdown file (repeats get -1, -2, ... as on GitHub)."""
    anchors: set[str] = set()
    seen: dict[str, int] = {}
    fenced = False
    for line in path.read_text(encoding='utf-8').splitlines():
        if _FENCE.match(line):
            fenced = not fenced
            continue
        heading = None if fenced else _HEADING.match(line)
        if heading:
            slug = _slug(heading.group(2))
            count = seen.get(slug, 0)
            seen[slug] = count + 1
            anchors.add(slug if count == 0 else f'{slug}-{count}')
    return anchors


def _link_problem(doc: pathlib.Path, target: str) -> str | None:
    """Why a relative link of ``doc`` is broken, or None (external links are not checked)."""
    if _SCHEME.match(target) or target.startswith('//'):
        return None
    raw_path, _, fragment = target.partition('#')
    path = urllib.parse.unquote(raw_path)
    if path.startswith('/'):
        return 'absolute path (use a link relative to this file)'
    resolved = (doc.parent / path).resolve() if path else doc
    if not resolved.exists():
        return f'{resolved} does not exist'
    if fragment and resolved.suffix == '.md':
        if urllib.parse.unquote(fragment).lower() not in _anchors(resolved):
            return f"'{resolved.name}' has no heading with anchor #{fragment}"
    return None


def test_the_design_contract_is_in_the_repository() -> None:
    text = DESIGN.read_text(encoding='utf-8')
    assert 'authoritative' in text.split('\n## ', 1)[0], 'the note at the top is missing'
    numbered = [int(m.group(1)) for m in re.finditer(r'^## (\d+)\. ', text, re.MULTILINE)]
    assert numbered == list(range(1, len(numbered) + 1)), numbered
    assert (ROOT / 'LICENSE').read_text(encoding='utf-8').lstrip().startswith('Apache License')


@pytest.mark.parametrize('doc', LINKED_DOCS, ids=_rel)
def test_relative_links_resolve(doc: pathlib.Path) -> None:
    broken = [f'{_rel(doc)}:{number}: ({target}) {problem}'
              for number, target in _links(doc)
              for problem in [_link_problem(doc, target)] if problem]
    assert not broken, 'broken links:\n' + '\n'.join(broken)


def _scanned_files() -> list[pathlib.Path]:
    """The top-level READMEs and every text file of the scanned trees (these hold the
    package READMEs too), pruning caches and hidden folders without walking them."""
    files = set(ROOT.glob('README*.md'))
    for tree in SCANNED_TREES:
        for folder, dirs, names in os.walk(ROOT / tree):
            dirs[:] = [d for d in dirs if d not in SKIPPED_DIRS and not d.startswith('.')
                       and not d.endswith('.egg-info')]
            files.update(pathlib.Path(folder) / n for n in names
                         if pathlib.Path(n).suffix in TEXT_SUFFIXES)
    files.discard(pathlib.Path(__file__).resolve())
    return sorted(files)


@functools.lru_cache(maxsize=1)
def _old_design_references() -> tuple[tuple[str, int, str], ...]:
    found = []
    for path in _scanned_files():
        text = path.read_text(encoding='utf-8', errors='replace')
        for number, line in enumerate(text.splitlines(), start=1):
            if OLD_DESIGN.search(line):
                found.append((_rel(path), number, line.strip()))
    return tuple(found)


def test_nothing_refers_to_the_old_design_file() -> None:
    unexpected = [f'{path}:{number}: {line}'
                  for path, number, line in _old_design_references()]
    assert not unexpected, ('cite docs/design.md (docs/design.md §N in code, a relative link '
                            'in Markdown) instead:\n' + '\n'.join(unexpected))
