//! `hexa`: one command for the hexa stack. See `hexa --help`.

fn main() -> std::process::ExitCode {
    hexa::cli::main()
}
