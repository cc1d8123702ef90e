"""tdl_core: the TDL language — grammar, parser, semantic model, checks and workspace index.

Pure: it reads only the files it is given and imports no editor, ROS, simulation or web library.
"""

from .diagnostics import CODES, Diagnostic, Related, Severity
from .model import (ActionRef, CodeBlock, CompositeTask, Document, Parameter, PublishedTopic, Robot,
                    RosNode, SimpleAction, Task)
from .parser import parse_document
from .text import LineIndex, Position, Range
from .workspace import Reference, Workspace

__all__ = [
    "CODES", "Diagnostic", "Related", "Severity", "ActionRef", "CodeBlock", "CompositeTask", "Document",
    "Parameter", "PublishedTopic", "Robot", "RosNode", "SimpleAction", "Task", "parse_document",
    "LineIndex", "Position", "Range", "Reference", "Workspace", "load_workspace",
]


def load_workspace(paths):
    """Read `.tdl` files and folders into a Workspace. Returns (workspace, list of load errors)."""
    from .files import load_workspace as _load
    return _load(paths)
