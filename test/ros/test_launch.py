# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The launch file's logic (softarm_ros.launch_plan, pure) and the launch file's wiring,
run against stand-ins for launch and launch_ros (not installable from PyPI)."""
import importlib.util
import sys
import types

import pytest

import softarm_model as sm
from conftest import ROOT
from softarm_ros.launch_plan import ARGUMENTS, LOG_LEVELS, plan

SHIPPED = str(ROOT / 'config' / 'softarm_estimator.yaml')


def _params(tmp_path, **values):
    lines = ['/**:', '  ros__parameters:'] + [f'    {k}: {v!r}' for k, v in values.items()]
    path = tmp_path / 'params.yaml'
    path.write_text('\n'.join(lines) + '\n')
    return str(path)


def test_defaults_keep_the_files_arm_and_start_the_estimator_alone():
    p = plan({}, default_params=SHIPPED)
    assert p.params_file == SHIPPED
    assert p.overrides == {'use_sim_time': False}          # no arm_config: the file's
    assert p.ros_arguments == ('--log-level', 'info')
    assert p.static_transform is None and not p.rviz and not p.with_inverse
    assert p.base_frame == 'softarm_base' and p.namespace == ''


def test_arm_namespace_sim_time_and_log_level_reach_the_node():
    p = plan({'arm': 'spatial_40mm', 'namespace': 'arm1', 'use_sim_time': 'True',
              'log_level': 'DEBUG', 'rviz': 'true', 'with_inverse': 'true'},
             default_params=SHIPPED)
    assert p.overrides == {'use_sim_time': True, 'arm_config': 'spatial_40mm'}
    assert p.ros_arguments == ('--log-level', 'debug')
    assert p.namespace == 'arm1' and p.base_frame == 'arm1/base'
    assert p.rviz and p.with_inverse


def test_parent_frame_mounts_the_base_frame_of_the_naming_rule(tmp_path):
    args = {'parent_frame': 'tool0', 'base_x': '0.1', 'base_y': '-0.2', 'base_z': '0.05',
            'base_roll': '0', 'base_pitch': '3.14159', 'base_yaw': '-1.5'}
    p = plan(args, default_params=_params(tmp_path, tf_prefix='left_'))
    assert p.static_transform == ('--x', '0.1', '--y', '-0.2', '--z', '0.05', '--roll', '0.0',
                                  '--pitch', '3.14159', '--yaw', '-1.5', '--frame-id', 'tool0',
                                  '--child-frame-id', 'left_base')
    p = plan({'parent_frame': 'tool0', 'namespace': '/lab/arm2'}, default_params=SHIPPED)
    assert p.static_transform[-1] == 'lab/arm2/base'
    p = plan({'parent_frame': 'tool0'}, default_params=_params(tmp_path, base_frame='mount'))
    assert p.static_transform[-1] == 'mount' and p.base_frame == 'mount'


@pytest.mark.parametrize('args, words', [
    ({'log_level': 'loud'}, ['log_level', *LOG_LEVELS]),
    ({'use_sim_time': 'yes'}, ['use_sim_time', "'true'", "'false'"]),
    ({'rviz': '1'}, ['rviz', "'true'"]),
    ({'parent_frame': 'w', 'base_x': 'abc'}, ['base_x', 'finite number']),
    ({'parent_frame': 'w', 'base_yaw': 'nan'}, ['base_yaw']),
    ({'parent_frame': 'softarm_base'}, ['parent_frame', 'base frame itself']),
    ({'params_file': '/no/such.yaml'}, ['params_file', 'no such file']),
    ({'arms': 'x'}, ['unknown launch arguments', "'arms'"]),
])
def test_bad_arguments_are_named_with_what_is_allowed(args, words):
    with pytest.raises(sm.ConfigError) as err:
        plan(args, default_params=SHIPPED)
    for w in words:
        assert w in str(err.value)


def test_a_parameter_file_without_the_estimator_is_refused(tmp_path):
    bad = tmp_path / 'other.yaml'
    bad.write_text('other_node:\n  ros__parameters:\n    x: 1\n')
    with pytest.raises(sm.ConfigError, match='no block for node') as err:
        plan({'params_file': str(bad)})
    assert str(bad) in str(err.value)


class _Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stand_ins(monkeypatch, share):
    """launch / launch_ros modules that record what the launch file builds (the package
    share directory: ``share``)."""
    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]

    class FindPackageShare:
        def __init__(self, package):
            assert package == 'softarm_ros'

        def perform(self, context):
            return str(share)
    mods = {'launch': dict(LaunchDescription=_Recorder),
            'launch.actions': dict(DeclareLaunchArgument=_Recorder, OpaqueFunction=_Recorder),
            'launch.substitutions': dict(LaunchConfiguration=LaunchConfiguration),
            'launch_ros': {}, 'launch_ros.actions': dict(Node=_Recorder),
            'launch_ros.substitutions': dict(FindPackageShare=FindPackageShare)}
    for name, attrs in mods.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**attrs))


def launch_file(monkeypatch, share=ROOT):
    """(declared arguments -> defaults, the node builder) of ``share``'s launch file, run
    against the stand-ins."""
    _stand_ins(monkeypatch, share)
    spec = importlib.util.spec_from_file_location(
        'softarm_launch', share / 'launch' / 'softarm_estimator.launch.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    desc = mod.generate_launch_description()
    (entities,) = desc.args
    declared = {e.args[0]: e.kwargs['default_value'] for e in entities[:-1]}
    return declared, entities[-1].kwargs['function']


def test_the_launch_file_declares_the_arguments_and_builds_the_plan(monkeypatch):
    declared, build = launch_file(monkeypatch)
    assert declared == {k: v for k, (v, _) in ARGUMENTS.items()}
    context = dict(declared)
    nodes = build(context)
    assert [n.kwargs['executable'] for n in nodes] == ['softarm_estimator']
    est = nodes[0].kwargs
    assert est['parameters'] == [SHIPPED, {'use_sim_time': False}]   # the file's arm kept
    assert est['ros_arguments'] == ['--log-level', 'info'] and est['namespace'] == ''
    context.update(arm='planar_20mm', namespace='arm1', parent_frame='tool0', base_z='0.2',
                   rviz='true', with_inverse='true', use_sim_time='true')
    nodes = build(context)
    kinds = {n.kwargs['executable']: n.kwargs for n in nodes}
    assert set(kinds) == {'softarm_estimator', 'static_transform_publisher',
                          'softarm_inverse', 'rviz2'}
    assert kinds['softarm_estimator']['parameters'][1] == {
        'use_sim_time': True, 'arm_config': 'planar_20mm'}
    assert kinds['softarm_inverse']['parameters'][1]['arm_config'] == 'planar_20mm'
    mount = kinds['static_transform_publisher']
    assert mount['package'] == 'tf2_ros' and mount['namespace'] == 'arm1'
    assert mount['arguments'][-4:] == ['--frame-id', 'tool0', '--child-frame-id', 'arm1/base']
    assert kinds['rviz2']['arguments'][-2:] == ['-f', 'arm1/base']
    for n in nodes:
        assert n.kwargs['namespace'] == 'arm1'


def test_the_inverse_node_shares_the_estimators_values_from_a_file_keyed_to_it(tmp_path):
    """with_inverse:=true and a parameter file keyed ``softarm_estimator:`` only: the
    inverse node gets the estimator's arm, loads and conversion from it (a file keyed
    ``/**`` reaches both nodes itself, and nothing is added)."""
    own = tmp_path / 'own.yaml'
    own.write_text('softarm_estimator:\n  ros__parameters:\n    arm_config: spatial_40mm\n'
                   '    gravity: [0.0, 0.0, -9.81]\n    pressure_scale: 1000.0\n')
    p = plan({'params_file': str(own), 'with_inverse': 'true'})
    assert p.inverse_shared['arm_config'] == 'spatial_40mm'
    assert list(p.inverse_shared['gravity']) == [0.0, 0.0, -9.81]
    assert p.inverse_shared['pressure_scale'] == 1000.0
    assert plan({'params_file': str(own)}).inverse_shared == {}      # no inverse node
    assert plan({'params_file': SHIPPED, 'with_inverse': 'true'}).inverse_shared == {}
