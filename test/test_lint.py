# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Lint like ament (flake8 rules, 99 columns) with ruff, and the Apache copyright header."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

SOURCES = ['softarm_model', 'softarm_ros', 'bench', 'test']


def _ruff():
    exe = Path(sys.executable).parent / 'ruff'
    return str(exe) if exe.exists() else shutil.which('ruff')


@pytest.mark.skipif(_ruff() is None, reason='ruff not installed')
def test_flake8_rules_pass():
    res = subprocess.run([_ruff(), 'check', '--line-length', '99', '--select', 'E,F,W',
                          '--ignore', 'E741', *SOURCES], cwd=ROOT, capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stdout


def test_every_source_file_has_the_licence_header():
    missing = [str(p.relative_to(ROOT)) for d in SOURCES for p in (ROOT / d).rglob('*.py')
               if 'SPDX-License-Identifier: Apache-2.0' not in p.read_text()[:300]]
    assert not missing, missing
