//! `viewer`: see `viewer --help`.

fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = hexa_viewer::Args::parse();
    hexa_service::exit_with(
        hexa_service::ServiceName::Viewer.as_str(),
        hexa_viewer::run(&args),
    )
}
