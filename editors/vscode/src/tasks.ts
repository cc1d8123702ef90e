// The `tdl` task type: which command line each task runs. Free of the `vscode` module so it can be
// unit-tested with plain Node; extension.ts turns these into vscode.Task objects.

export type TdlCommand = 'check' | 'build' | 'sim';

export interface TdlTaskDefinition {
  type: 'tdl';
  command: TdlCommand;
  /** File or folder given to tdl; defaults to the workspace folder. */
  path?: string;
}

export interface TdlTaskSpec {
  name: string;
  args: string[];
  /** Whether the `$tdl` problem matcher applies (check and build print gcc-style diagnostics). */
  problemMatchers: string[];
  group?: 'build' | 'test';
}

export const TDL_COMMANDS: readonly TdlCommand[] = ['check', 'build', 'sim'];

export const TASK_NAMES: Record<TdlCommand, string> = {
  check: 'TDL: check',
  build: 'TDL: build',
  sim: 'TDL: simulate',
};

export function isTdlCommand(value: unknown): value is TdlCommand {
  return typeof value === 'string' && (TDL_COMMANDS as readonly string[]).includes(value);
}

/** The arguments given to the `tdl` executable for one task. */
export function taskSpec(definition: TdlTaskDefinition, workspaceFolder: string): TdlTaskSpec {
  const target = definition.path !== undefined && definition.path.trim() !== '' ? definition.path : workspaceFolder;
  switch (definition.command) {
    case 'check':
      return { name: TASK_NAMES.check, args: ['check', target], problemMatchers: ['$tdl'], group: 'test' };
    case 'build':
      return { name: TASK_NAMES.build, args: ['build', target, '-o', 'build'], problemMatchers: ['$tdl'], group: 'build' };
    case 'sim':
      return { name: TASK_NAMES.sim, args: ['sim', target], problemMatchers: [] };
  }
}
