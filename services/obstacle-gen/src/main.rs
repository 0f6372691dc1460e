//! `obstacle-gen`: see `obstacle-gen --help`.

fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = hexa_obstacle_gen::Args::parse();
    hexa_service::exit_with(
        hexa_service::ServiceName::ObstacleGen.as_str(),
        hexa_obstacle_gen::run(&args),
    )
}
