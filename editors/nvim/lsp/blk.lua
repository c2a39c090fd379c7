-- The blk language server, for vim.lsp.config / vim.lsp.enable (Neovim 0.11+).
-- Override the command with `vim.g.blk_lsp_cmd = { "/path/to/blk", "lsp" }`.
return {
  cmd = vim.g.blk_lsp_cmd or { "blk", "lsp" },
  filetypes = { "blk" },
  root_markers = { ".git" },
}
