//! Integration tests: one binary, one module per boundary.
mod cli;
mod corpus;
mod docs;
mod filters;
mod fixtures;
mod held;
mod mc;
mod robustness;
mod run;
mod table;
