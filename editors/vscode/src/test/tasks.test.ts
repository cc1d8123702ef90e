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
  const none = () => false;
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'sim' }, '/ws', none).args, ['sim', '/ws']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'sim', path: '  ' }, '/ws', none).args, ['sim', '/ws']);
});

test('an explicit path is passed through', () => {
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'check', path: 'robots/youbot.tdl' }, '/ws').args,
    ['check', 'robots/youbot.tdl']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'build', path: 'mission' }, '/ws').args,
    ['build', 'mission', '-o', 'build']);
});

test('every task uses the $tdl problem matcher (sim prints its build diagnostics too)', () => {
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'check' }, '/ws').problemMatchers, ['$tdl']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'build' }, '/ws').problemMatchers, ['$tdl']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'sim' }, '/ws', () => false).problemMatchers, ['$tdl']);
  assert.equal(taskSpec({ type: 'tdl', command: 'build' }, '/ws').group, 'build');
});

test('isTdlCommand', () => {
  assert.ok(isTdlCommand('check'));
  assert.ok(!isTdlCommand('allocate'));
  assert.ok(!isTdlCommand(undefined));
});

test('sim runs the project\'s mission file when there is one', () => {
  const has = (f: string) => (p: string) => p === f;
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'sim' }, '/ws', has('/ws/mission.json')).args,
    ['sim', '/ws', '--mission', '/ws/mission.json']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'sim' }, '/ws', has('/ws/mission.yaml')).args,
    ['sim', '/ws', '--mission', '/ws/mission.yaml']);
  assert.deepEqual(taskSpec({ type: 'tdl', command: 'sim', mission: 'm2.json' }, '/ws', has('/ws/mission.json')).args,
    ['sim', '/ws', '--mission', 'm2.json']);
});
