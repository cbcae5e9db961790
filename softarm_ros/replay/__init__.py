# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Offline replay of validation logs against the model (``softarm-replay``)."""
from .logread import Aligned, LogData, LogError, TopicMap, read_log
from .run import ReplayResult, replay, summarize

__all__ = ['Aligned', 'LogData', 'LogError', 'TopicMap', 'read_log', 'ReplayResult', 'replay',
           'summarize']
