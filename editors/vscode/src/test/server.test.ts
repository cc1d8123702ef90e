import { test } from 'node:test';
import * as assert from 'node:assert/strict';
import * as fs from 'fs';
import * as os from 'os';
import * as path from 'path';
import { expandServerPath, missingServerMessage, resolveServerCommand, resolveTdlCommand } from '../server';

function tempDir(): string {
  return fs.mkdtempSync(path.join(os.tmpdir(), 'tdl-vscode-'));
}

function touch(file: string, mode: number): string {
  fs.mkdirSync(path.dirname(file), { recursive: true });
  fs.writeFileSync(file, '#!/bin/sh\n');
  fs.chmodSync(file, mode);
  return file;
}

test('expandServerPath', () => {
  const opts = { workspaceFolder: '/ws', homedir: '/home/u' };
  assert.equal(expandServerPath('tdl-lsp', opts), 'tdl-lsp');
  assert.equal(expandServerPath('${workspaceFolder}/.venv/bin/tdl-lsp', opts), '/ws/.venv/bin/tdl-lsp');
  assert.equal(expandServerPath('.venv/bin/tdl-lsp', opts), path.resolve('/ws', '.venv/bin/tdl-lsp'));
  assert.equal(expandServerPath('~/bin/tdl-lsp', opts), path.join('/home/u', 'bin/tdl-lsp'));
  assert.equal(expandServerPath('${userHome}/bin/tdl-lsp', opts), '/home/u/bin/tdl-lsp');
  assert.equal(expandServerPath(' /abs/tdl-lsp ', opts), '/abs/tdl-lsp');
});

test('a bare name is looked up on PATH', { skip: process.platform === 'win32' }, () => {
  const dir = tempDir();
  const exe = touch(path.join(dir, 'b', 'tdl-lsp'), 0o755);
  touch(path.join(dir, 'a', 'tdl-lsp'), 0o644); // not executable: skipped
  const env = { PATH: [path.join(dir, 'a'), '', path.join(dir, 'b')].join(':') };
  assert.equal(resolveServerCommand('tdl-lsp', { env }), exe);
  assert.equal(resolveServerCommand('other-lsp', { env }), undefined);
  assert.equal(resolveServerCommand('tdl-lsp', { env: {} }), undefined);
});

test('a path is checked where it points, relative to the workspace folder', { skip: process.platform === 'win32' }, () => {
  const dir = tempDir();
  const exe = touch(path.join(dir, '.venv', 'bin', 'tdl-lsp'), 0o755);
  assert.equal(resolveServerCommand('.venv/bin/tdl-lsp', { workspaceFolder: dir, env: {} }), exe);
  assert.equal(resolveServerCommand(exe, { env: {} }), exe);
  assert.equal(resolveServerCommand('${workspaceFolder}/.venv/bin/tdl-lsp', { workspaceFolder: dir, env: {} }), exe);
  assert.equal(resolveServerCommand(path.join(dir, '.venv', 'bin'), { env: {} }), undefined, 'a directory is not a server');
  assert.equal(resolveServerCommand(path.join(dir, 'missing'), { env: {} }), undefined);
  assert.equal(resolveServerCommand('', { env: {} }), undefined);
});

test('PATHEXT is used on Windows', () => {
  const dir = tempDir();
  const exe = touch(path.join(dir, 'tdl-lsp.EXE'), 0o644);
  const env = { Path: dir, PATHEXT: '.COM;.EXE' };
  assert.equal(resolveServerCommand('tdl-lsp', { env, platform: 'win32' }), path.join(dir, 'tdl-lsp.EXE'));
  assert.ok(fs.existsSync(exe));
});

test('the missing-server message says what to do', () => {
  const msg = missingServerMessage('tdl-lsp');
  assert.match(msg, /"tdl-lsp" was not found/);
  assert.match(msg, /tdl\.server\.path/);
  assert.match(msg, /pip install/);
});

test('the tasks run the tdl next to the server, a configured one, or tdl from PATH', { skip: process.platform === 'win32' }, () => {
  const dir = tempDir();
  const server = touch(path.join(dir, 'venv', 'bin', 'tdl-lsp'), 0o755);
  const tdl = touch(path.join(dir, 'venv', 'bin', 'tdl'), 0o755);
  assert.equal(resolveTdlCommand('', server), tdl);
  assert.equal(resolveTdlCommand('', undefined), 'tdl');
  const lone = touch(path.join(dir, 'other', 'tdl-lsp'), 0o755);
  assert.equal(resolveTdlCommand('', lone), 'tdl');  // no tdl beside it: PATH decides
  const mine = touch(path.join(dir, 'mine', 'tdl'), 0o755);
  assert.equal(resolveTdlCommand('${workspaceFolder}/mine/tdl', server, { workspaceFolder: dir }), mine);
  assert.equal(resolveTdlCommand('tdl', server, { env: { PATH: path.join(dir, 'mine') } }), mine);
});
