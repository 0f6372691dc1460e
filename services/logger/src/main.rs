//! `logger`: see `logger --help`.

fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = hexa_logger::Args::parse();
    hexa_service::exit_with("logger", hexa_logger::run(&args))
}
