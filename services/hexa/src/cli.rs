//! Argument parsing and dispatch.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// hexa — NMPC for a hexacopter with collision avoidance (Recalde et al. 2022, as software).
#[derive(Debug, Parser)]
#[command(name = "hexa", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fly a scenario in one process on a lockstep clock (deterministic for its seed) and
    /// print a summary.
    Sim(crate::sim_cmd::SimArgs),
    /// Fly a scenario with the four services as separate processes over iceoryx2, then print
    /// the same summary as `hexa sim` (the main command).
    Run(crate::run_cmd::RunArgs),
    /// Write the figures, metrics.json and report.md of a run from its MCAP log.
    Report(crate::report_cmd::ReportArgs),
    /// Overlay the figures of several runs and put their metrics side by side.
    Compare(crate::report_cmd::CompareArgs),
    /// Write a log as CSV, one file per topic, with documented columns.
    Export(crate::report_cmd::ExportArgs),
    /// Look into a log (complete or truncated, what it holds) and repair a damaged one.
    #[command(subcommand)]
    Log(crate::log_cmd::LogCommand),
    /// Solve one optimal-control problem (JSON) to convergence and print plan, cost and status.
    Solve(crate::solve_cmd::SolveArgs),
    /// Write scenario files (random ones for benchmarks and tests).
    #[command(subcommand)]
    Scenario(crate::scenario_cmd::ScenarioCommand),
    /// Fly the controller on many random scenarios (lockstep, across cores) and print the
    /// distribution: runs with violations, clearance, rmse, tick times.
    BenchControl(crate::bench_control::BenchControlArgs),
    /// Solve many random OCP instances with hexa and with IPOPT (several starts) on the same
    /// rows, and check that no `converged` plan is above IPOPT's best or inside a sphere.
    BenchSolve(crate::bench_solve::BenchSolveArgs),
    /// Look at and exercise the transport (echo, burst, router, nodes).
    #[command(subcommand)]
    Bus(crate::bus_cmd::BusCommand),
    /// The plant simulator service (also the `plant-sim` binary).
    PlantSim(hexa_plant_sim::Args),
    /// The obstacle service (also the `obstacle-gen` binary).
    ObstacleGen(hexa_obstacle_gen::Args),
    /// The NMPC service (also the `controller` binary).
    Controller(hexa_controller::Args),
    /// The MCAP recorder service (also the `logger` binary).
    Logger(hexa_logger::Args),
    /// Serve the flight live to Foxglove over its WebSocket protocol (also the `viewer`
    /// binary).
    Viewer(hexa_viewer::Args),
    /// Forward topics between this host's iceoryx2 domain and Zenoh (the hexa-bridge service).
    Bridge(hexa_bridge::Args),
    /// One fleet vehicle's onboard services (bridge, controller, logger, plant) as one
    /// supervised process tree: what a vehicle's container runs.
    Vehicle(crate::vehicle_cmd::VehicleArgs),
    /// Link hexa to a PX4 or ArduPilot autopilot over MAVLink 2 (also the `vehicle-link`
    /// binary).
    VehicleLink(hexa_vehicle_link::Args),
    /// Measure one-way latency between processes over iceoryx2, Zenoh and the bridge.
    BenchTransport(crate::bench_transport::BenchArgs),
    /// Fly fleets of growing size (`hexa run`, lockstep or real time) and print how solve
    /// time, CPU per vehicle, bus traffic and latency grow with the number of vehicles.
    BenchFleet(crate::bench_fleet::BenchFleetArgs),
    /// The control-loop latency through the MAVLink vehicle link beside the iceoryx2-only
    /// loop, same scenario, same machine.
    BenchLink(crate::bench_link::BenchLinkArgs),
    /// The control-loop latency with the live viewer and its clients (one of them stalled)
    /// beside the loop without it, same scenario, same machine.
    BenchLive(crate::bench_live::BenchLiveArgs),
    /// Identify the velocity dynamics (DMDc, Euler–Lagrange) from a log or CSV, validate on
    /// held-out data, and write model files.
    Sysid(crate::sysid_cmd::SysidArgs),
    /// Write deployment files (a fleet's compose file and its router's ACL), or bring a
    /// compose deployment up under a supervisor that restarts what `docker kill` stopped.
    #[command(subcommand)]
    Deploy(crate::deploy_cmd::DeployCommand),
}

impl Command {
    /// Commands that compute and print and hold no sockets or child processes (not the
    /// benches: a peer controller that dies must end them with a message, not a signal).
    fn only_writes_output(&self) -> bool {
        matches!(
            self,
            Command::Sim(_)
                | Command::Solve(_)
                | Command::Scenario(_)
                | Command::Report(_)
                | Command::Compare(_)
                | Command::Export(_)
                | Command::Log(_)
                | Command::Sysid(_)
                | Command::Deploy(crate::deploy_cmd::DeployCommand::Fleet(_))
        )
    }
}

/// `hexa sim … | head` ends quietly when `head` has read enough, as Unix tools do (SIGPIPE
/// back to its default action), instead of panicking on the failed write. Only for the
/// commands above: a service keeps Rust's default (SIGPIPE ignored, a write error instead), so
/// a closed socket never kills it.
fn end_quietly_when_the_reader_goes() {
    // SAFETY: sets the disposition of one signal to its default before any thread starts;
    // no handler runs Rust code.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Parses the process arguments and runs the subcommand; errors go to stderr with exit 1.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    if cli.command.only_writes_output() {
        end_quietly_when_the_reader_goes();
    }
    let result = match cli.command {
        Command::Sim(args) => crate::sim_cmd::run(&args),
        Command::Run(args) => crate::run_cmd::run(&args),
        Command::Solve(args) => crate::solve_cmd::run(&args),
        Command::Scenario(cmd) => crate::scenario_cmd::run(&cmd),
        Command::BenchControl(args) => crate::bench_control::run(&args),
        Command::BenchSolve(args) => crate::bench_solve::run(&args),
        Command::Report(args) => crate::report_cmd::report(&args),
        Command::Compare(args) => crate::report_cmd::compare(&args),
        Command::Export(args) => crate::report_cmd::export(&args),
        Command::Log(cmd) => crate::log_cmd::run(&cmd),
        Command::Bus(cmd) => crate::bus_cmd::run(&cmd),
        Command::Bridge(args) => hexa_bridge::run(&args),
        Command::Vehicle(args) => crate::vehicle_cmd::run(&args),
        Command::PlantSim(args) => hexa_plant_sim::run(&args).map(|()| ExitCode::SUCCESS),
        Command::ObstacleGen(args) => hexa_obstacle_gen::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Controller(args) => hexa_controller::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Logger(args) => hexa_logger::run(&args).map(|()| ExitCode::SUCCESS),
        Command::Viewer(args) => hexa_viewer::run(&args).map(|()| ExitCode::SUCCESS),
        Command::VehicleLink(args) => hexa_vehicle_link::run(&args).map(|()| ExitCode::SUCCESS),
        Command::BenchTransport(args) => crate::bench_transport::run(&args),
        Command::BenchFleet(args) => crate::bench_fleet::run(&args),
        Command::BenchLink(args) => crate::bench_link::run(&args),
        Command::BenchLive(args) => crate::bench_live::run(&args),
        Command::Sysid(args) => crate::sysid_cmd::run(&args),
        Command::Deploy(cmd) => crate::deploy_cmd::run(&cmd),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("hexa: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
