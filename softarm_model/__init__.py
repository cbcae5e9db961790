# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""softarm_model: quasi-static Euler-Bernoulli model of fluid-driven soft robot arms.

Pure numpy/scipy (numba optional, extra ``[fast]``); knows nothing of ROS.

>>> import softarm_model as sm
>>> arm = sm.load_arm('planar_30mm')
>>> state = sm.solve(arm, {'right': 80e3}, sm.Loads(tip_force=(-0.67, 0.0, 0.0)))
>>> state.converged
True
"""
from . import analysis, calibration, kinematics, special_cases, yamlio
from ._follow import SnapEvent
from .actuators import (
    REGION_NAMES,
    ActuatorLaw,
    CustomLaw,
    LawEvaluation,
    LinearElasticLaw,
    McKibbenLaw,
    law_from_mapping,
)
from .batch import BatchResult, batch_solve
from .design import Actuator, Arm, Segment, arm_from_mapping, bundled_arm_path, load_arm
from .errors import ConfigError, InputError, SoftarmError
from .estimation import Estimate, LoadFilter, Observability, Prior, estimate
from .inverse import InverseResult, inverse
from .loads import Cable, Friction, Loads, PointForce, loads_from_mapping
from .measurements import PlateGravity, PlatePose, PlatePosition, TipPosition
from .result import ArmState, Validity
from .sensitivity import Sensitivities
from .stability import Stability
from .statics import (
    DEFAULT_STEPS,
    DEFAULT_TOL,
    METHODS,
    TOL_RANGE,
    branch_distance,
    pressure_vector,
    ramp,
    solve,
    solve_sequence,
)
from .status import Status
from .uncertainty import TipCovariance, tip_covariance
from .warmup import warm_up
from .yamlio import load_scene

__all__ = [
    'REGION_NAMES', 'ActuatorLaw', 'CustomLaw', 'LawEvaluation', 'LinearElasticLaw',
    'McKibbenLaw', 'law_from_mapping', 'Actuator', 'Arm', 'Segment', 'arm_from_mapping',
    'bundled_arm_path', 'load_arm', 'ConfigError', 'InputError', 'SoftarmError', 'Cable',
    'Friction', 'Loads', 'load_scene', 'yamlio', 'branch_distance', 'warm_up',
    'PointForce', 'loads_from_mapping', 'ArmState', 'Validity', 'DEFAULT_STEPS', 'DEFAULT_TOL',
    'METHODS', 'TOL_RANGE',
    'pressure_vector', 'ramp', 'solve', 'solve_sequence', 'BatchResult', 'batch_solve',
    'analysis', 'calibration', 'kinematics', 'special_cases', 'Sensitivities', 'TipCovariance',
    'tip_covariance', 'InverseResult', 'inverse', 'Stability', 'SnapEvent',
    'TipPosition', 'PlatePosition', 'PlatePose', 'PlateGravity', 'Estimate', 'LoadFilter',
    'Observability', 'Prior', 'estimate', 'Status',
]
__version__ = '0.2.0'
