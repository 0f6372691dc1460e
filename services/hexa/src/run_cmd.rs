//! `hexa run`: the four services as child processes over iceoryx2 — started, watched,
//! restarted per policy, stopped cleanly — then the log read back into the same summary and
//! metrics as `hexa sim`.

use crate::launch::{RestartPolicy, ServiceName, StackSpec};
use crate::procs::Proc;
use crate::run_progress::Progress;
use anyhow::{Context, bail};
use hexa_bus::{Bus, BusConfig, IceoryxSettings, TransportKind, topics};
use hexa_scenario::Scenario;
use hexa_service::{Clock, StopFlag};
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// `hexa run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Clock: realtime (wall clock × --speed) or lockstep (deterministic, as fast as it goes).
    #[arg(long, value_enum, default_value_t = Clock::Realtime)]
    pub clock: Clock,
    /// Real-time speed-up factor.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Output folder for the log (default: a new folder under runs/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write the metrics as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// No progress line.
    #[arg(long, short)]
    pub quiet: bool,
    /// Write the log only, no report (figures, metrics.json, report.md) next to it.
    #[arg(long)]
    pub no_report: bool,
    /// Extra random obstacles (stress), passed to obstacle-gen.
    #[arg(long, default_value_t = 0)]
    pub random_obstacles: usize,
    /// Fly the vehicle through this link instead of the bus: `mavlink` starts the plant as a
    /// simulated PX4 and a vehicle-link that arms it and enters offboard, over UDP on
    /// loopback (real time only).
    #[arg(long, value_enum)]
    pub vehicle_link: Option<VehicleLinkKind>,
    /// Serve the flight live to Foxglove (the viewer service, Foxglove WebSocket protocol) at
    /// HOST:PORT; without a value on 127.0.0.1:8765 (this host only). Open Foxglove, "Open
    /// connection", `ws://HOST:PORT`, and load `deploy/foxglove/hexa-layout.json`.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = hexa_viewer::DEFAULT_LISTEN)]
    pub live: Option<String>,
    /// Real time: hold the kernel's CPU wake-up latency request (/dev/cpu_dma_latency) at this
    /// many µs for the run (0: idle CPUs poll; on a VM they then never halt to the hypervisor,
    /// whose wake-ups dominate the latency tail). Needs root; idle cores spin while it holds.
    #[arg(long, value_name = "US")]
    pub cpu_wakeup_latency_us: Option<u32>,
}

/// How `hexa run` reaches the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VehicleLinkKind {
    /// MAVLink 2 through the vehicle-link service.
    Mavlink,
}

/// A supervised service.
pub(crate) struct Service {
    pub(crate) name: ServiceName,
    /// The vehicle it serves, in a fleet.
    pub(crate) vehicle: Option<String>,
    args: Vec<String>,
    pub(crate) proc: Option<Proc>,
    pub(crate) restarts: u32,
    pub(crate) failed: bool,
    /// Its stdout also goes to this process's, each line prefixed with its name.
    echo: bool,
}

impl Service {
    pub(crate) fn new(spec: &StackSpec, name: ServiceName) -> Self {
        Self::from_argv(name, None, spec.argv(name))
    }

    /// `name` run as `hexa ARGS…` (`args` begins with the subcommand), serving `vehicle`.
    pub(crate) fn from_argv(name: ServiceName, vehicle: Option<&str>, args: Vec<String>) -> Self {
        Self {
            name,
            vehicle: vehicle.map(str::to_owned),
            args,
            proc: None,
            restarts: 0,
            failed: false,
            echo: false,
        }
    }

    /// Its stdout, after `ready`, printed on this process's as `NAME: line`.
    pub(crate) fn echoed(mut self) -> Self {
        self.echo = true;
        self
    }

    /// `name` serving vehicle `vehicle` of a fleet.
    pub(crate) fn for_vehicle(spec: &StackSpec, name: ServiceName, vehicle: &str) -> Self {
        let mut s = Self::new(spec, name);
        s.args.extend(["--vehicle".into(), vehicle.to_owned()]);
        s.vehicle = Some(vehicle.to_owned());
        s
    }

    /// Its command line after the executable.
    #[cfg(test)]
    pub(crate) fn args(&self) -> &[String] {
        &self.args
    }

    /// Its name, with its vehicle in a fleet.
    pub(crate) fn label(&self) -> String {
        match &self.vehicle {
            Some(v) => format!("{} of {v}", self.name),
            None => self.name.to_string(),
        }
    }

    /// Starts it and returns its `ready` line.
    pub(crate) fn start(&mut self) -> anyhow::Result<String> {
        // Each service is its own process: this executable's subcommand of the same name (the
        // stand-alone binaries run the same code).
        let mut p = if self.echo {
            Proc::spawn_echoed(self.name.as_str(), &self.args)?
        } else {
            Proc::spawn(self.name.as_str(), &self.args)?
        };
        let ready = p.wait_line("ready", Duration::from_secs(30))?;
        self.proc = Some(p);
        Ok(ready)
    }

    /// True when a failed exit may be answered with a restart.
    pub(crate) fn may_restart(&self) -> bool {
        match self.name.restart_policy() {
            RestartPolicy::Never => false,
            RestartPolicy::OnFailure { max_restarts } => self.restarts < max_restarts,
        }
    }
}

/// The launcher's own node on the stack's iceoryx2 domain (it watches the progress).
pub(crate) fn launcher_bus(iceoryx2: IceoryxSettings) -> anyhow::Result<Bus> {
    Ok(Bus::open(
        &BusConfig {
            transport: TransportKind::Iceoryx2,
            iceoryx2,
            ..BusConfig::default()
        },
        "launcher",
    )?)
}

/// Runs `hexa run`.
pub fn run(a: &RunArgs) -> anyhow::Result<ExitCode> {
    hexa_bus::quiet_iceoryx_logs();
    let scenario = Scenario::load(&a.scenario)?;
    if !(a.speed.is_finite() && a.speed > 0.0) {
        bail!("--speed must be a positive number");
    }
    let stop = StopFlag::install()?;
    let _latency = match a.cpu_wakeup_latency_us {
        Some(us) => {
            let held = crate::cpu_latency::CpuLatencyRequest::hold(us)?;
            eprintln!(
                "hexa run: holding a CPU wake-up latency request of {} us ({}) for the run",
                held.latency_us,
                crate::cpu_latency::PATH
            );
            Some(held)
        }
        None => None,
    };
    let out = match &a.out {
        Some(d) => d.clone(),
        None => PathBuf::from("runs").join(format!(
            "{}-{}",
            scenario.spec.name,
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)?
                .as_secs()
        )),
    };
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let log = out.join("log.mcap");
    let spec = StackSpec {
        scenario: a.scenario.clone(),
        clock: a.clock,
        speed: a.speed,
        domain: format!("run{}", std::process::id()),
        log: log.clone(),
        record_scenario: true,
        extra: BTreeMap::from([(
            ServiceName::ObstacleGen,
            vec!["--random".into(), a.random_obstacles.to_string()],
        )]),
        live: a.live.clone(),
    };
    if scenario.is_fleet() {
        return crate::run_fleet::run(a, &scenario, &spec, &out, &stop);
    }
    if let Some(listen) = &a.live {
        // A bad address fails here, before any service starts.
        hexa_viewer::parse_listen(listen)?;
    }
    let mavlink = a.vehicle_link == Some(VehicleLinkKind::Mavlink);
    if mavlink && a.clock != Clock::Realtime {
        bail!("--vehicle-link mavlink flies in real time: drop --clock lockstep");
    }
    let (start_order, stop_order): (&[ServiceName], &[ServiceName]) = if mavlink {
        (
            &ServiceName::START_ORDER_MAVLINK,
            &ServiceName::STOP_ORDER_MAVLINK,
        )
    } else {
        (&ServiceName::START_ORDER, &ServiceName::STOP_ORDER)
    };
    // The viewer starts after the logger and stops before it (the flight is over by then).
    let with_viewer = |order: &[ServiceName], after: ServiceName| -> Vec<ServiceName> {
        let mut v = order.to_vec();
        if a.live.is_some()
            && let Some(k) = v.iter().position(|&s| s == after)
        {
            v.insert(k + 1, ServiceName::Viewer);
        }
        v
    };
    let start_order = with_viewer(start_order, ServiceName::Logger);
    let stop_order = with_viewer(stop_order, ServiceName::ObstacleGen);
    let mut services: Vec<Service> = start_order
        .iter()
        .map(|&name| Service::new(&spec, name))
        .collect();
    eprintln!(
        "hexa run: {} ({:?} clock, speed {}), log {}",
        scenario.spec.name,
        a.clock,
        a.speed,
        log.display()
    );
    let mut link_addr = None;
    for s in services.iter_mut() {
        if s.name == ServiceName::PlantSim
            && let Some(addr) = &link_addr
        {
            s.args
                .extend(["--mavlink".into(), format!("udpout:{addr}")]);
        }
        let ready = s.start().with_context(|| format!("starting {}", s.name))?;
        if s.name == ServiceName::Viewer {
            eprintln!("hexa run: {ready}");
        }
        if s.name == ServiceName::VehicleLink {
            let addr = crate::launch::local_address(&ready)
                .with_context(|| format!("reading the vehicle-link's address from {ready:?}"))?;
            // A restarted link binds the same port, where the vehicle sends.
            for arg in s.args.iter_mut().filter(|a| a.starts_with("udpin:")) {
                *arg = format!("udpin:{addr}");
            }
            link_addr = Some(addr);
        }
    }
    // Watch the telemetry for progress.
    let bus = launcher_bus(spec.iceoryx())?;
    let mut tel = bus.subscriber(topics::TELEMETRY)?;
    let mut health = bus.subscriber(topics::HEALTH)?;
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
        // Every service beats on this topic: look at each beat for the plant's.
        while let Some(h) = health.try_recv()? {
            progress.health(h, Instant::now());
        }
        if !a.quiet && last_print.elapsed() >= Duration::from_millis(500) {
            if let Some(line) = progress.line(duration, Instant::now()) {
                // On a terminal, also clear whatever a wider line left.
                let clear = if std::io::stderr().is_terminal() {
                    "\x1b[K"
                } else {
                    ""
                };
                eprint!("\r{line}{clear}");
                let _ = std::io::stderr().flush();
            }
            last_print = Instant::now();
        }
        // Supervise.
        let mut plant_done = false;
        for s in services.iter_mut() {
            let Some(p) = s.proc.as_mut() else { continue };
            if let Some(status) = p.try_wait()? {
                s.proc = None;
                if s.name == ServiceName::PlantSim {
                    plant_done = true;
                    s.failed = !status.success();
                } else if !status.success() && s.may_restart() {
                    eprintln!("\nhexa run: {} exited ({status}); restarting", s.name);
                    s.restarts += 1;
                    match s.start() {
                        Ok(ready) if s.name == ServiceName::Viewer => {
                            eprintln!("hexa run: {ready}");
                        }
                        Ok(_) => {}
                        // Only an observer: the flight goes on without it.
                        Err(e) if s.name == ServiceName::Viewer => {
                            eprintln!("hexa run: the viewer did not come back: {e:#}");
                            s.failed = true;
                        }
                        Err(e) => return Err(e),
                    }
                } else {
                    eprintln!("\nhexa run: {} exited ({status})", s.name);
                    s.failed = !status.success();
                }
            }
        }
        if plant_done {
            break;
        }
    }
    if !a.quiet {
        eprintln!();
    }
    // Stop the others, the logger last so it records everything.
    for &name in &stop_order {
        if let Some(s) = services.iter_mut().find(|s| s.name == name)
            && let Some(p) = s.proc.take()
        {
            let status = p.terminate()?;
            s.failed |= !status.success();
        }
    }
    drop(tel);
    drop(health);
    drop(bus);
    let failed: Vec<&str> = services
        .iter()
        .filter(|s| s.failed)
        .map(|s| s.name.as_str())
        .collect();
    // A restarted logger continues in log-1.mcap, …: the metrics take every file.
    let recorded = hexa_log::read_run_logs(&log)?;
    let metrics = hexa_report::metrics_from_log(&scenario.spec, &recorded);
    println!("{}", metrics.summary());
    println!("log: {}", log.display());
    if !a.no_report {
        crate::report_cmd::report_into(&log, &out, &Some(a.scenario.clone()))?;
    }
    if let Some(path) = &a.json {
        std::fs::write(path, serde_json::to_string_pretty(&metrics)? + "\n")
            .with_context(|| format!("writing {}", path.display()))?;
    }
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
