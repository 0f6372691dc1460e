//! `plant-sim`: see `plant-sim --help`.

fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = hexa_plant_sim::Args::parse();
    hexa_service::exit_with(
        hexa_service::ServiceName::PlantSim.as_str(),
        hexa_plant_sim::run(&args),
    )
}
