//! `hexa vehicle`: one vehicle's onboard services as one supervised process tree — what a
//! fleet vehicle's container (or its companion computer) runs.
//!
//! * The bridge to the fleet (when `--bridge-config` is given), the controller, the vehicle's
//!   own logger and the plant, each its own process over this host's iceoryx2, started in
//!   that order and each awaited until it prints `ready`: the plant last, so its clock starts
//!   when the others listen.
//! * A service that exits with an error is started again with the same arguments, as
//!   `hexa run`'s supervisor does ([`ServiceName::restart_policy`]); its stdout goes on to
//!   this process's, each line prefixed with its name, its stderr as it is.
//! * The plant is the vehicle: when it ends (the scenario's end) the others are stopped with
//!   SIGTERM, the logger last so it records everything, and this process exits with the
//!   plant's status (a service that did not stop cleanly is named on stderr). SIGTERM or
//!   SIGINT does the same at once (exit 0).
//! * A service that does not come back is left down and the flight goes on (the plant's
//!   watchdog holds a vehicle without a controller): starting the whole tree again would
//!   start a new flight.
//!
//! One process tree in one IPC namespace: nothing shares shared memory across containers.

use crate::run_cmd::Service;
use anyhow::Context;
use hexa_scenario::Scenario;
use hexa_service::{ServiceName, StopFlag};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// `hexa vehicle`.
#[derive(Debug, clap::Args)]
pub struct VehicleArgs {
    /// Scenario file (TOML), a fleet's: its `[[vehicles]]` name this vehicle.
    #[arg(long)]
    pub scenario: PathBuf,
    /// This vehicle's id in the scenario's fleet.
    #[arg(long)]
    pub vehicle: String,
    /// Service configuration (TOML) for the plant, the controller and the logger.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Bridge configuration (TOML): the vehicle's link to the fleet over Zenoh. Without it,
    /// no bridge (the vehicle flies on its own).
    #[arg(long, value_name = "FILE")]
    pub bridge_config: Option<PathBuf>,
    /// The vehicle's own log (MCAP).
    #[arg(long, value_name = "FILE")]
    pub log: PathBuf,
}

/// The order they stop in: the vehicle first, the logger last (it records everything).
const STOP_ORDER: [ServiceName; 4] = [
    ServiceName::PlantSim,
    ServiceName::Controller,
    ServiceName::Bridge,
    ServiceName::Logger,
];

/// How often the children are looked at.
const POLL: Duration = Duration::from_millis(100);

/// The services of the vehicle, in start order.
fn services(a: &VehicleArgs) -> Vec<Service> {
    let scenario = a.scenario.display().to_string();
    let own = |name: ServiceName, head: &[String]| {
        let mut args = vec![name.as_str().to_string()];
        args.extend(head.iter().cloned());
        args.extend([
            "--scenario".into(),
            scenario.clone(),
            "--vehicle".into(),
            a.vehicle.clone(),
        ]);
        if let Some(c) = &a.config {
            args.extend(["--config".into(), c.display().to_string()]);
        }
        Service::from_argv(name, Some(&a.vehicle), args).echoed()
    };
    let mut v = Vec::new();
    if let Some(bridge) = &a.bridge_config {
        let args = vec![
            ServiceName::Bridge.as_str().to_string(),
            "--node".into(),
            format!("{}-bridge", a.vehicle),
            "--scenario".into(),
            scenario.clone(),
            "--vehicle".into(),
            a.vehicle.clone(),
            "--config".into(),
            bridge.display().to_string(),
        ];
        v.push(Service::from_argv(ServiceName::Bridge, Some(&a.vehicle), args).echoed());
    }
    v.push(own(ServiceName::Controller, &[]));
    v.push(own(
        ServiceName::Logger,
        &["--out".into(), a.log.display().to_string()],
    ));
    v.push(own(ServiceName::PlantSim, &[]));
    v
}

/// Runs `hexa vehicle`.
pub fn run(a: &VehicleArgs) -> anyhow::Result<ExitCode> {
    hexa_bus::quiet_iceoryx_logs();
    // The services would each refuse an unknown id; say it once, before any starts.
    Scenario::load(&a.scenario)?
        .for_vehicle(&a.vehicle)
        .map_err(|e| anyhow::anyhow!("--vehicle {:?}: {e}", a.vehicle))?;
    let stop = StopFlag::install()?;
    let mut services = services(a);
    for s in services.iter_mut() {
        // Its `ready` line is echoed with the rest of its output.
        s.start()
            .with_context(|| format!("starting {} of {}", s.name, a.vehicle))?;
    }
    println!(
        "ready: vehicle {} ({})",
        a.vehicle,
        services
            .iter()
            .map(|s| s.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut plant_status = None;
    while !stop.is_set() && plant_status.is_none() {
        std::thread::sleep(POLL);
        for s in services.iter_mut() {
            let Some(p) = s.proc.as_mut() else { continue };
            let Some(status) = p.try_wait()? else {
                continue;
            };
            s.proc = None;
            if s.name == ServiceName::PlantSim {
                plant_status = Some(status);
            } else if !status.success() && s.may_restart() {
                s.restarts += 1;
                println!(
                    "hexa vehicle: {} exited ({status}); restarting ({} of {})",
                    s.name,
                    s.restarts,
                    max_restarts(s.name)
                );
                match s.start() {
                    Ok(_) => {}
                    // The vehicle flies on without it (the plant's watchdog holds it without
                    // a controller); the container is not restarted, which would start a new
                    // flight.
                    Err(e) => {
                        println!("hexa vehicle: {} did not come back: {e:#}", s.name);
                        s.failed = true;
                    }
                }
            } else {
                println!("hexa vehicle: {} exited ({status}); not restarted", s.name);
                s.failed = !status.success();
            }
        }
    }
    // The plant first (when a signal stopped us), the logger last.
    let mut failed = Vec::new();
    for name in STOP_ORDER {
        let Some(s) = services.iter_mut().find(|s| s.name == name) else {
            continue;
        };
        if let Some(p) = s.proc.take() {
            let status = p.terminate()?;
            if !status.success() {
                failed.push(format!("{} ({status})", s.name));
            }
        }
        if s.failed {
            failed.push(format!("{} (ended early)", s.name));
        }
    }
    if !failed.is_empty() {
        eprintln!(
            "hexa vehicle: {}: did not stop cleanly: {}",
            a.vehicle,
            failed.join(", ")
        );
    }
    // The exit status is the flight's: a supervisor restarted after a flight that ended
    // would fly a new one.
    Ok(match plant_status {
        Some(st) if !st.success() => {
            eprintln!("hexa vehicle: {}: the plant exited ({st})", a.vehicle);
            ExitCode::FAILURE
        }
        _ => ExitCode::SUCCESS,
    })
}

fn max_restarts(name: ServiceName) -> u32 {
    match name.restart_policy() {
        hexa_service::RestartPolicy::Never => 0,
        hexa_service::RestartPolicy::OnFailure { max_restarts } => max_restarts,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// Each child's command line parses as its own service's.
    #[test]
    fn every_onboard_service_gets_a_command_line_it_accepts() {
        let a = VehicleArgs {
            scenario: "deploy/scenarios/swap-4.toml".into(),
            vehicle: "uav1".into(),
            config: Some("deploy/services/default.toml".into()),
            bridge_config: Some("deploy/bridge/fleet-vehicle.toml".into()),
            log: "/log/uav1.mcap".into(),
        };
        let names: Vec<ServiceName> = services(&a).iter().map(|s| s.name).collect();
        assert_eq!(
            names,
            [
                ServiceName::Bridge,
                ServiceName::Controller,
                ServiceName::Logger,
                ServiceName::PlantSim
            ]
        );
        for s in services(&a) {
            let argv = std::iter::once("hexa".to_string()).chain(s.args().iter().cloned());
            let cli =
                crate::cli::Cli::try_parse_from(argv).unwrap_or_else(|e| panic!("{}: {e}", s.name));
            let parsed = format!("{:?}", cli.command);
            assert!(parsed.contains("uav1"), "{}: {parsed}", s.name);
        }
    }
}
