// The VS Code client: starts `rp lsp` (the command in the setting rplang.server.command)
// and hands it every .rp document. Everything else (diagnostics, hover, completion,
// navigation, rename, colours, formatting) is the server's.
// Debugging (launch configurations of type "rp") runs `rp debug --dap` (the setting
// rplang.debugger.command), which speaks the Debug Adapter Protocol on stdio.
"use strict";

const vscode = require("vscode");
const { LanguageClient } = require("vscode-languageclient/node");

let client;

function activate(context) {
  context.subscriptions.push(
    vscode.debug.registerDebugAdapterDescriptorFactory("rp", {
      createDebugAdapterDescriptor() {
        const [command, ...args] = vscode.workspace
          .getConfiguration("rplang")
          .get("debugger.command", ["rp", "debug", "--dap"]);
        return new vscode.DebugAdapterExecutable(command, args);
      },
    }),
  );
  const [command, ...args] = vscode.workspace.getConfiguration("rplang").get("server.command", ["rp", "lsp"]);
  const server = { command, args };
  client = new LanguageClient(
    "rplang",
    "rplang",
    { run: server, debug: server },
    { documentSelector: [{ language: "rp" }] },
  );
  context.subscriptions.push(client);
  return client.start().catch((error) => {
    vscode.window.showErrorMessage(
      `rplang: cannot start '${[command, ...args].join(" ")}' (${error.message}). ` +
        "Install the server with: pip install 'rplang[lsp]'",
    );
  });
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
