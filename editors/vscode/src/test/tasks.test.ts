import { test } from 'node:test';
import * as assert from 'node:assert/strict';
import { TASK_NAMES, TDL_COMMANDS, isTdlCommand, taskSpec } from '../tasks';

test('check, build and sim are the task commands', () => {
  assert.deepEqual([...TDL_COMMANDS], ['check', 'build', 'sim']);
  assert.deepEqual(TASK_NAMES, { check: 'TDL: check', build: 'TDL: build', sim: 'TDL: simulate' });
});

test('the path defaults to the workspace folder', () => {
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'check' }, '/ws').args, ['check', '/ws']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'build' }, '/ws').args, ['build', '/ws', '-o', 'build']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'sim' }, '/ws').args, ['sim', '/ws']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'sim', path: '  ' }, '/ws').args, ['sim', '/ws']);
});

test('an explicit path is passed through', () => {
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'check', path: 'robots/youbot.tdl' }, '/ws').args,
    ['check', 'robots/youbot.tdl']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'build', path: 'mission' }, '/ws').args,
    ['build', 'mission', '-o', 'build']);
});

test('check and build use the $tdl problem matcher, sim none', () => {
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'check' }, '/ws').problemMatchers, ['$tdl']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'build' }, '/ws').problemMatchers, ['$tdl']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'sim' }, '/ws').problemMatchers, []);
  assert.equal(taskSpec({ type: 'tdl', command: 'build' }, '/ws').group, 'build');
});

test('isTdlCommand', () => {
  assert.ok(isTdlCommand('check'));
  assert.ok(!isTdlCommand('allocate'));
  assert.ok(!isTdlCommand(undefined));
});
