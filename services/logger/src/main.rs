//! `logger`: see `logger --help`.

fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = hexa_logger::Args::parse();
    hexa_service::exit_with(
        hexa_service::ServiceName::Logger.as_str(),
        hexa_logger::run(&args),
    )
}
