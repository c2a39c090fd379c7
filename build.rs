//! Compiles `grammar/blk.lalrpop` into the parser module that `src/syntax/parser.rs` includes.
fn main() {
    println!("cargo:rerun-if-changed=grammar");
    lalrpop::Configuration::new()
        .set_in_dir("grammar")
        .process()
        .expect("the grammar must compile");
}
