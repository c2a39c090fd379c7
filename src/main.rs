//! The `blk` binary: everything happens in `blk::cli`.

fn main() -> std::process::ExitCode {
    blk::cli::main()
}
