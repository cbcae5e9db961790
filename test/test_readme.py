# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The README's examples run as written: the Python API block and the arm file, with the
number spellings users write (YAML 1.2 floats such as 1e-6 and 1.2e5)."""
import os
import re

import pytest

import softarm_model as sm
from conftest import ROOT

README = (ROOT / 'README.md').read_text()


def _blocks(lang):
    return re.findall(rf'```{lang}\n(.*?)```', README, flags=re.S)


def test_the_python_api_example_runs():
    code = _blocks('python')[0]
    ns = {}
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        exec(compile(code, 'README.md', 'exec'), ns)     # noqa: S102 - our own README
    finally:
        os.chdir(cwd)
    assert ns['state'].converged and ns['arm'].channels == ('left', 'right')


@pytest.mark.parametrize('law', [None, '{type: mckibben, p_max: 120000}',
                                 '{type: linear_elastic, stiffness: 30.0, '
                                 'free_strain_per_pa: -1e-6}',
                                 '{type: mckibben, p_max: 1.2e5}'])
def test_the_arm_file_example_loads(tmp_path, law):
    text = next(b for b in _blocks('yaml') if 'segments:' in b and 'actuators:' in b)
    if law:
        text = text.replace('actuator_law: {type: mckibben}', f'actuator_law: {law}', 1)
    path = tmp_path / 'arm.yaml'
    path.write_text(text)
    arm = sm.load_arm(path)
    assert arm.name == 'planar_30mm' and arm.bend_plane == 'free' and len(arm.segments) == 1
    if law and 'p_max' in law:
        assert arm.law.p_max == 120000.0
    if law and 'linear' in law:
        assert arm.law.free_strain_per_pa == -1e-6
    assert sm.solve(arm, {'right': 50e3}).converged


@pytest.mark.parametrize('spelling, value', [('1e-6', 1e-6), ('-1e-6', -1e-6), ('1.2e5', 1.2e5),
                                             ('1E3', 1e3), ('.5', 0.5), ('+2.', 2.0)])
def test_yaml_12_numbers_are_numbers(tmp_path, spelling, value):
    path = tmp_path / 'scene.yaml'
    path.write_text(f'tip_force: [{spelling}, 0, 0]\n')
    assert sm.load_scene(path).tip_force[0] == value
