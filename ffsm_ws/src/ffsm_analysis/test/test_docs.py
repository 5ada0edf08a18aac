"""The documentation site (``mkdocs.yml``, ``docs/``) builds with warnings as errors.

``mkdocs build --strict`` fails on a broken link or anchor, a page missing from the nav, a
figure that is not there, or an API entry (``::: module``) mkdocstrings cannot resolve; the
negative test proves that a broken link really fails this build (a check that cannot fail is
none). The Python API page must list every module of the ROS-free core (``.importlinter``), so
a new module reaches the reference.

Needs ``mkdocs`` and ``mkdocstrings-python`` (pinned in requirements.txt); skipped, saying so,
without them (a ROS install where only rosdep keys were installed).
"""

import configparser
import importlib.util
from pathlib import Path
import re
import shutil
import subprocess
import sys

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[4]
CONFIG = ROOT / 'mkdocs.yml'
PACKAGE = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec('mkdocs') is None or importlib.util.find_spec('mkdocstrings') is None
    or not CONFIG.is_file(),
    reason='mkdocs / mkdocstrings-python not installed (pip; requirements.txt), or no mkdocs.yml '
           f'at {CONFIG}')


def _build(config: Path, site: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'mkdocs', 'build', '--strict', '-f', str(config),
                           '-d', str(site)], capture_output=True, text=True, timeout=300,
                          cwd=config.parent)


def test_site_builds_strict_with_every_page(tmp_path):
    done = _build(CONFIG, tmp_path / 'site')
    assert done.returncode == 0, done.stderr[-4000:]
    nav = yaml.safe_load(CONFIG.read_text())['nav']

    def pages(entries):
        for e in entries:
            for v in e.values():
                yield from (pages(v) if isinstance(v, list) else [v])

    listed = set(pages(nav))
    assert listed == {p.name for p in (ROOT / 'docs').glob('*.md')}     # nothing orphaned
    for page in listed:
        out = tmp_path / 'site' / ('index.html' if page == 'index.md'
                                   else Path(page).stem + '/index.html')
        assert out.is_file(), page
    api = (tmp_path / 'site' / 'api' / 'index.html').read_text()
    for name in ('ffsm_analysis.capacity.mlcc.evaluate_mlcc',
                 'ffsm_analysis.capacity.mlcc.repeated_line_search',
                 'ffsm_analysis.scenario.problem.Problem'):
        assert f'id="{name}"' in api, name                          # rendered, not just named


def test_api_page_lists_every_core_module():
    cfg = configparser.ConfigParser()
    cfg.read(PACKAGE / '.importlinter')
    layers = cfg['importlinter:contract:core-without-ros']['source_modules'].split()
    core = {f'{layer}.{f.stem}' for layer in layers
            for f in (PACKAGE / layer.replace('.', '/')).glob('*.py') if f.stem != '__init__'}
    assert len(core) > 30, core
    documented = set(re.findall(r'^::: (\S+)', (ROOT / 'docs' / 'api.md').read_text(), re.M))
    cli = {m for m in core if m.startswith('ffsm_analysis.cli.')}       # command lines
    missing = sorted(core - documented - cli)
    assert not missing, f'docs/api.md lacks {missing}'
    assert documented <= core, f'docs/api.md names what is not there: {documented - core}'


def test_a_broken_link_fails_the_build(tmp_path):
    """The same configuration on a copy of the pages plus one dead link must fail."""
    docs = tmp_path / 'docs'
    shutil.copytree(ROOT / 'docs', docs, symlinks=False)
    (docs / 'limitations.md').write_text((docs / 'limitations.md').read_text()
                                         + '\nSee [the missing page](no_such_page.md).\n')
    cfg = yaml.safe_load(CONFIG.read_text())
    cfg['docs_dir'] = str(docs)
    for handler in cfg['plugins']:
        if isinstance(handler, dict) and 'mkdocstrings' in handler:
            py = handler['mkdocstrings']['handlers']['python']
            py['paths'] = [str(ROOT / p) for p in py['paths']]
    broken = tmp_path / 'mkdocs.yml'
    broken.write_text(yaml.safe_dump(cfg, allow_unicode=True))
    done = _build(broken, tmp_path / 'site')
    assert done.returncode != 0
    assert 'no_such_page.md' in done.stderr, done.stderr[-2000:]
