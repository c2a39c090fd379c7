"""pytest-lsp over stdio against `blk lsp`: the server as a separate process, as editors run it."""

import json
import subprocess

import pytest_lsp
from lsprotocol import types
from pytest_lsp import ClientServerConfig, LanguageClient

from conftest import BLK, FIXTURES


@pytest_lsp.fixture(config=ClientServerConfig(server_command=[BLK, "lsp"]))
async def client(lsp_client: LanguageClient):
    # Kept on the client so a test can read the announced capabilities.
    lsp_client.initialize_result = await lsp_client.initialize_session(
        types.InitializeParams(
            capabilities=types.ClientCapabilities(),
            root_uri=FIXTURES.as_uri(),
        )
    )
    yield
    await lsp_client.shutdown_session()


def open_fixture(client: LanguageClient, name: str) -> str:
    path = FIXTURES / name
    uri = path.as_uri()
    client.text_document_did_open(
        types.DidOpenTextDocumentParams(
            text_document=types.TextDocumentItem(
                uri=uri, language_id="blk", version=1, text=path.read_text(encoding="utf-8")
            )
        )
    )
    return uri


async def test_capabilities_announce_every_feature(client: LanguageClient):
    result = client.initialize_result.capabilities
    assert result.text_document_sync.change == types.TextDocumentSyncKind.Incremental
    for feature in ["hover_provider", "definition_provider", "references_provider",
                    "completion_provider", "document_symbol_provider", "signature_help_provider",
                    "rename_provider", "document_formatting_provider", "inlay_hint_provider"]:
        assert getattr(result, feature) not in (None, False), feature


async def test_diagnostics_are_those_of_blk_check(client: LanguageClient):
    uri = open_fixture(client, "model.blk")
    await client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    got = [(str(d.code), d.message.split("\n")[0], d.range.start.line) for d in client.diagnostics[uri]]
    check = subprocess.run([BLK, "check", "--format", "json", str(FIXTURES / "model.blk")],
                           capture_output=True, text=True)
    expected = [(d["code"], d["message"], d["range"]["start"]["line"])
                for d in json.loads(check.stdout)["diagnostics"] if d["file"].endswith("model.blk")]
    assert got == expected
    assert any(code.startswith("U") for code, _, _ in got)


async def test_hover_completion_and_rename(client: LanguageClient):
    uri = open_fixture(client, "model.blk")
    await client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    lines = (FIXTURES / "model.blk").read_text(encoding="utf-8").splitlines()
    line = next(i for i, text in enumerate(lines) if "stage = Scale" in text)
    scale = lines[line].index("Scale")
    hover = await client.text_document_hover_async(
        types.HoverParams(text_document=types.TextDocumentIdentifier(uri=uri),
                          position=types.Position(line=line, character=scale)))
    assert "block Scale" in hover.contents.value
    assert "param gain: 1" in hover.contents.value
    assert "Multiplies by a gain." in hover.contents.value

    port_line = next(i for i, text in enumerate(lines) if "stage.y" in text)
    after_dot = lines[port_line].index("stage.") + len("stage.")
    completion = await client.text_document_completion_async(
        types.CompletionParams(text_document=types.TextDocumentIdentifier(uri=uri),
                               position=types.Position(line=port_line, character=after_dot)))
    items = completion if isinstance(completion, list) else completion.items
    assert sorted(item.label for item in items) == ["u", "y"]

    edit = await client.text_document_rename_async(
        types.RenameParams(text_document=types.TextDocumentIdentifier(uri=uri),
                           position=types.Position(line=line, character=lines[line].index("stage")),
                           new_name="étage"))
    edits = edit.changes[uri]
    assert len(edits) == 2
    assert all(e.new_text == "étage" for e in edits)


async def test_formatting_is_idempotent_over_the_wire(client: LanguageClient):
    options = types.FormattingOptions(tab_size=4, insert_spaces=True)
    uri = open_fixture(client, "library.blk")
    await client.wait_for_notification(types.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    edits = await client.text_document_formatting_async(
        types.DocumentFormattingParams(text_document=types.TextDocumentIdentifier(uri=uri),
                                       options=options))
    assert list(edits) == []

    messy = "block  M{\n  in u:m // kept\n  out y:m\n  y=-u\n}\n"
    messy_uri = (FIXTURES / "not_on_disk.blk").as_uri()
    client.text_document_did_open(types.DidOpenTextDocumentParams(
        text_document=types.TextDocumentItem(uri=messy_uri, language_id="blk", version=1, text=messy)))
    edits = await client.text_document_formatting_async(
        types.DocumentFormattingParams(text_document=types.TextDocumentIdentifier(uri=messy_uri),
                                       options=options))
    assert len(edits) == 1
    formatted = edits[0].new_text
    assert formatted == "block M {\n    in u: m // kept\n    out y: m\n    y = -u\n}\n"
    client.text_document_did_change(types.DidChangeTextDocumentParams(
        text_document=types.VersionedTextDocumentIdentifier(uri=messy_uri, version=2),
        content_changes=[types.TextDocumentContentChangeWholeDocument(text=formatted)]))
    again = await client.text_document_formatting_async(
        types.DocumentFormattingParams(text_document=types.TextDocumentIdentifier(uri=messy_uri),
                                       options=options))
    assert list(again) == []
