# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Lint (ruff with the rules of pyproject.toml: ament's flake8 rules at 99 columns, import
order, pyupgrade), the Apache copyright header, package.xml's dependencies and the version."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

SOURCES = ['softarm_model', 'softarm_ros', 'bench', 'test', 'docs']


def _ruff():
    exe = Path(sys.executable).parent / 'ruff'
    return str(exe) if exe.exists() else shutil.which('ruff')


@pytest.mark.skipif(_ruff() is None, reason='ruff not installed')
def test_flake8_rules_pass():
    res = subprocess.run([_ruff(), 'check', *SOURCES, 'launch'], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout


def test_mypy_passes():
    """mypy (pyproject.toml [tool.mypy]: the model's non-kernel modules and softarm_ros)
    finds no type error."""
    res = subprocess.run([sys.executable, '-m', 'mypy'], cwd=ROOT, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr


def test_every_source_file_has_the_licence_header():
    missing = [str(p.relative_to(ROOT)) for d in SOURCES for p in (ROOT / d).rglob('*.py')
               if 'SPDX-License-Identifier: Apache-2.0' not in p.read_text()[:300]]
    assert not missing, missing


def test_every_ros_package_imported_is_an_exec_depend():
    """package.xml names every ROS package the code imports (rosdep installs from it; a
    lab machine without tf2_ros would lose TF silently otherwise)."""
    import ast
    import re
    import xml.etree.ElementTree as ET
    deps = {e.text for e in ET.parse(ROOT / 'package.xml').getroot().iter('exec_depend')}
    ros = re.compile(r'^(rclpy|rcl_interfaces|launch|launch_ros|tf2_ros|std_srvs|'
                     r'builtin_interfaces|[a-z0-9_]+_msgs)$')
    seen = set()
    for path in list((ROOT / 'softarm_ros').rglob('*.py')) + list((ROOT / 'launch').glob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.module
                     and not node.level else [])
            seen.update(n.split('.')[0] for n in names if ros.match(n.split('.')[0]))
    assert {'rclpy', 'tf2_ros', 'std_srvs', 'sensor_msgs'} <= seen     # the scan sees them
    assert seen <= deps, f'imported but not in package.xml: {sorted(seen - deps)}'


def test_the_version_is_one_and_the_changelogs_last_release():
    """The version is written once, in softarm_model/__init__.py (pyproject.toml reads it
    from there); package.xml, which cannot read it, names the same one, and so does the
    newest released heading of CHANGELOG.rst (above it only 'Forthcoming')."""
    import re
    import xml.etree.ElementTree as ET

    import tomllib

    import softarm_model
    project = tomllib.loads((ROOT / 'pyproject.toml').read_text())
    assert project['project']['dynamic'] == ['version']
    assert project['tool']['setuptools']['dynamic']['version'] == {
        'attr': 'softarm_model.__version__'}
    assert 'version' not in (ROOT / 'setup.py').read_text()
    from importlib.metadata import version
    setup = version('softarm_ros')          # what the installed distribution says
    xml = ET.parse(ROOT / 'package.xml').getroot().findtext('version')
    released = re.findall(r'^(\d+\.\d+\.\d+) \(\d{4}-\d\d-\d\d\)$',
                          (ROOT / 'CHANGELOG.rst').read_text(), re.M)
    assert setup == xml == softarm_model.__version__ == released[0], (
        setup, xml, softarm_model.__version__, released[:1])
