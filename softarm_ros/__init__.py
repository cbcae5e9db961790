# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""softarm_ros: the ROS 2 edge of softarm_model (live estimator node, bag replay, demo)."""
