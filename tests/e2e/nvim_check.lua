-- Drive a real Neovim with the plugin in editors/nvim against `blk lsp`, and write what
-- the editor got as JSON: the filetype, the diagnostics (zero-based lines, byte columns,
-- as Neovim converts them from the protocol's UTF-16), one hover text and one definition.
--
-- nvim --headless --clean -l nvim_check.lua REPO BLK FILE OUT HOVER_LINE HOVER_CHAR DEF_LINE DEF_CHAR
-- (positions are the protocol's: zero-based line, UTF-16 character)
local repo, blk, file, out = arg[1], arg[2], arg[3], arg[4]
local hover_at = { line = tonumber(arg[5]), character = tonumber(arg[6]) }
local def_at = { line = tonumber(arg[7]), character = tonumber(arg[8]) }

vim.g.blk_lsp_cmd = { blk, "lsp" }
vim.opt.runtimepath:prepend(repo .. "/editors/nvim")
vim.cmd("runtime! ftdetect/blk.lua")
vim.cmd("runtime! plugin/blk.lua")
vim.cmd("filetype plugin on")
vim.cmd("syntax on")
vim.cmd("edit " .. vim.fn.fnameescape(file))
local buf = vim.api.nvim_get_current_buf()

local report = { filetype = vim.bo[buf].filetype, syntax = vim.bo[buf].syntax }
report.attached = vim.wait(20000, function()
  return #vim.lsp.get_clients({ bufnr = buf }) > 0
end, 50)
report.got_diagnostics = vim.wait(20000, function()
  return #vim.diagnostic.get(buf) > 0
end, 50)

report.diagnostics = {}
for _, d in ipairs(vim.diagnostic.get(buf)) do
  table.insert(report.diagnostics, {
    line = d.lnum,
    column = d.col,
    end_line = d.end_lnum,
    end_column = d.end_col,
    code = d.code,
    severity = d.severity,
    message = d.message,
  })
end
table.sort(report.diagnostics, function(a, b)
  if a.line ~= b.line then
    return a.line < b.line
  end
  return a.column < b.column
end)

local uri = vim.uri_from_bufnr(buf)
local function request(method, position)
  local replies = vim.lsp.buf_request_sync(buf, method, { textDocument = { uri = uri }, position = position }, 10000)
  for _, reply in pairs(replies or {}) do
    if reply.result then
      return reply.result
    end
  end
  return nil
end

local hover = request("textDocument/hover", hover_at)
report.hover = hover and hover.contents and hover.contents.value or vim.NIL
local definition = request("textDocument/definition", def_at)
if definition and definition[1] then
  definition = definition[1]
end
if definition and definition.uri then
  report.definition = {
    file = vim.uri_to_fname(definition.uri),
    line = definition.range.start.line,
    character = definition.range.start.character,
  }
else
  report.definition = vim.NIL
end

vim.fn.writefile({ vim.json.encode(report) }, out)
for _, client in ipairs(vim.lsp.get_clients()) do
  client:stop()
end
vim.cmd("qa!")
