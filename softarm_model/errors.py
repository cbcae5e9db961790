# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Exception types of the model layer (one per kind of caller mistake)."""

__all__ = ['InputError', 'ConfigError']


class InputError(ValueError):
    """An argument is invalid; the message names the parameter, its value and what is allowed."""


class ConfigError(InputError):
    """A configuration file or mapping is invalid; the message names file, key and allowed."""

    def __init__(self, message: str, *, source: str = '<mapping>', key: str = ''):
        where = f'{source}: {key}: ' if key else f'{source}: '
        super().__init__(where + message)
        self.source = source
        self.detail = message
        self.key = key
