//! Integration tests: one binary, one module per boundary.
mod cli;
mod corpus;
mod docs;
mod fixtures;
mod lsp;
mod lsp_format;
mod robustness;
mod run;
