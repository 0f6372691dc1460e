//! `plant-sim`: see `plant-sim --help`.

fn main() -> std::process::ExitCode {
    use clap::Parser;
    let args = hexa_plant_sim::Args::parse();
    hexa_service::exit_with("plant-sim", hexa_plant_sim::run(&args))
}
