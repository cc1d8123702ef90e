"""The action contract, as the language server's Python engine sees it.

What the robot's `setup:` code, its simple actions and its custom rosNodes find bound when they run
(docs/generator.md, "The action contract"; the implementation is runtime/support.py). The language
server puts `from tdl_contract import node, logger, robot_name, tdl` above each code block, so
completion, hover and the linter know these names and their types.
"""

from typing import Any, NamedTuple, Optional

from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.node import Node

class Pose(NamedTuple):
    """The latest pose from the robot's `odom` topic: metres and radians in the odometry frame, and
    the message's time stamp in seconds."""

    x: float
    y: float
    yaw: float
    stamp: float

class Cancelled(Exception):
    """Raised by `tdl.check()` when the running action has been cancelled."""

class Context:
    """What setup:, simple actions and custom nodes see as `tdl`."""

    robot_name: str
    """The robot's name, as in the .tdl file."""
    published_data: dict[str, str]
    """PublishedData: name -> topic (std_msgs/String), relative to the robot's namespace."""
    node: Node
    """The rclpy node of the running executable, in the namespace /<robot>."""
    logger: RcutilsLogger
    """`node.get_logger()`."""

    def cancelled(self) -> bool:
        """True once the running action is cancelled (or the robot shuts down): stop soon."""
    def ok(self) -> bool:
        """False once cancelled or shut down: `while tdl.ok(): ...` is the usual action loop."""
    def sleep(self, seconds: float) -> bool:
        """Sleep `seconds`, returning early if cancelled. True if it slept the whole time."""
    def check(self) -> None:
        """Raise `Cancelled` if the running action has been cancelled."""
    def pose(self) -> Optional[Pose]:
        """The latest `Pose(x, y, yaw, stamp)` from the robot's `odom` topic, or None before the first
        nav_msgs/Odometry message."""
    def odometry(self) -> Any:
        """The latest nav_msgs/Odometry message itself (or None)."""
    def wait_for_pose(self, timeout: Optional[float] = None) -> Optional[Pose]:
        """Wait until a pose is known (or `timeout` seconds, or cancellation); returns `pose()`."""
    def publish(self, name: str, value: Any) -> None:
        """Publish `value` as text (std_msgs/String) on the topic of PublishedData entry `name`."""
    def data(self, name: str) -> Optional[str]:
        """The latest text seen on PublishedData entry `name`."""
    def resolved(self, topic: str) -> str:
        """The full name of `topic` in the robot's namespace (`"odom"` -> `"/<robot>/odom"`)."""

tdl: Context
"""The action contract: cancellation, sleeping, the robot's pose, PublishedData."""
node: Node
"""The rclpy node (task_allocation, or the custom node itself), in the namespace /<robot>: relative
names resolve into it (`node.create_publisher(Twist, "cmd_vel", 10)` -> /<robot>/cmd_vel)."""
logger: RcutilsLogger
"""`node.get_logger()`: logger.info(...), logger.warning(...), logger.error(...)."""
robot_name: str
"""The robot's name, as in the .tdl file."""
ROBOT_NAME: str
PUBLISHED_DATA: dict[str, str]
