"""The VS Code extension in editors/vscode: install, type-check, unit and grammar tests, package, and
inspect and run the packaged .vsix.

Needs Node.js and npm (skipped, saying so, without them) and the npm registry for the first `npm ci`
(run only when node_modules is missing or older than package-lock.json). Measured on the 2-core
machine: about 95 s from a fresh clone with an empty npm cache, 15-45 s once node_modules exists.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
EXT = REPO / "editors" / "vscode"
COMPAT = REPO.parent / "shared" / "compat" / "original-tdl"
NPM = shutil.which("npm")
NODE = shutil.which("node")

needs_npm = pytest.mark.skipif(
    NPM is None or NODE is None,
    reason="npm/node not found on PATH: the VS Code extension tests need Node.js >= 20 and npm "
           "(e.g. apt-get install nodejs npm)",
)

NPM_ENV = {
    **os.environ,
    "npm_config_audit": "false",
    "npm_config_fund": "false",
    "npm_config_update_notifier": "false",
    "npm_config_loglevel": "warn",
}


def run(args: list[str], *, timeout: float, cwd: Path = EXT) -> subprocess.CompletedProcess[str]:
    """Run a command; fail the test with the tail of its output when it exits non-zero."""
    try:
        proc = subprocess.run(args, cwd=cwd, env=NPM_ENV, stdin=subprocess.DEVNULL, capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"{' '.join(args)} timed out after {timeout}s\n{e.stdout or ''}\n{e.stderr or ''}")
    if proc.returncode != 0:
        pytest.fail(f"{' '.join(args)} exited {proc.returncode}\n--- stdout\n{proc.stdout[-6000:]}"
                    f"\n--- stderr\n{proc.stderr[-6000:]}")
    return proc


@contextlib.contextmanager
def build_lock():
    """Serialise npm work in editors/vscode between concurrent pytest processes."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no concurrent runs to guard against here
        yield
        return
    lock = Path(tempfile.gettempdir()) / f"tdl-vscode-{hashlib.sha1(str(EXT).encode()).hexdigest()[:12]}.lock"
    with open(lock, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def node_modules_current() -> bool:
    lock = EXT / "package-lock.json"
    stamp = EXT / "node_modules" / ".package-lock.json"  # npm rewrites it on every install
    return stamp.is_file() and stamp.stat().st_mtime >= lock.stat().st_mtime


@pytest.fixture(scope="module")
def installed() -> Path:
    with build_lock():
        if not node_modules_current():
            run([NPM, "ci"], timeout=600)
    assert (EXT / "node_modules" / ".bin").is_dir()
    return EXT


@pytest.fixture(scope="module")
def compiled(installed: Path) -> Path:
    with build_lock():
        run([NPM, "run", "compile"], timeout=180)
    return installed


@pytest.fixture(scope="module")
def vsix(installed: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("vsix") / "tdl.vsix"
    with build_lock():
        run([NPM, "exec", "--", "vsce", "package", "--no-dependencies", "--out", str(out)], timeout=300)
    assert out.is_file(), f"vsce reported success but wrote no {out}"
    return out


@needs_npm
def test_typescript_compiles(compiled: Path) -> None:
    for name in ("extension.js", "server.js", "tasks.js"):
        assert (compiled / "out" / name).is_file(), f"tsc did not emit out/{name}"


@needs_npm
def test_unit_tests_pass(compiled: Path) -> None:
    proc = run([NPM, "run", "test:unit"], timeout=180)
    tests = re.search(r"^# tests (\d+)$", proc.stdout, re.M)
    failed = re.search(r"^# fail (\d+)$", proc.stdout, re.M)
    assert tests and int(tests.group(1)) >= 10, f"node --test ran too few tests:\n{proc.stdout[-3000:]}"
    assert failed and int(failed.group(1)) == 0, proc.stdout[-3000:]


@needs_npm
def test_grammar_tests_pass(installed: Path) -> None:
    samples = sorted(p.relative_to(EXT).as_posix() for p in (EXT / "test" / "grammar").glob("*.tdl"))
    assert len(samples) >= 3, samples
    proc = run([NPM, "run", "test:grammar"], timeout=180)
    passed = re.findall(r"(\S+\.tdl) run successfu", proc.stdout + proc.stderr)
    assert sorted(passed) == samples, f"grammar test files run: {passed}, expected {samples}\n{proc.stdout}"


# --- The grammar on the thesis's own files --------------------------------------------------------

BLOCK_HEADER = re.compile(
    r"^(?P<indent>[ \t]*)(?:setup\s*:|simpleAction\s+\w+\s*\(.*\)\s*:|rosNode\s+\w+\s*\(\s*\)\s*:"
    r"|(?P<yaml>Parameters)\s*:)")


def parse_snapshot(text: str) -> list[tuple[str, list[tuple[int, int, list[str]]]]]:
    """vscode-tmgrammar-snap output -> [(source line, [(start, end, scopes)])]."""
    lines: list[tuple[str, list[tuple[int, int, list[str]]]]] = []
    for row in text.split("\n"):
        if row.startswith(">"):
            lines.append((row[1:], []))
        elif row.startswith("#") and lines:
            m = re.match(r"#( *)(\^+) (.*)$", row)
            if m:
                start = len(m.group(1)) + 1
                lines[-1][1].append((start, start + len(m.group(2)), m.group(3).split()))
    return lines


def scopes_at(tokens: list[tuple[int, int, list[str]]], col: int) -> list[str]:
    for start, end, scopes in tokens:
        if start <= col < end:
            return scopes
    return []


@needs_npm
@pytest.mark.skipif(not COMPAT.is_dir(), reason=f"{COMPAT} not found (the thesis files live in ../shared)")
def test_grammar_on_the_original_tdl_files(installed: Path, tmp_path: Path) -> None:
    """Every line of every original file gets a TDL scope, and exactly the lines indented under a code
    block header are embedded Python (YAML under Parameters:)."""
    files = sorted(COMPAT.glob("*.tdl"))
    assert len(files) == 7, files
    for f in files:
        shutil.copy(f, tmp_path / f.name)
    run([NPM, "exec", "--", "vscode-tmgrammar-snap", "--config", str(EXT / "package.json"),
         "-g", "node_modules/tm-grammars/grammars/python.json", "-g", "node_modules/tm-grammars/grammars/yaml.json",
         "--updateSnapshot", str(tmp_path / "*.tdl")], timeout=180)
    problems: list[str] = []
    for f in files:
        lines = parse_snapshot((tmp_path / (f.name + ".snap")).read_text())
        assert len(lines) == len(f.read_text().split("\n")), f"{f.name}: snapshot and file differ in lines"
        block: tuple[str, str] | None = None  # (header indent, expected embedded scope)
        for n, (src, tokens) in enumerate(lines, 1):
            if not src.strip():
                continue
            indent = src[: len(src) - len(src.lstrip(" \t"))]
            if block and not (indent.startswith(block[0]) and len(indent) > len(block[0])):
                block = None
            first = scopes_at(tokens, len(indent))
            embedded = [s for s in first if s.startswith("meta.embedded.block.")]
            want = [block[1]] if block else []
            if embedded != want:
                problems.append(f"{f.name}:{n}: expected {want or 'no embedded scope'}, got {first}: {src!r}")
            for start, end, scopes in tokens:
                if src[start:end].strip() and scopes == ["source.tdl"]:
                    problems.append(f"{f.name}:{n}:{start + 1}: {src[start:end]!r} has no TDL scope")
            if block is None:
                m = BLOCK_HEADER.match(src)
                if m:
                    yaml = "meta.embedded.block.yaml" if m.group("yaml") else "meta.embedded.block.python"
                    block = (m.group("indent"), yaml)
    assert not problems, "\n".join(problems[:40])


# --- The $tdl problem matcher against the real `tdl check` ----------------------------------------

def test_problem_matcher_reads_tdl_check_output(tmp_path: Path) -> None:
    try:
        import tdl_cli.main  # noqa: F401
    except ImportError:
        pytest.skip("tdl_cli is not importable in this Python: cannot run `tdl check`")
    (tmp_path / "robots.tdl").write_text(
        "robot r:\n    simpleAction a():\n        pass\n    simpleAction a():\n        pass\n"
        "    simpleAction unused():\n        pass\n")
    (tmp_path / "tasks.tdl").write_text(
        "compositeTask T(lat,lng):\n    task t():\n        nope():\n        a(after(\"zz\")):\n        a(sync(2)):\n")
    cmd = [sys.executable, "-m", "tdl_cli.main", "check", str(tmp_path)]
    text = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    as_json = subprocess.run(cmd + ["--format", "json"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    expected = json.loads(as_json.stdout)
    severities = {d["severity"] for d in expected}
    assert {"error", "warning", "hint"} <= severities, f"expected errors, warnings and hints:\n{text.stdout}"

    matcher = json.loads((EXT / "package.json").read_text())["contributes"]["problemMatchers"][0]
    pattern = matcher["pattern"]
    regexp = re.compile(pattern["regexp"])
    lines = [ln for ln in text.stdout.splitlines() if ln.strip()]
    matched = [m for m in map(regexp.match, lines) if m]
    assert len(matched) == len(expected) == len(lines) - 1, f"matched {len(matched)} of:\n{text.stdout}"
    assert regexp.match(lines[-1]) is None, f"the summary line matched: {lines[-1]!r}"
    vscode_severity = {"error": "error", "warning": "warning", "information": "info", "hint": "hint"}
    got = sorted((Path(m.group(pattern["file"])).name, int(m.group(pattern["line"])), int(m.group(pattern["column"])),
                  m.group(pattern["severity"]), m.group(pattern["message"]), m.group(pattern["code"])) for m in matched)
    def message(d):  # the text output names a duplicate's first definition (tdl_cli.check.as_text)
        said = {"first definition": "first defined at", "first use": "first used at"}
        return d["message"] + "".join(f" ({said[r['message']]} {r['file']}:{r['line']})" for r in d.get("related", [])
                                      if r["message"] in said)

    want = sorted((Path(d["file"]).name, d["line"], d["column"], vscode_severity[d["severity"]], message(d), d["code"])
                  for d in expected)
    assert got == want


# --- The packaged extension -----------------------------------------------------------------------

@needs_npm
def test_vsix_contents(vsix: Path) -> None:
    with zipfile.ZipFile(vsix) as z:
        names = set(z.namelist())
        manifest = json.loads(z.read("extension/package.json"))
        bundle = z.read("extension/out/extension.js").decode()
    for required in ("extension.vsixmanifest", "extension/package.json", "extension/out/extension.js",
                     "extension/syntaxes/tdl.tmLanguage.json", "extension/language-configuration.json"):
        assert required in names, f"{required} missing from the vsix: {sorted(names)}"
    assert {"extension/readme.md", "extension/README.md"} & names, f"no README in the vsix: {sorted(names)}"
    assert any(n.lower().startswith("extension/license") for n in names), f"no LICENSE: {sorted(names)}"
    unwanted = sorted(n for n in names if re.match(r"extension/(node_modules|src|test|out/test)/", n)
                      or n.endswith((".ts", ".map", ".vsix")))
    assert not unwanted, f"development files packaged: {unwanted}"
    assert manifest["main"] == "./out/extension.js"
    for grammar in manifest["contributes"]["grammars"]:
        assert "extension/" + grammar["path"].removeprefix("./") in names
    for lang in manifest["contributes"]["languages"]:
        assert "extension/" + lang["configuration"].removeprefix("./") in names
    # bundled: the language client is inside out/extension.js, not required from node_modules
    assert 'require("vscode-languageclient' not in bundle, "out/extension.js requires vscode-languageclient: not bundled"
    assert "tdl.server.path" in bundle


@needs_npm
def test_vsix_extension_activates(vsix: Path, tmp_path: Path) -> None:
    """The unpacked vsix, with no node_modules anywhere above it, loads and registers its tasks."""
    with zipfile.ZipFile(vsix) as z:
        z.extractall(tmp_path)
    assert not any(p.name == "node_modules" for p in tmp_path.rglob("*")), "vsix unexpectedly ships node_modules"
    proc = run([NODE, str(EXT / "test" / "smoke" / "activate.js"), str(tmp_path / "extension")], timeout=60,
               cwd=tmp_path)
    assert "smoke: ok" in proc.stdout, proc.stdout + proc.stderr
