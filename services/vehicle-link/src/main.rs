//! `vehicle-link`: see `vehicle-link --help`.

fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = hexa_vehicle_link::Args::parse();
    hexa_service::exit_with(
        hexa_service::ServiceName::VehicleLink.as_str(),
        hexa_vehicle_link::run(&args),
    )
}
