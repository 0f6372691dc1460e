//! `hexa-bridge`: see `hexa-bridge --help`.

fn main() -> std::process::ExitCode {
    hexa_bridge::main()
}
