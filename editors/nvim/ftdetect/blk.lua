-- Files ending in .blk are blk models.
vim.filetype.add({ extension = { blk = "blk" } })
