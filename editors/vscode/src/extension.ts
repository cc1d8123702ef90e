import * as vscode from 'vscode';
import {
  LanguageClient,
  LanguageClientOptions,
  ServerOptions,
} from 'vscode-languageclient/node';
import { missingServerMessage, resolveServerCommand, resolveTdlCommand } from './server';
import { TDL_COMMANDS, TdlTaskDefinition, isTdlCommand, taskSpec } from './tasks';

const TASK_TYPE = 'tdl';
let client: LanguageClient | undefined;
let outputChannel: vscode.OutputChannel | undefined;
let tdlFileWatcher: vscode.FileSystemWatcher | undefined;

function firstWorkspaceFolder(): string | undefined {
  return vscode.workspace.workspaceFolders?.[0]?.uri.fsPath;
}

async function startClient(context: vscode.ExtensionContext): Promise<void> {
  const config = vscode.workspace.getConfiguration('tdl');
  const configured = config.get<string>('server.path', 'tdl-lsp');
  const args = config.get<string[]>('server.args', []);
  const workspaceFolder = firstWorkspaceFolder();
  const command = resolveServerCommand(configured, { workspaceFolder });
  if (command === undefined) {
    // Not awaited: activation must not wait for the user to dismiss the notification.
    void vscode.window.showErrorMessage(missingServerMessage(configured), 'Open Settings').then((choice) => {
      if (choice === 'Open Settings') {
        void vscode.commands.executeCommand('workbench.action.openSettings', 'tdl.server.path');
      }
    });
    return;
  }

  // No `transport` on purpose: tdl-lsp talks over stdio by default, and TransportKind.stdio would
  // append `--stdio` to the arguments.
  const serverOptions: ServerOptions = {
    command,
    args,
    options: { cwd: workspaceFolder, env: process.env },
  };
  if (outputChannel === undefined) {
    outputChannel = vscode.window.createOutputChannel('TDL Language Server');
    context.subscriptions.push(outputChannel);
  }
  if (tdlFileWatcher === undefined) {
    tdlFileWatcher = vscode.workspace.createFileSystemWatcher('**/*.tdl');
    context.subscriptions.push(tdlFileWatcher);
  }
  const clientOptions: LanguageClientOptions = {
    documentSelector: [
      { scheme: 'file', language: 'tdl' },
      { scheme: 'untitled', language: 'tdl' },
    ],
    synchronize: {
      fileEvents: tdlFileWatcher,
    },
    // What tdl-lsp reads at initialize (tdl_lsp.server.initialize).
    initializationOptions: { maxDiagnostics: config.get<number>('server.maxDiagnostics', 1000) },
    outputChannel,
  };
  // The id 'tdl' makes the client read the `tdl.trace.server` setting.
  const newClient = new LanguageClient('tdl', 'TDL Language Server', serverOptions, clientOptions);
  client = newClient;
  context.subscriptions.push(newClient);
  try {
    await newClient.start();
  } catch (err) {
    const message = err instanceof Error ? err.message : String(err);
    void vscode.window.showErrorMessage(`TDL: could not start the language server "${command}": ${message}`);
  }
}

async function stopClient(): Promise<void> {
  const old = client;
  client = undefined;
  if (old !== undefined) {
    try {
      await old.stop();
    } catch {
      // already stopped or never started
    }
  }
}

/** The `tdl` command the tasks run (the `tdl.path` setting; see resolveTdlCommand). */
function tdlCommand(folder: vscode.WorkspaceFolder): string {
  const config = vscode.workspace.getConfiguration('tdl', folder.uri);
  const opts = { workspaceFolder: folder.uri.fsPath };
  const server = resolveServerCommand(config.get<string>('server.path', 'tdl-lsp'), opts);
  return resolveTdlCommand(config.get<string>('path', ''), server, opts);
}

function makeTask(definition: TdlTaskDefinition, folder: vscode.WorkspaceFolder, name?: string): vscode.Task {
  const spec = taskSpec(definition, folder.uri.fsPath);
  const execution = new vscode.ShellExecution(tdlCommand(folder), spec.args, { cwd: folder.uri.fsPath });
  const task = new vscode.Task(definition, folder, name || spec.name, 'tdl', execution, spec.problemMatchers);
  if (spec.group === 'build') {
    task.group = vscode.TaskGroup.Build;
  } else if (spec.group === 'test') {
    task.group = vscode.TaskGroup.Test;
  }
  return task;
}

export class TdlTaskProvider implements vscode.TaskProvider {
  provideTasks(): vscode.Task[] {
    const folders = vscode.workspace.workspaceFolders ?? [];
    return folders.flatMap((folder) =>
      TDL_COMMANDS.map((command) => makeTask({ type: TASK_TYPE, command }, folder)));
  }

  resolveTask(task: vscode.Task): vscode.Task | undefined {
    const definition = task.definition as TdlTaskDefinition;
    if (!isTdlCommand(definition.command)) {
      return undefined;
    }
    const folder = typeof task.scope === 'object' ? task.scope : vscode.workspace.workspaceFolders?.[0];
    if (folder === undefined) {
      return undefined;
    }
    // The same definition object must be returned: VS Code matches tasks.json entries by it.
    return makeTask(definition, folder, task.name);
  }
}

export async function activate(context: vscode.ExtensionContext): Promise<void> {
  context.subscriptions.push(vscode.tasks.registerTaskProvider(TASK_TYPE, new TdlTaskProvider()));
  context.subscriptions.push(vscode.commands.registerCommand('tdl.restartServer', async () => {
    await stopClient();
    await startClient(context);
  }));
  context.subscriptions.push(vscode.workspace.onDidChangeConfiguration(async (event) => {
    if (event.affectsConfiguration('tdl.server')) {
      await stopClient();
      await startClient(context);
    }
  }));
  await startClient(context);
}

export async function deactivate(): Promise<void> {
  await stopClient();
}
