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
mod stdlib_ag;
mod stdlib_atm;
mod stdlib_docs;
mod stdlib_grv;
mod stdlib_harness;
mod support;
mod table;
