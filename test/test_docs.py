# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The documentation site builds with warnings as errors (``make docs``), its generated
parameter table is the node's, and the README's links into it resolve."""
import re
import subprocess
import sys

from conftest import ROOT


def test_the_site_builds_without_a_warning(tmp_path):
    out = tmp_path / 'html'
    res = subprocess.run([sys.executable, '-m', 'sphinx', '-W', '--keep-going', '-q', '-b',
                          'html', str(ROOT / 'docs'), str(out)], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    page = (out / 'parameters.html').read_text()
    from softarm_ros.parameters import SPECS
    for spec in SPECS:                     # every parameter the node declares is listed
        assert f'>{spec.name}<' in page, spec.name
    api = (out / 'api.html').read_text()
    assert 'softarm_model.solve' in api and 'softarm_model.Status' in api


def test_the_readme_links_into_the_docs_resolve():
    links = re.findall(r'\]\((docs/[^)#]+)', (ROOT / 'README.md').read_text())
    assert len(links) >= 10
    missing = [link for link in links if not (ROOT / link).is_file()]
    assert not missing, missing


def test_the_readme_is_short():
    """About 150 lines: what it is, two commands, two examples, and links; the rest
    lives in docs/."""
    assert len((ROOT / 'README.md').read_text().splitlines()) <= 170
