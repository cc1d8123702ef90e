"""TDL's default DDS settings for every ROS 2 process it starts or runs in.

`use_tdl_discovery(env)` points Fast DDS (ROS 2's default middleware) at runtime/fastdds.xml, which
announces participants every second instead of every 3 s, so that a robot or a tool that joins
discovers the running ones in under a second. It changes nothing when the user chose a profile of
their own or another middleware. Call it before rclpy.init (in process) or on a child's environment.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

PROFILE = Path(__file__).with_name("fastdds.xml")
PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")  # Fast DDS 2.x, 3.x


def use_tdl_discovery(env: MutableMapping[str, str] | None = None) -> MutableMapping[str, str]:
    """Set the profile in `env` (default: this process's environment) unless one is set or the
    middleware is not Fast DDS; returns `env`."""
    env = os.environ if env is None else env
    rmw = env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if rmw.startswith("rmw_fastrtps") and not any(env.get(v) for v in PROFILE_VARS) and PROFILE.is_file():
        for v in PROFILE_VARS:
            env[v] = str(PROFILE)
    return env
