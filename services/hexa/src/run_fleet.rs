//! `hexa run` on a fleet scenario (`[[vehicles]]`): one obstacle-gen and one logger for the
//! fleet, a controller and a plant per vehicle (`--vehicle <id>`), all child processes on one
//! iceoryx2 domain; the controllers exchange plans on `hexa/<vehicle>/plan`. Supervised as
//! one vehicle's stack is (a failed controller restarted per its policy), stopped when every
//! plant is done; then the log is read back per vehicle into the figures `hexa sim` prints
//! for a fleet, with the least distance between two centres over every substep, and the
//! fleet's report (`hexa report` of the log) is written beside it.

use crate::launch::{ServiceName, StackSpec};
use crate::run_cmd::{RunArgs, Service};
use crate::run_progress::Progress;
use anyhow::{Context, bail};
use hexa_bus::{VehicleId, topics};
use hexa_report::Pairing;
use hexa_scenario::Scenario;
use hexa_service::{Clock, StopFlag};
use std::io::Write;
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Flies the fleet scenario; `spec` is the stack `hexa run` built for it.
pub fn run(
    a: &RunArgs,
    scenario: &Scenario,
    spec: &StackSpec,
    out: &Path,
    stop: &StopFlag,
) -> anyhow::Result<ExitCode> {
    if a.vehicle_link.is_some() || a.live.is_some() {
        bail!(
            "{}: a fleet flies over the bus: --vehicle-link and --live are for one vehicle",
            a.scenario.display()
        );
    }
    let ids: Vec<String> = scenario
        .spec
        .vehicles
        .iter()
        .map(|v| v.id.clone())
        .collect();
    let mut services = vec![
        Service::new(spec, ServiceName::Logger),
        Service::new(spec, ServiceName::ObstacleGen),
    ];
    services.extend(
        ids.iter()
            .map(|v| Service::for_vehicle(spec, ServiceName::Controller, v)),
    );
    services.extend(
        ids.iter()
            .map(|v| Service::for_vehicle(spec, ServiceName::PlantSim, v)),
    );
    eprintln!(
        "hexa run: {} ({} vehicles, {:?} clock, speed {}), log {}",
        scenario.spec.name,
        ids.len(),
        a.clock,
        a.speed,
        spec.log.display()
    );
    for s in services.iter_mut() {
        s.start()
            .with_context(|| format!("starting {}", s.label()))?;
    }
    // Progress from the first vehicle's telemetry.
    let bus = crate::run_cmd::launcher_bus(spec.iceoryx())?;
    let first = VehicleId::new(&ids[0])?;
    let mut tel = bus.subscriber_of(&first, topics::TELEMETRY)?;
    let mut progress = Progress::default();
    let duration = scenario.spec.run.duration_s;
    let mut last_print = Instant::now();
    let mut interrupted = false;
    loop {
        if stop.is_set() {
            interrupted = true;
            break;
        }
        if let Some(t) = tel.recv_timeout(Duration::from_millis(50))? {
            progress.tick(t);
        }
        if let Some(t) = tel.drain()? {
            progress.tick(t);
        }
        if !a.quiet
            && last_print.elapsed() >= Duration::from_millis(500)
            && let Some(line) = progress.line(duration, Instant::now())
        {
            eprint!("\r{line} ({}: first of {})", first, ids.len());
            let _ = std::io::stderr().flush();
            last_print = Instant::now();
        }
        let mut plants_running = 0;
        for s in services.iter_mut() {
            let Some(p) = s.proc.as_mut() else { continue };
            match p.try_wait()? {
                None => plants_running += usize::from(s.name == ServiceName::PlantSim),
                Some(status) => {
                    s.proc = None;
                    if s.name != ServiceName::PlantSim && !status.success() && s.may_restart() {
                        eprintln!("\nhexa run: {} exited ({status}); restarting", s.label());
                        s.restarts += 1;
                        s.start()?;
                    } else {
                        if !status.success() {
                            eprintln!("\nhexa run: {} exited ({status})", s.label());
                        }
                        s.failed = !status.success();
                    }
                }
            }
        }
        if plants_running == 0 {
            break;
        }
    }
    if !a.quiet {
        eprintln!();
    }
    // Stop the plants, then the controllers, obstacle-gen, and the logger last.
    let stop_order = [
        ServiceName::PlantSim,
        ServiceName::Controller,
        ServiceName::ObstacleGen,
        ServiceName::Logger,
    ];
    for name in stop_order {
        for s in services.iter_mut().filter(|s| s.name == name) {
            if let Some(p) = s.proc.take() {
                let status = p.terminate()?;
                s.failed |= !status.success();
            }
        }
    }
    drop(tel);
    drop(bus);
    let logs = hexa_log::read_run_logs_by_vehicle(&spec.log)?;
    let pairing = match a.clock {
        Clock::Lockstep => Pairing::SimulatedTime,
        Clock::Realtime => Pairing::WallClock { speed: a.speed },
    };
    let result = hexa_report::fleet_from_logs(scenario, &logs, pairing);
    crate::fleet_summary::print(scenario, &result);
    println!("log: {}", spec.log.display());
    if !a.no_report
        && let Some(fleet) =
            hexa_report::FleetRun::load(&spec.log, &hexa_report::RunSource::Embedded)?
    {
        hexa_report::write_fleet_report(&fleet, out)?;
        println!(
            "report: {} (and a report per vehicle in {}/<vehicle>/)",
            out.join("fleet.md").display(),
            out.display()
        );
    }
    if let Some(path) = &a.json {
        crate::fleet_summary::write_json(scenario, &result, path)?;
    }
    let failed: Vec<String> = services
        .iter()
        .filter(|s| s.failed)
        .map(Service::label)
        .collect();
    if interrupted {
        eprintln!("hexa run: interrupted");
        return Ok(ExitCode::FAILURE);
    }
    if !failed.is_empty() {
        eprintln!("hexa run: failed services: {}", failed.join(", "));
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
