"""A container: several robots' nodes in one process, as a ROS 2 component container hosts them.

    python -m tdl_cli.container PLAN_JSON

`tdl launch BUILD --container` (or `--processes N`) starts it with the nodes the robots' launch
descriptions declare (the same package, executable, parameter files, remappings and arguments as
in their own processes): PLAN_JSON is a list of `{"robot", "node", "pkg", "exec", "module",
"ros_args"}`. For each, the container imports the executable's module (the entry point of the
installed package: each package carries its own copy of the TDL runtime, so robots share no
module state; only the stateless wire protocol is shared between packages whose copies of it are
the same source, see SHARED_PURE_MODULES), creates the node with its own command-line arguments
(`Node(cli_args=...)`, not the process's: name, namespace, parameter files, remappings and `use_sim_time` stay per node), and
hands it to the module's `component(node)`. One single-threaded executor spins every node; each
robot's actions run in its own worker threads, as in a process of its own.

A node that cannot be loaded, whose code raises, or whose callback raises is reported and the
others go on (a failed node is unloaded, as its own process would have exited). SIGINT/SIGTERM:
every robot tells the team it goes offline, then the container exits (0; 1 if a node failed).
"""

from __future__ import annotations

import importlib
import json
import signal
import sys
import threading
import time
import traceback

from runtime.support import _stop_clock_threads, clock_off_executor, lighten, make_executor


def _say(text: str) -> None:
    sys.stdout.write(f"[tdl container] {text}\n")
    sys.stdout.flush()


def node_arguments(entry: dict) -> list[str]:
    """The node's own ROS arguments (what its own process would get after `--ros-args`)."""
    args = list(entry.get("ros_args") or ())
    return args if args[:1] == ["--ros-args"] else ["--ros-args", *args]


def load(entry: dict, make_node):
    """Import the entry's module, make its node with `make_node(name, namespace, cli_args)` and
    hand it to the module's `component(node)`: the loaded node (runtime.support.Loaded)."""
    module = importlib.import_module(entry["module"])
    component = getattr(module, "component", None)
    if component is None:
        raise LookupError(f"{entry['module']} has no component(node) (built by an older tdl: run tdl build again)")
    node = make_node(entry["node"], entry["robot"], node_arguments(entry))
    try:
        return component(node)
    except BaseException:
        node.destroy_node()
        raise


# Modules of the vendored runtime that hold no robot's state: robots whose packages carry the same
# source of one share a single module (protocol's memory of validated texts then serves them all:
# in a team of 20, each message is checked once, not 20 times).
SHARED_PURE_MODULES = ("tdl_runtime.protocol",)


def share_pure_modules(package: str, shared: dict[tuple[str, bytes], object]) -> int:
    """Before `package` is imported: for each of SHARED_PURE_MODULES whose source in `package` is
    byte for byte one already loaded for another package (`shared`: (name, source) -> module), make
    `package`'s import of it that module; otherwise import its own and remember it. The number of
    modules shared. A package without the module, or unreadable, keeps its own."""
    import importlib.util
    from pathlib import Path

    count = 0
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return 0
    if spec is None or not spec.submodule_search_locations:
        return 0
    root = Path(list(spec.submodule_search_locations)[0])
    for name in SHARED_PURE_MODULES:
        full = f"{package}.{name}"
        if full in sys.modules:  # (a second node of the same robot: settled when its first loaded)
            continue
        try:
            source = root.joinpath(*name.split(".")).with_suffix(".py").read_bytes()
        except OSError:
            continue
        module = shared.get((name, source))
        if module is None:
            shared[(name, source)] = importlib.import_module(full)
            continue
        parent, _, leaf = full.rpartition(".")
        setattr(importlib.import_module(parent), leaf, module)
        sys.modules[full] = module
        count += 1
    return count


class Container:
    def __init__(self, plan: list[dict]) -> None:
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        self.rclpy = rclpy
        rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)
        self.executor = make_executor()  # as in a robot's own process
        self.plan = plan
        self.loaded: list[tuple[dict, object]] = []
        self.failures = 0
        self.stopping = threading.Event()
        self._callback_errors: dict[str, int] = {}
        self.clock_node = None
        self._shared_modules: dict[tuple[str, bytes], object] = {}

    def make_node(self, name: str, namespace: str, cli_args: list[str]):
        # the process's own arguments (none) are not the node's: use_global_arguments=False
        # no parameter services (six per node, each one more entity of every executor wait: with
        # 40 nodes in one process they cost more than the robots' work); parameters are as declared
        node = self.rclpy.create_node(name, namespace=namespace, cli_args=cli_args, use_global_arguments=False,
                                      start_parameter_services=False)
        self._share_clock(node)
        lighten(node)
        return node

    def _share_clock(self, node) -> None:
        """A node on sim time gets /clock from the container's one subscription, not its own: one
        /clock message per process instead of one per node (rclpy costs ~0.3-0.5 ms a message)."""
        source = getattr(node, "_time_source", None)
        if source is None or not source.ros_time_is_active:
            return
        if self.clock_node is None:
            import os

            from rclpy.parameter import Parameter

            self.clock_node = self.rclpy.create_node(
                f"tdl_container_{os.getpid()}", start_parameter_services=False,
                parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
            lighten(self.clock_node)
            clock_off_executor(self.clock_node)  # /clock on its own thread, not a wake of the executor
            self.executor.add_node(self.clock_node)
        source.detach_node()  # drops the node's own /clock subscription; its clock stays on ROS time
        self.clock_node._time_source.attach_clock(node.get_clock())

    def load_all(self) -> None:
        for entry in self.plan:
            label = f"{entry['robot']}/{entry['node']}"
            try:
                share_pure_modules(entry["module"].partition(".")[0], self._shared_modules)
                loaded = load(entry, self.make_node)
            except BaseException as e:  # one robot's node that cannot load does not stop the others
                self.failures += 1
                _say(f"cannot load {label}: {type(e).__name__}: {e}\n{traceback.format_exc().rstrip()}")
                continue
            self.executor.add_node(loaded.node)
            self.loaded.append((entry, loaded))
            _say(f"loaded {label} ({entry['module']})")

    def _unload(self, entry: dict, loaded) -> None:
        try:
            loaded.stop()
        except Exception:
            pass
        try:
            self.executor.remove_node(loaded.node)
            loaded.node.destroy_node()
        except Exception:
            pass

    def spin(self) -> None:
        while self.rclpy.ok() and not self.stopping.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except Exception as e:  # a callback of one robot raised: say so (once per kind), go on
                key = f"{type(e).__name__}: {e}"[:200]
                n = self._callback_errors.get(key, 0)
                self._callback_errors[key] = n + 1
                if n == 0:
                    _say(f"a callback raised (the others go on): {key}\n{traceback.format_exc().rstrip()}")
            for entry, loaded in list(self.loaded):
                if loaded.failed.is_set():
                    self.failures += 1
                    _say(f"{entry['robot']}/{entry['node']} failed: unloaded (its own process would have exited 1)")
                    self.loaded.remove((entry, loaded))
                    self._unload(entry, loaded)

    def shutdown(self) -> None:
        def watchdog() -> None:  # a teardown that hangs in DDS must not leave the process behind
            _say("shutdown did not finish in 10 s; exiting")
            import os

            os._exit(1 if self.failures else 0)

        timer = threading.Timer(10.0, watchdog)
        timer.daemon = True
        timer.start()
        for _, loaded in self.loaded:  # every robot says it goes offline
            try:
                loaded.stop()
            except Exception:
                pass
        end = time.monotonic() + 0.3
        while time.monotonic() < end and self.rclpy.ok():
            try:
                self.executor.spin_once(timeout_sec=0.02)
            except Exception:
                pass
        try:
            self.executor.shutdown(timeout_sec=1.0)
        except Exception:
            pass
        _stop_clock_threads()
        for node in [loaded.node for _, loaded in self.loaded] + [self.clock_node]:
            try:
                if node is not None:
                    node.destroy_node()
            except Exception:
                pass
        self.rclpy.try_shutdown()
        timer.cancel()


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) != 1:
        sys.stderr.write("usage: python -m tdl_cli.container PLAN_JSON\n")
        return 2
    plan = json.loads(argv[0])
    container = Container(plan)
    stop = lambda *_: container.stopping.set()  # noqa: E731
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    try:
        container.load_all()
        if not container.loaded:
            _say("nothing loaded")
            return 1
        container.spin()
    finally:
        container.shutdown()
    return 1 if container.failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
