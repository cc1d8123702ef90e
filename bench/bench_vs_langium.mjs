// The Langium side of bench/bench_vs_langium.py: TDL's grammar in Langium 4 (indentation-aware
// lexer, the grammar interpreted at start-up with createServicesForGrammar), run under Node from
// bench/.langium (where bench_vs_langium.py installs langium and node from npm). It is copied there
// as run.mjs so that `langium` resolves from that folder's node_modules.
//
//   node run.mjs repeat FILE ROUNDS   full builds (parse, link, validate) of one file; JSON of times
//   node run.mjs first DIR            services + first build of every .tdl file under DIR; JSON
//   node run.mjs check DIR            the same as a command: diagnostics printed, exit code 1 on errors
//
// Embedded Python and YAML are one CODE_BLOCK token each, as TDL's own lexer keeps them opaque: a
// custom token after a code-block header line takes every following line indented more than the
// header (a Langium TDL would do the same; reading them as TDL tokens is ten times slower). Cross
// references: an action reference links to a SimpleAction of any file (exported from every robot).
import { readFileSync, readdirSync, statSync } from 'node:fs';
import { join } from 'node:path';
import { performance } from 'node:perf_hooks';
import { createToken } from 'chevrotain';
import { DefaultScopeComputation, EmptyFileSystem, IndentationAwareLexer, IndentationAwareTokenBuilder, URI } from 'langium';
import { createServicesForGrammar } from 'langium/grammar';

const GRAMMAR = String.raw`
grammar Tdl
entry Model: (robots+=Robot | composites+=CompositeTask)*;

Robot: 'robot' name=ID ':' INDENT members+=Member+ DEDENT;
Member: PublishedData | Setup | SimpleAction | CustomNode | ProvidedNode;
PublishedData: 'PublishedData' ':' INDENT topics+=Topic+ DEDENT;
Topic: name=ID ':' topic=STRING;
Setup: 'setup' ':' code=CODE_BLOCK;
SimpleAction: 'simpleAction' name=ID '(' (params+=Param (',' params+=Param)*)? ')' ':' code=CODE_BLOCK;
Param: name=ID;
CustomNode: 'rosNode' name=ID '(' ')' ':' code=CODE_BLOCK;
ProvidedNode: 'rosNode' name=ID '(' executable=STRING ',' node=STRING (',' args=STRING)? ')' ':'
    (INDENT 'Parameters' ':' parameters=CODE_BLOCK DEDENT)?;

CompositeTask: 'compositeTask' name=ID '(' (params+=Param (',' params+=Param)*)? ')' ':' INDENT tasks+=Task+ DEDENT;
Task: 'task' name=ID '(' ')' ':' INDENT refs+=ActionRef+ DEDENT;
ActionRef: action=[SimpleAction:ID] '(' (options+=RefOption (',' options+=RefOption)*)? ')' ':';
RefOption: IdOption | SyncOption | AfterOption | ArgsOption | Positional;
IdOption: 'id' '=' value=STRING;
SyncOption: 'sync' '(' group=NUMBER ')';
AfterOption: 'after' '(' ids+=STRING (',' ids+=STRING)* ')';
ArgsOption: 'args' '=' '(' values+=Value (',' values+=Value)* ')';
Positional: name=ID;
Value returns string: STRING | NUMBER;

terminal CODE_BLOCK: 'synthetic:codeblock';
terminal INDENT: 'synthetic:indent';
terminal DEDENT: 'synthetic:dedent';
terminal ID: /[A-Za-z_][A-Za-z0-9_]*/;
terminal STRING: /"(\\.|[^"\\\n])*"|'(\\.|[^'\\\n])*'/;
terminal NUMBER: /-?[0-9]+(\.[0-9]*)?/;
hidden terminal WS: /[\t ]+/;
hidden terminal NL: /[\r\n]+/;
hidden terminal COMMENT: /#[^\n\r]*/;
`;

const CODE_HEADER = /^[ \t]*(?:setup[ \t]*:|Parameters[ \t]*:|simpleAction[ \t]+[A-Za-z_]\w*[ \t]*\([^()\n]*\)[ \t]*:|rosNode[ \t]+[A-Za-z_]\w*[ \t]*\([ \t]*\)[ \t]*:)[ \t]*(?:#[^\n]*)?$/;

function indentWidth(line) {
    let w = 0;
    for (const ch of line) {
        if (ch === ' ') w += 1;
        else if (ch === '\t') w += 4 - (w % 4);
        else break;
    }
    return w;
}

// At the line break that ends a code-block header: the block's lines (up to the last one indented
// more than the header; blank lines inside kept) as one token.
function matchCodeBlock(text, offset) {
    if (text.charCodeAt(offset) !== 10 && text.charCodeAt(offset) !== 13) return null;
    const lineStart = text.lastIndexOf('\n', offset - 1) + 1;
    const header = text.slice(lineStart, offset);
    if (!CODE_HEADER.test(header)) return null;
    const width = indentWidth(header);
    let pos = text.indexOf('\n', offset);
    let end = -1;
    while (pos !== -1 && pos < text.length) {
        const next = text.indexOf('\n', pos + 1);
        const lineEnd = next === -1 ? text.length : next;
        const line = text.slice(pos + 1, lineEnd);
        if (line.trim() !== '') {
            if (indentWidth(line) <= width) break;
            end = lineEnd;
        }
        pos = next;
    }
    if (end === -1) return null;
    const image = text.slice(offset, end).replace(/[\r]+$/, '');
    const m = [image];
    m.index = offset;
    return m;
}

class TdlTokenBuilder extends IndentationAwareTokenBuilder {
    // Langium 4.4 counts the lines of the whole text before every INDENT/DEDENT token (quadratic in
    // the file: 1.4 s for one 8k-line file); counted on from the previous token instead, Langium's
    // own result, so that Langium is measured at its best.
    getLineNumber(text, offset) {
        if (this._lnText !== text || offset < this._lnOffset) {
            this._lnText = text;
            this._lnOffset = 0;
            this._lnLine = 1;
        }
        let line = this._lnLine;
        for (let i = this._lnOffset; i < offset; i++) {
            const c = text.charCodeAt(i);
            if (c === 10 || (c === 13 && text.charCodeAt(i + 1) !== 10)) line++;
        }
        this._lnOffset = offset;
        this._lnLine = line;
        return line;
    }

    buildTerminalToken(terminal) {
        if (terminal.name === 'CODE_BLOCK') {
            return createToken({ name: 'CODE_BLOCK', pattern: { exec: matchCodeBlock }, line_breaks: true,
                                 start_chars_hint: ['\n', '\r'] });
        }
        return super.buildTerminalToken(terminal);
    }
}

class TdlScopeComputation extends DefaultScopeComputation {
    // Every simple action is visible from every file (TDL's implementations are workspace-wide).
    async collectExportedSymbols(document) {
        const exports = [];
        for (const robot of document.parseResult.value.robots ?? []) {
            for (const member of robot.members) {
                if (member.$type === 'SimpleAction') {
                    exports.push(this.descriptions.createDescription(member, member.name, document));
                }
            }
        }
        return exports;
    }
}

async function services() {
    return createServicesForGrammar({
        grammar: GRAMMAR,
        languageMetaData: { caseInsensitive: false, fileExtensions: ['.tdl'], languageId: 'tdl', mode: 'production' },
        module: {
            parser: {
                TokenBuilder: () => new TdlTokenBuilder(),
                Lexer: (s) => new IndentationAwareLexer(s),
            },
            references: { ScopeComputation: (s) => new TdlScopeComputation(s) },
        },
    });
}

function tdlFiles(dir) {
    const out = [];
    for (const name of readdirSync(dir).sort()) {
        const p = join(dir, name);
        if (statSync(p).isDirectory()) out.push(...tdlFiles(p));
        else if (name.endsWith('.tdl')) out.push(p);
    }
    return out;
}

async function buildAll(svc, files, texts) {
    const shared = svc.shared;
    const factory = shared.workspace.LangiumDocumentFactory;
    const documents = shared.workspace.LangiumDocuments;
    for (const uri of [...documents.all].map((d) => d.uri)) documents.deleteDocument(uri);
    const docs = files.map((f, i) => {
        const doc = factory.fromString(texts[i], URI.file(f));
        documents.addDocument(doc);
        return doc;
    });
    await shared.workspace.DocumentBuilder.build(docs, { validation: true });
    let diagnostics = 0, errors = 0;
    for (const d of docs) {
        diagnostics += d.diagnostics?.length ?? 0;
        errors += (d.diagnostics ?? []).filter((x) => x.severity === 1).length;
    }
    return { docs, diagnostics, errors };
}

const [mode, target, rounds] = process.argv.slice(2);
if (mode === 'repeat') {
    const svc = await services();
    const text = readFileSync(target, 'utf-8');
    const times = [];
    let last;
    for (let i = 0; i < Number(rounds || 10); i++) {
        const t0 = performance.now();
        last = await buildAll(svc, [target], [text]);
        times.push(performance.now() - t0);
    }
    console.log(JSON.stringify({ times_ms: times, diagnostics: last.diagnostics, errors: last.errors,
                                 rss_mb: process.memoryUsage().rss / 2 ** 20 }));
} else if (mode === 'first' || mode === 'check') {
    const t0 = performance.now();
    const files = tdlFiles(target);
    const texts = files.map((f) => readFileSync(f, 'utf-8'));
    const t1 = performance.now();
    const svc = await services();
    const t2 = performance.now();
    const result = await buildAll(svc, files, texts);
    const t3 = performance.now();
    if (mode === 'check') {
        for (const d of result.docs) {
            for (const x of d.diagnostics ?? []) {
                console.log(`${d.uri.fsPath}:${x.range.start.line + 1}:${x.range.start.character + 1}: ${x.message}`);
            }
        }
        process.exitCode = result.errors ? 1 : 0;
    } else {
        console.log(JSON.stringify({ files: files.length, read_ms: t1 - t0, services_ms: t2 - t1, build_ms: t3 - t2,
                                     total_ms: t3 - t0, diagnostics: result.diagnostics, errors: result.errors,
                                     rss_mb: process.memoryUsage().rss / 2 ** 20 }));
    }
} else {
    console.error('usage: node run.mjs repeat FILE ROUNDS | first DIR | check DIR');
    process.exitCode = 2;
}
