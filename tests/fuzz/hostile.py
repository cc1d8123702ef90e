"""Hostile inputs of issue 13, as text: each one crashed, hung or misled a tool before."""

from __future__ import annotations


def robots_and_tasks(n: int) -> str:
    """n robots, each with `simpleAction go()`, and one composite task of n tasks `go():` (TDL108's
    matching: recursion once per task before, and cubic time)."""
    out = [f"robot r{i}:\n    simpleAction go():\n        pass\n" for i in range(n)]
    out.append("compositeTask C():\n")
    out += [f"    task t{i}():\n        go():\n" for i in range(n)]
    return "".join(out)


def sync_digits(n: int = 4301) -> str:
    return ("robot r:\n    simpleAction go():\n        pass\n"
            "compositeTask C():\n    task t():\n        go(sync(" + "9" * n + ")):\n")


def yaml_flow(depth: int = 500) -> str:
    return ('robot r:\n    rosNode pkg_a("exe", "node"):\n        Parameters:\n            a: '
            + "[" * depth + "]" * depth + "\n")


def yaml_block(depth: int = 500) -> str:
    lines = ["robot r:", '    rosNode pkg_a("exe", "node"):', "        Parameters:"]
    lines += ["            " + "  " * i + f"k{i}:" for i in range(depth)]
    lines.append("            " + "  " * depth + "v: 1")
    return "\n".join(lines) + "\n"


def many_parameters(n: int, distinct: bool = True) -> str:
    names = ", ".join(f"p{i}" if distinct else "p" for i in range(n))
    return f"robot r:\n    simpleAction go({names}):\n        pass\n"


def error_in_every_robot(n: int) -> str:
    """n robots whose member headers miss their ':' (recovery runs for every one)."""
    return "".join(f"robot r{i}:\n    simpleAction go()\n        pass\n    simpleAction ok{i}():\n        pass\n"
                   for i in range(n))


def valid_file(robots: int, actions: int = 10) -> str:
    out = []
    for i in range(robots):
        out.append(f"robot r{i}:\n    PublishedData:\n        lat: \"lat\"\n")
        for a in range(actions):
            out.append(f"    simpleAction a{a}(x, y):\n        z = x + y\n        return z\n")
    out.append("compositeTask C(x, y):\n")
    for i in range(min(robots, 50)):
        out.append(f"    task t{i}():\n        a{i % actions}(x, y):\n")
    return "".join(out)


def robots_with_setup(n: int) -> str:
    """n robots with a setup: block each (the second-setup check split the whole text per robot)."""
    return "".join(f"robot r{i}:\n    setup:\n        import math\n    simpleAction go():\n        pass\n" for i in range(n))
