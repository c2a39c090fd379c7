//! The language server reads nothing outside the workspace (issue 19 item 15), through the
//! real binary: a `use` or `table()` path that leads out of the workspace folders (or the
//! root URI; with neither, the document's own folder) is not read, and its diagnostic says
//! why; the same paths inside the workspace are read.

use std::path::{Path, PathBuf};

use serde_json::json;

use crate::lsp_transport::Server;

/// `<tmp>/<name>/ws/model.blk` importing `../outside.blk` and reading `../outside.csv`,
/// and a link inside the workspace to the file outside it.
fn layout(name: &str) -> (PathBuf, PathBuf) {
    let top = std::env::temp_dir().join(format!("blk-lsp-ws-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&top);
    let workspace = top.join("ws");
    std::fs::create_dir_all(&workspace).expect("a folder");
    std::fs::write(
        top.join("outside.blk"),
        "block Secret {\n    in u: 1\n    out y: 1\n    y = u\n}\n",
    )
    .expect("a file");
    std::fs::write(top.join("outside.csv"), "x,y\n0,1\n1,2\n").expect("a file");
    std::fs::write(workspace.join("inside.csv"), "x,y\n0,1\n1,2\n").expect("a file");
    std::fs::write(
        workspace.join("lib.blk"),
        "block Inner {\n    in u: 1\n    out y: 1\n    y = u\n}\n",
    )
    .expect("a file");
    std::os::unix::fs::symlink(top.join("outside.blk"), workspace.join("link.blk"))
        .expect("a link");
    (top, workspace)
}

const MODEL: &str = "use \"../outside.blk\"::Secret
use \"./link.blk\"::*
use \"./lib.blk\"::Inner

block Top {
    in u: 1
    out y: 1
    out far: 1
    out near: 1
    inner = Inner(u = u)
    y = inner.y
    far = interp(table(\"../outside.csv\", \"x\"), table(\"../outside.csv\", \"y\"), u)
    near = interp(table(\"inside.csv\", \"x\"), table(\"inside.csv\", \"y\"), u)
}
";

fn open(server: &mut Server, path: &Path) -> Vec<String> {
    let uri = format!("file://{}", path.display());
    server.send_message(&json!({
        "jsonrpc": "2.0", "method": "textDocument/didOpen",
        "params": { "textDocument": { "uri": uri, "languageId": "blk", "version": 1,
            "text": MODEL } }
    }));
    let diagnostics = server.diagnostics(&uri);
    diagnostics
        .as_array()
        .into_iter()
        .flatten()
        .map(|diagnostic| {
            format!(
                "{}:{} {}",
                diagnostic["range"]["start"]["line"],
                diagnostic["code"].as_str().unwrap_or(""),
                diagnostic["message"].as_str().unwrap_or("")
            )
        })
        .collect()
}

fn assert_refused_outside(messages: &[String], top: &Path) {
    let outside = |line: u32, written: &str| {
        messages.iter().any(|message| {
            message.starts_with(&format!("{line}:"))
                && message.contains(written)
                && message.contains("outside the workspace")
        })
    };
    assert!(outside(0, "../outside.blk"), "{messages:#?}");
    assert!(outside(1, "./link.blk"), "{messages:#?}");
    assert!(outside(11, "../outside.csv"), "{messages:#?}");
    // What is inside is read: no diagnostic on lines 2 (lib.blk), 9 (its block) and 12
    // (inside.csv).
    assert!(
        !messages.iter().any(|message| ["2:", "9:", "12:"]
            .iter()
            .any(|line| message.starts_with(line))),
        "{messages:#?}"
    );
    assert!(
        messages.iter().all(|message| !message.contains("in u: 1")),
        "a file outside was quoted: {messages:#?}"
    );
    let _ = std::fs::remove_dir_all(top);
}

#[test]
fn workspace_folders_bound_what_is_read() {
    let (top, workspace) = layout("folders");
    let mut server = Server::start(&[&workspace]);
    let messages = open(&mut server, &workspace.join("model.blk"));
    assert_refused_outside(&messages, &top);
    let (status, _) = server.finish();
    assert_eq!(status, Some(0));
}

#[test]
fn the_root_uri_bounds_what_is_read() {
    let (top, workspace) = layout("root");
    let mut server = Server::start_with_params(json!({
        "capabilities": {}, "processId": null,
        "rootUri": format!("file://{}", workspace.display()),
    }));
    let messages = open(&mut server, &workspace.join("model.blk"));
    assert_refused_outside(&messages, &top);
    let (status, _) = server.finish();
    assert_eq!(status, Some(0));
}

#[test]
fn without_a_workspace_the_documents_folder_bounds_what_is_read() {
    let (top, workspace) = layout("none");
    let mut server = Server::start(&[]);
    let messages = open(&mut server, &workspace.join("model.blk"));
    assert_refused_outside(&messages, &top);
    let (status, _) = server.finish();
    assert_eq!(status, Some(0));
}
