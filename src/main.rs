//! The `wgdem` command line; all logic lives in the library (`src/cli/`).
fn main() -> std::process::ExitCode {
    wgdem::cli::main()
}
