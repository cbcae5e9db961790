# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""YAML files in, typed errors out: arm files, scene files and parameter files.

PyYAML follows YAML 1.1, which reads ``1e-6`` or ``1.2e5`` (no dot, or no sign in the
exponent) as strings.  The loader here resolves floats as YAML 1.2 does, so every number a
user writes is a number.  Read and parse failures become :class:`ConfigError` naming the
file.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from .errors import ConfigError

if TYPE_CHECKING:
    from ._types import PathLike
    from .loads import Loads

__all__ = ['Loader', 'load_yaml', 'load_scene']


class Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats (``1e5``, ``-1e-6``, ``.5``, ``1.``)."""


Loader.yaml_implicit_resolvers = {k: list(v) for k, v in
                                  yaml.SafeLoader.yaml_implicit_resolvers.items()}
Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                |[-+]?\.(?:inf|Inf|INF)
                |\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.'))


def load_yaml(path: PathLike, *, what: str = 'file') -> Any:
    """Parse the YAML file ``path``; :class:`ConfigError` naming the file on any failure."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        why = getattr(err, 'strerror', None) or str(err)
        raise ConfigError(f'cannot read {what}: {why}', source=str(path)) from err
    try:
        return yaml.load(text, Loader=Loader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as err:
        mark = getattr(err, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        what_ = getattr(err, 'problem', None) or str(err).splitlines()[0]
        raise ConfigError(f'invalid YAML{where}: {what_}', source=str(path)) from err


def load_scene(path: PathLike) -> Loads:
    """A scene file (loads, see :func:`loads_from_mapping`) as :class:`Loads`."""
    from .loads import loads_from_mapping
    return loads_from_mapping(load_yaml(path, what='scene file'), source=str(path))
