# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Exception types: one root, one type per kind of caller mistake, translated per layer.

``SoftarmError`` is the root every layer raises under (the ROS edge adds ``LogError`` for
logs); CLIs catch it and print one line.  ``InputError`` is also a ``ValueError``.
"""

__all__ = ['SoftarmError', 'InputError', 'ConfigError']


class SoftarmError(Exception):
    """Root of every error softarm raises on purpose (bad input, bad file, bad log)."""


class InputError(SoftarmError, ValueError):
    """An argument is invalid; the message names the parameter, its value and what is allowed."""


class ConfigError(InputError):
    """A configuration file or mapping is invalid; the message names file, key and allowed."""

    def __init__(self, message: str, *, source: str = '<mapping>', key: str = ''):
        where = f'{source}: {key}: ' if key else f'{source}: '
        super().__init__(where + message)
        self.source = source
        self.detail = message
        self.key = key
