// Finding the language server executable. Kept free of the `vscode` module so it can be unit-tested
// with plain Node.
import * as fs from 'fs';
import * as os from 'os';
import * as path from 'path';

export interface ResolveOptions {
  /** First workspace folder, used for `${workspaceFolder}` and relative paths. */
  workspaceFolder?: string;
  env?: NodeJS.ProcessEnv;
  platform?: NodeJS.Platform;
  homedir?: string;
}

/** Expands `${workspaceFolder}`, `${userHome}` and a leading `~`, and makes a relative path with a
 * directory part absolute against the workspace folder. A bare command name is returned unchanged. */
export function expandServerPath(configured: string, opts: ResolveOptions = {}): string {
  const home = opts.homedir ?? os.homedir();
  let p = configured.trim();
  if (opts.workspaceFolder !== undefined) {
    p = p.split('${workspaceFolder}').join(opts.workspaceFolder);
  }
  p = p.split('${userHome}').join(home);
  if (p === '~' || p.startsWith('~/') || p.startsWith('~\\')) {
    p = path.join(home, p.slice(1));
  }
  const hasDir = p.includes('/') || p.includes('\\');
  if (hasDir && !path.isAbsolute(p) && opts.workspaceFolder !== undefined) {
    p = path.resolve(opts.workspaceFolder, p);
  }
  return p;
}

function isExecutableFile(file: string, platform: NodeJS.Platform): boolean {
  try {
    if (!fs.statSync(file).isFile()) {
      return false;
    }
    if (platform !== 'win32') {
      fs.accessSync(file, fs.constants.X_OK);
    }
    return true;
  } catch {
    return false;
  }
}

/** Returns the absolute path of the executable that `configured` names, or undefined when there is
 * none: a name without a directory part is looked up on PATH (with PATHEXT on Windows). */
export function resolveServerCommand(configured: string, opts: ResolveOptions = {}): string | undefined {
  const env = opts.env ?? process.env;
  const platform = opts.platform ?? process.platform;
  const expanded = expandServerPath(configured, opts);
  if (expanded === '') {
    return undefined;
  }
  const exts = platform === 'win32'
    ? ['', ...(env.PATHEXT ?? '.COM;.EXE;.BAT;.CMD').split(';').filter((e) => e !== '')]
    : [''];
  const candidates = (base: string) => exts.map((ext) => base + ext);
  if (expanded.includes('/') || expanded.includes('\\')) {
    return candidates(path.resolve(expanded)).find((c) => isExecutableFile(c, platform));
  }
  const pathVar = env.PATH ?? env.Path ?? '';
  const sep = platform === 'win32' ? ';' : ':';
  for (const dir of pathVar.split(sep)) {
    if (dir === '') {
      continue;
    }
    const found = candidates(path.join(dir, expanded)).find((c) => isExecutableFile(c, platform));
    if (found !== undefined) {
      return found;
    }
  }
  return undefined;
}

export function missingServerMessage(configured: string): string {
  return `TDL: the language server "${configured}" was not found. Install the TDL toolchain `
    + '(`pip install -e .` in the TDL repository puts `tdl-lsp` on PATH, e.g. in its .venv/bin) '
    + 'or set "tdl.server.path" to the full path of tdl-lsp. Syntax highlighting and tasks work without it.';
}

/** The `tdl` executable the extension's tasks run: the `tdl.path` setting if given (resolved like
 * the server's path), else the `tdl` next to the resolved language server (one install has both),
 * else a bare `tdl` for the shell to find on PATH. */
export function resolveTdlCommand(configured: string, resolvedServer: string | undefined,
                                  opts: ResolveOptions = {}): string {
  const platform = opts.platform ?? process.platform;
  if (configured.trim() !== '') {
    return resolveServerCommand(configured, opts) ?? expandServerPath(configured, opts);
  }
  if (resolvedServer !== undefined) {
    const exts = platform === 'win32' ? ['.exe', '.cmd', '.bat', ''] : [''];
    for (const ext of exts) {
      const sibling = path.join(path.dirname(resolvedServer), 'tdl' + ext);
      if (isExecutableFile(sibling, platform)) {
        return sibling;
      }
    }
  }
  return 'tdl';
}
