// The `tdl` task type: which command line each task runs. Free of the `vscode` module so it can be
// unit-tested with plain Node; extension.ts turns these into vscode.Task objects.

import * as fs from 'fs';
import * as path from 'path';

export type TdlCommand = 'check' | 'build' | 'sim';

export interface TdlTaskDefinition {
  type: 'tdl';
  command: TdlCommand;
  /** File or folder given to tdl; defaults to the workspace folder. */
  path?: string;
  /** sim: the mission file; defaults to mission.json (or .yaml) in the project folder, when there is one. */
  mission?: string;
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

/** The mission `tdl sim` runs: the definition's, else mission.json / mission.yaml beside the project. */
export function missionFile(definition: TdlTaskDefinition, target: string,
  exists: (p: string) => boolean = fs.existsSync): string | undefined {
  if (definition.mission !== undefined && definition.mission.trim() !== '') {
    return definition.mission;
  }
  return ['mission.json', 'mission.yaml', 'mission.yml'].map((f) => path.join(target, f)).find((p) => exists(p));
}

/** The arguments given to the `tdl` executable for one task. */
export function taskSpec(definition: TdlTaskDefinition, workspaceFolder: string,
  exists: (p: string) => boolean = fs.existsSync): TdlTaskSpec {
  const target = definition.path !== undefined && definition.path.trim() !== '' ? definition.path : workspaceFolder;
  switch (definition.command) {
    case 'check':
      return { name: TASK_NAMES.check, args: ['check', target], problemMatchers: ['$tdl'], group: 'test' };
    case 'build':
      return { name: TASK_NAMES.build, args: ['build', target, '-o', 'build'], problemMatchers: ['$tdl'], group: 'build' };
    case 'sim': {
      // tdl sim builds first and prints the build's diagnostics as tdl check does: $tdl places them
      const mission = missionFile(definition, target, exists);
      return { name: TASK_NAMES.sim, args: ['sim', target, ...(mission ? ['--mission', mission] : [])],
        problemMatchers: ['$tdl'] };
    }
  }
}
