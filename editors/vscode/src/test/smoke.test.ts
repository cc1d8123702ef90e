import { test } from 'node:test';
import * as assert from 'node:assert/strict';
import { spawnSync } from 'child_process';
import * as path from 'path';

const root = path.join(__dirname, '..', '..');

test('the compiled extension activates under a stand-in vscode module', () => {
  const r = spawnSync(process.execPath, [path.join(root, 'test', 'smoke', 'activate.js'), root], { encoding: 'utf8' });
  assert.equal(r.status, 0, r.stdout + r.stderr);
  assert.match(r.stdout, /smoke: ok/);
});
