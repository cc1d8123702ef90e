"""The TDL generator: `tdl build` turns a checked workspace into one ROS 2 (ament_python) package per
robot and the mission bundle the runtime and the web interface read (docs/generator.md)."""

from .build import BuildResult, Generated, build, generate
from .viewmodel import Options, package_name

__all__ = ["BuildResult", "Generated", "Options", "build", "generate", "package_name"]
