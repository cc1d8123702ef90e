"""Task allocation for TDL: robots x composite tasks -> who does what.

A pure library (no ROS, no I/O).  Typical use::

    from runtime.allocation import Robot, SubTask, CompositeTask, allocate

    result = allocate(robots, composite_tasks)            # method="default"
    for a in result.assignments: ...                       # composite_task, task, robot, cost
    for u in result.unassigned: ...                        # composite_task, reason, detail

``parse_instance`` reads the JSON instance format of docs/allocation.md;
``Allocation.to_json()`` gives the documented output; ``check_allocation``
verifies any allocation against the rules.
"""

from .allocator import DEFAULT_TIME_LIMIT, ILP_MAX_PAIRS, METHODS, allocate
from .costs import CostModel, geodesic_cost
from .instance import Instance, InstanceError, instance_to_json, parse_instance
from .model import Allocation, Assignment, CompositeTask, Reason, Robot, SubTask, Unassigned
from .validate import check_allocation

__all__ = [
    "DEFAULT_TIME_LIMIT",
    "ILP_MAX_PAIRS",
    "METHODS",
    "Allocation",
    "Assignment",
    "CompositeTask",
    "CostModel",
    "Instance",
    "InstanceError",
    "Reason",
    "Robot",
    "SubTask",
    "Unassigned",
    "allocate",
    "check_allocation",
    "geodesic_cost",
    "instance_to_json",
    "parse_instance",
]
