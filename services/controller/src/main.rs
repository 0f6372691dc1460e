//! `controller`: see `controller --help`.

fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = hexa_controller::Args::parse();
    hexa_service::exit_with(
        hexa_service::ServiceName::Controller.as_str(),
        hexa_controller::run(&args),
    )
}
