//! Integration tests: one binary, one module per boundary.
mod robustness;
