#!/usr/bin/env node
// Smoke test: load an extension directory (the source tree after `npm run compile`, or the
// `extension/` folder of an unpacked .vsix) under a stand-in `vscode` module, activate it, and check
// what it registers, with `tdl.server.path` naming a server that does not exist.
// Run: node test/smoke/activate.js DIR
// Exits 0 and prints "smoke: ok" when every check passes; prints the failures and exits 1 otherwise.
'use strict';
const Module = require('module');
const path = require('path');
const assert = require('assert');

const argv = process.argv.slice(2);
const dir = path.resolve(argv[0] || path.join(__dirname, '..', '..'));
const serverPath = 'tdl-lsp-definitely-not-installed';

const calls = { errors: [], taskProviders: {}, commands: {} };
const settings = { 'server.path': serverPath, 'server.args': [] };
const workspaceFolder = { uri: { fsPath: '/work/space', scheme: 'file' }, name: 'space', index: 0 };

// Any property not defined below is a permissive stand-in, so that libraries touching other parts of
// the API at load time (vscode-languageclient subclasses a few vscode classes) still load.
function standIn(name) {
  const fn = function () {};
  return new Proxy(fn, {
    get(target, prop) {
      if (prop === 'then') return undefined;
      if (prop === 'prototype') return target.prototype;
      if (typeof prop === 'symbol') return target[prop];
      if (!(prop in target)) target[prop] = standIn(`${name}.${String(prop)}`);
      return target[prop];
    },
    apply() { return standIn(`${name}()`); },
    construct() { return {}; },
  });
}

class Disposable {
  constructor(fn) { this.fn = fn; }
  dispose() { if (this.fn) this.fn(); }
  static from(...ds) { return new Disposable(() => ds.forEach((d) => d && d.dispose && d.dispose())); }
}
class EventEmitter {
  constructor() { this.event = () => new Disposable(); }
  fire() {}
  dispose() {}
}
class ShellExecution {
  constructor(command, args, options) { Object.assign(this, { command, args, options }); }
}
class Task {
  constructor(definition, scope, name, source, execution, problemMatchers) {
    Object.assign(this, { definition, scope, name, source, execution, problemMatchers });
  }
}

const vscode = new Proxy({
  Disposable,
  EventEmitter,
  ShellExecution,
  Task,
  TaskGroup: { Build: { id: 'build' }, Test: { id: 'test' }, Clean: { id: 'clean' } },
  TaskScope: { Global: 1, Workspace: 2 },
  workspace: new Proxy({
    workspaceFolders: [workspaceFolder],
    getConfiguration: (section) => ({
      get: (key, dflt) => (section === 'tdl' && key in settings ? settings[key] : dflt),
      has: () => false,
      inspect: () => undefined,
      update: async () => {},
    }),
    onDidChangeConfiguration: () => new Disposable(),
    createFileSystemWatcher: () => ({ dispose() {}, onDidCreate: () => new Disposable(), onDidChange: () => new Disposable(), onDidDelete: () => new Disposable() }),
  }, { get: (t, p) => (p in t ? t[p] : standIn(`workspace.${String(p)}`)) }),
  window: new Proxy({
    showErrorMessage: async (msg) => { calls.errors.push(msg); return undefined; },
    createOutputChannel: (name) => ({ name, append() {}, appendLine() {}, show() {}, dispose() {}, clear() {}, replace() {} }),
  }, { get: (t, p) => (p in t ? t[p] : standIn(`window.${String(p)}`)) }),
  tasks: new Proxy({
    registerTaskProvider: (type, provider) => { calls.taskProviders[type] = provider; return new Disposable(); },
  }, { get: (t, p) => (p in t ? t[p] : standIn(`tasks.${String(p)}`)) }),
  commands: new Proxy({
    registerCommand: (id, fn) => { calls.commands[id] = fn; return new Disposable(); },
    executeCommand: async () => undefined,
  }, { get: (t, p) => (p in t ? t[p] : standIn(`commands.${String(p)}`)) }),
}, { get: (t, p) => (p in t ? t[p] : (t[p] = standIn(String(p)))) });

const realLoad = Module._load;
Module._load = function (request, parent, isMain) {
  if (request === 'vscode') return vscode;
  return realLoad.call(this, request, parent, isMain);
};

async function main() {
  const failures = [];
  const check = (label, fn) => {
    try { fn(); } catch (e) { failures.push(`${label}: ${e.message}`); }
  };
  const pkg = require(path.join(dir, 'package.json'));
  const ext = require(path.join(dir, pkg.main));
  check('exports activate/deactivate', () => {
    assert.strictEqual(typeof ext.activate, 'function');
    assert.strictEqual(typeof ext.deactivate, 'function');
  });
  const context = { subscriptions: [], extensionPath: dir, asAbsolutePath: (p) => path.join(dir, p) };
  await ext.activate(context);

  check('task provider registered for type tdl', () => assert.ok(calls.taskProviders.tdl));
  check('restart command registered', () => assert.ok(calls.commands['tdl.restartServer']));
  const provider = calls.taskProviders.tdl;
  if (provider) {
    const tasks = await provider.provideTasks();
    const byName = Object.fromEntries(tasks.map((t) => [t.name, t]));
    check('three tasks with the expected names', () =>
      assert.deepStrictEqual(tasks.map((t) => t.name).sort(), ['TDL: build', 'TDL: check', 'TDL: simulate']));
    const expect = {
      'TDL: check': [['check', '/work/space'], ['$tdl']],
      'TDL: build': [['build', '/work/space', '-o', 'build'], ['$tdl']],
      'TDL: simulate': [['sim', '/work/space'], ['$tdl']],  // no mission.json in /work/space
    };
    for (const [name, [args, matchers]] of Object.entries(expect)) {
      const t = byName[name];
      check(`${name} runs tdl ${args.join(' ')}`, () => {
        assert.ok(t, 'task missing');
        assert.ok(t.execution instanceof ShellExecution, 'not a ShellExecution');
        assert.strictEqual(t.execution.command, 'tdl');
        assert.deepStrictEqual(t.execution.args, args);
        assert.strictEqual(t.execution.options.cwd, '/work/space');
        assert.deepStrictEqual(t.problemMatchers, matchers);
        assert.strictEqual(t.definition.type, 'tdl');
      });
    }
    const custom = new Task({ type: 'tdl', command: 'check', path: 'robots' }, workspaceFolder, 'mine', 'Workspace');
    const resolved = await provider.resolveTask(custom);
    check('resolveTask honours path and keeps the definition', () => {
      assert.ok(resolved);
      assert.deepStrictEqual(resolved.execution.args, ['check', 'robots']);
      assert.strictEqual(resolved.definition, custom.definition);
      assert.strictEqual(resolved.name, 'mine');
    });
    const unknown = await provider.resolveTask(new Task({ type: 'tdl', command: 'nope' }, workspaceFolder, 'x', 'tdl'));
    check('resolveTask rejects an unknown command', () => assert.strictEqual(unknown, undefined));
  }
  check('missing server reported with a helpful message', () => {
    assert.strictEqual(calls.errors.length, 1, `errors shown: ${JSON.stringify(calls.errors)}`);
    assert.match(calls.errors[0], /tdl-lsp-definitely-not-installed" was not found/);
    assert.match(calls.errors[0], /tdl\.server\.path/);
  });
  await ext.deactivate();
  context.subscriptions.forEach((d) => d && typeof d.dispose === 'function' && d.dispose());
  if (failures.length > 0) {
    console.error(`smoke: ${failures.length} failure(s)\n  ${failures.join('\n  ')}`);
    process.exit(1);
  }
  console.log(`smoke: ok (${dir})`);
}

main().catch((e) => { console.error('smoke: crashed:', e && e.stack ? e.stack : e); process.exit(1); });
