//! `controller`: see `controller --help`.

fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = hexa_controller::Args::parse();
    hexa_service::exit_with("controller", hexa_controller::run(&args))
}
