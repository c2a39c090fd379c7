-- Start the blk language server for blk buffers. Set `vim.g.blk_lsp_disable = true`
-- before this runs to configure it yourself.
if vim.g.blk_lsp_disable then
  return
end
if vim.lsp.config and vim.lsp.enable then
  -- Neovim 0.11+: lsp/blk.lua on the runtime path provides the configuration.
  vim.lsp.config("blk", { cmd = vim.g.blk_lsp_cmd or { "blk", "lsp" } })
  vim.lsp.enable("blk")
else
  vim.api.nvim_create_autocmd("FileType", {
    pattern = "blk",
    callback = function(args)
      vim.lsp.start({
        name = "blk",
        cmd = vim.g.blk_lsp_cmd or { "blk", "lsp" },
        root_dir = vim.fs.root(args.buf, { ".git" }) or vim.fn.getcwd(),
      })
    end,
  })
end
