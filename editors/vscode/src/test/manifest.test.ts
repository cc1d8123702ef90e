// Checks of package.json, the problem matcher and the language configuration.
import { test } from 'node:test';
import * as assert from 'node:assert/strict';
import * as fs from 'fs';
import * as path from 'path';
import { TDL_COMMANDS } from '../tasks';

const root = path.join(__dirname, '..', '..');
// eslint-disable-next-line @typescript-eslint/no-explicit-any
const pkg: any = JSON.parse(fs.readFileSync(path.join(root, 'package.json'), 'utf8'));
// eslint-disable-next-line @typescript-eslint/no-explicit-any
const langConfig: any = JSON.parse(fs.readFileSync(path.join(root, 'language-configuration.json'), 'utf8'));

test('language, grammar and configuration contributions', () => {
  const lang = pkg.contributes.languages.find((l: { id: string }) => l.id === 'tdl');
  assert.deepEqual(lang.extensions, ['.tdl']);
  assert.ok(fs.existsSync(path.join(root, lang.configuration)));
  const grammar = pkg.contributes.grammars[0];
  assert.equal(grammar.scopeName, 'source.tdl');
  const tm = JSON.parse(fs.readFileSync(path.join(root, grammar.path), 'utf8'));
  assert.equal(tm.scopeName, grammar.scopeName);
  assert.deepEqual(Object.values(grammar.embeddedLanguages).sort(), ['python', 'yaml']);
  const props = pkg.contributes.configuration.properties;
  assert.equal(props['tdl.server.path'].default, 'tdl-lsp');
  assert.equal(props['tdl.path'].default, '');  // the tasks' tdl: next to the server, else PATH
  assert.equal(props['tdl.server.args'].type, 'array');
  assert.equal(props['tdl.server.maxDiagnostics'].default, 1000);  // tdl_lsp.state.MAX_DIAGNOSTICS
  assert.equal(props['tdl.server.maxDiagnostics'].minimum, 0);
  assert.deepEqual(props['tdl.trace.server'].enum, ['off', 'messages', 'verbose']);
  assert.ok(pkg.activationEvents.includes('onLanguage:tdl'));
  assert.equal(pkg.main, './out/extension.js');
});

test('the task definition matches the task provider', () => {
  const def = pkg.contributes.taskDefinitions.find((d: { type: string }) => d.type === 'tdl');
  assert.deepEqual(def.required, ['command']);
  assert.deepEqual(def.properties.command.enum, [...TDL_COMMANDS]);
  assert.equal(def.properties.path.type, 'string');
});

function matcher() {
  const m = pkg.contributes.problemMatchers.find((x: { name: string }) => x.name === 'tdl');
  assert.ok(m, '$tdl problem matcher missing');
  return { m, re: new RegExp(m.pattern.regexp) };
}

test('$tdl matches gcc-style tdl check lines', () => {
  const { m, re } = matcher();
  const p = m.pattern;
  const cases: [string, string, string, string, string, string, string | undefined][] = [
    ['robots/youbot.tdl:12:5: error: unknown simple action \'jump\' [TDL102]',
      'robots/youbot.tdl', '12', '5', 'error', 'unknown simple action \'jump\'', 'TDL102'],
    ['/abs/tasks.tdl:3:9: warning: unused parameter lat [TDL110]', '/abs/tasks.tdl', '3', '9', 'warning', 'unused parameter lat', 'TDL110'],
    ['tasks.tdl:1:1: information: composite task has one task [TDL300]', 'tasks.tdl', '1', '1', 'info', 'composite task has one task', 'TDL300'],
    ['tasks.tdl:7:2: hint: could be simpler [TDL301]', 'tasks.tdl', '7', '2', 'hint', 'could be simpler', 'TDL301'],
    ['C:\\work\\pc.tdl:4:10: error: expected ":" [TDL001]', 'C:\\work\\pc.tdl', '4', '10', 'error', 'expected ":"', 'TDL001'],
    ['my robots/a:b.tdl:2:3: error: bad [TDL002]', 'my robots/a:b.tdl', '2', '3', 'error', 'bad', 'TDL002'],
  ];
  for (const [line, file, ln, col, sev, msg, code] of cases) {
    const g = re.exec(line);
    assert.ok(g, `no match: ${line}`);
    assert.deepEqual([g[p.file], g[p.line], g[p.column], g[p.severity], g[p.message], g[p.code]],
      [file, ln, col, sev, msg, code], line);
  }
});

test('$tdl severities are ones VS Code understands', () => {
  // VS Code maps error/warning/info itself and hint to info; "information" would fall back to the
  // matcher default (error), which is why the pattern captures only "info" of "information".
  const { re, m } = matcher();
  for (const sev of ['error', 'warning', 'information', 'hint']) {
    const g = re.exec(`a.tdl:1:1: ${sev}: x [TDL001]`);
    assert.ok(g);
    assert.ok(['error', 'warning', 'info', 'hint'].includes(g[m.pattern.severity]), sev);
  }
});

test('$tdl ignores the summary and other output', () => {
  const { re } = matcher();
  for (const line of ['3 file(s) checked: 1 error(s), 0 warning(s), 2 note(s)', '', 'Traceback (most recent call last):',
    'a.tdl:1:1: fatal: nope [TDL001]']) {
    assert.equal(re.exec(line), null, line);
  }
});

test('indentation: increase after block headers and Python/YAML lines ending with ":" only', () => {
  const inc = new RegExp(langConfig.indentationRules.increaseIndentPattern);
  const yes = ['robot pioneer3at:', '\tPublishedData:', '\tsetup:', '\tsimpleAction goTo(lat,lng):     ',
    '\trosNode move_base("move_base","move_base_node"):  ', '\t\tParameters:', 'compositeTask Play_Ball(lat,lng):  # c',
    '\ttask defend_goal():', '\t\tdef callback(data):', '\t\twhile (not rospy.is_shutdown()):', '\t\tif(x):',
    '\t\telse:', '\t\t\tlocal_costmap: '];
  const no = ['\t\tgoTo(lat,lng):', '\t\tkickBall(after("1")):  ', '\t\tlat: "lat"', '# note:', '\t\tx = 1', '\t\tifx(y):'];
  for (const l of yes) assert.ok(inc.test(l), `should indent after ${JSON.stringify(l)}`);
  for (const l of no) assert.ok(!inc.test(l), `should not indent after ${JSON.stringify(l)}`);
  const dec = new RegExp(langConfig.indentationRules.decreaseIndentPattern);
  assert.ok(!['', 'x:', '\t\tpass'].some((l) => dec.test(l)));
  assert.equal(langConfig.comments.lineComment, '#');
  assert.equal(langConfig.folding.offSide, true);
});
