//! A fleet as processes on one host (iceoryx2): a controller and a plant per vehicle, one
//! obstacle-gen and one logger, the controllers exchanging plans on `hexa/<vehicle>/plan`.
//!
//! * `a_fleet_flown_as_processes_in_lockstep_flies_as_hexa_sim` — `hexa run --clock lockstep`
//!   on a swap of 4 with the paper's noise flies the flight `hexa sim` flies in one process,
//!   bit for bit: the same least separation, every vehicle's tracking and end point, with its
//!   logger stopped for a second as the flight starts, and yet every plan, command and true
//!   state logged (the run's lossless domain waits for it);
//!   0 separation violations, every vehicle at its goal; `hexa export` and `hexa report` of
//!   its log (a folder per vehicle; the fleet's figures with the same least separation).
//! * `a_fleet_over_zenoh_hovers_while_its_router_is_down_and_resumes_after` — real time, every
//!   service a Zenoh client of one router; the router is SIGKILLed mid-swap and restarted on
//!   its port 1.5 s later: every plant hovers (its watchdog) and takes commands again, then
//!   the swap goes on with 0 separation violations and every vehicle arrives.
//! * `a_killed_controller_hovers_its_vehicle_and_the_others_pass_it` — real time: one
//!   vehicle's controller is SIGKILLed mid-swap, and plans full of NaN are published in its
//!   name; its plant hovers by its watchdog, the others count the bad plans, see its plan go
//!   stale, pass it with 0 separation violations and arrive.

use hexa::launch::{ServiceName, StackSpec};
use hexa_bus::{Bus, BusConfig, IceoryxSettings, TransportKind, VehicleId, topics};
use hexa_msgs::{HealthState, Plan, ServiceKind};
use hexa_tests::stack::{root, tmp_dir};
use hexa_tests::{Proc, hexa_exe};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Writes `hexa scenario swap --vehicles n --radius r --noise paper` into `dir`.
fn swap(dir: &Path, n: usize, radius: f64) -> PathBuf {
    let path = dir.join("swap.toml");
    let ok = Command::new(hexa_exe())
        .current_dir(root())
        .args(["scenario", "swap", "--vehicles", &n.to_string()])
        .args(["--radius", &radius.to_string(), "--noise", "paper", "-o"])
        .arg(&path)
        .status()
        .expect("hexa scenario swap")
        .success();
    assert!(ok);
    path
}

#[test]
fn a_fleet_flown_as_processes_in_lockstep_flies_as_hexa_sim() {
    let dir = tmp_dir("fleet-lockstep");
    let file = swap(&dir, 4, 4.0);
    let json = dir.join("run.json");
    let log_path = dir.join("run/log.mcap");
    let mut run = Command::new(hexa_exe())
        .args([
            "run",
            "--clock",
            "lockstep",
            "--quiet",
            "--no-report",
            "--out",
        ])
        .arg(dir.join("run"))
        .arg("--json")
        .arg(&json)
        .arg(&file)
        .spawn()
        .expect("hexa run");
    // The logger is stopped (SIGSTOP) for a second as the flight starts: the run outpaces it
    // by far more than a subscription holds (a lockstep swap flies hundreds of periods a
    // second), and its lossless domain makes the publishers wait for it instead of
    // overwriting what it has not read. Every message is still logged (below).
    // It is stopped once every plant is up and the logger has had a moment to open its side
    // of each new publisher's channel: iceoryx2 drops, without waiting, what a publisher sends
    // to a subscriber that has not yet done so once that channel is full (lossless or not),
    // so a logger descheduled at a publisher's start is a gap this test does not cover
    // (docs/fleet.md).
    let file_arg = file.display().to_string();
    let log_arg = log_path.display().to_string();
    let deadline = Instant::now() + Duration::from_secs(60);
    let (logger, plant) = loop {
        let logger = hexa_tests::stack::pid_with_args(&["logger", &log_arg]);
        let plant = hexa_tests::stack::pid_with_args(&["plant-sim", &file_arg, "uav3"]);
        if let (Some(l), Some(p)) = (logger, plant) {
            break (l, p);
        }
        assert!(Instant::now() < deadline, "hexa run started no plant");
        std::thread::sleep(Duration::from_millis(2));
    };
    std::thread::sleep(Duration::from_millis(100));
    let signal = |sig: &str| {
        let ok = Command::new("kill")
            .args([sig, &logger.to_string()])
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "kill {sig} the logger");
    };
    signal("-STOP");
    std::thread::sleep(Duration::from_secs(1));
    signal("-CONT");
    let ok = run.wait().expect("hexa run").success();
    assert!(ok, "hexa run of the fleet (plant pid {plant})");
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("json");

    let scenario = hexa_scenario::Scenario::load(&file).expect("scenario");
    let sim = hexa_sim::run_fleet_lockstep(&scenario, |_| {}).expect("hexa sim's fleet");
    assert_eq!(
        run["least_separation_m"].as_f64().map(f64::to_bits),
        Some(sim.least_separation_m.to_bits()),
        "the same flight: {run}"
    );
    assert_eq!(run["separation_violations"], 0);
    assert!(sim.least_separation_m >= sim.required_separation_m);
    let vehicles = run["vehicles"].as_array().expect("vehicles");
    assert_eq!(vehicles.len(), 4);
    for (logged, flown) in vehicles.iter().zip(&sim.vehicles) {
        assert_eq!(logged["id"], flown.id.as_str());
        let m = &logged["metrics"];
        assert_eq!(
            m["rmse_pos_m"].as_f64().map(f64::to_bits),
            Some(flown.metrics.rmse_pos_m.to_bits()),
            "{}",
            flown.id
        );
        assert_eq!(
            logged["goal_error_m"].as_f64().map(f64::to_bits),
            Some(flown.goal_error_m.to_bits()),
            "{}",
            flown.id
        );
        assert!(flown.goal_error_m < 0.05, "{} at its goal", flown.id);
        assert_eq!(m["safety_violations"], 0);
    }
    // Every vehicle's every topic on its own channels; a plan announced for every state.
    let logs = hexa_log::read_run_logs_by_vehicle(&log_path).expect("log");
    // The second's stop was waited out: no publisher gave its reader up.
    assert!(
        logs.values()
            .flat_map(|l| &l.health)
            .all(|h| h.readers_given_up == 0),
        "a reader stopped for 1 s was given up"
    );
    let ticks = scenario.ticks();
    for v in &sim.vehicles {
        let log = &logs[&v.id];
        assert!(log.complete && log.unreadable == 0, "{}", v.id);
        assert_eq!(log.plan.len(), ticks, "{}'s plans", v.id);
        assert_eq!(log.command.len(), ticks, "{}'s commands", v.id);
        let substeps = log.true_state.len();
        assert!(
            log.true_state
                .iter()
                .enumerate()
                .all(|(i, s)| s.seq == i as u64),
            "{}'s {substeps} true states, in order and none missing",
            v.id
        );
        let last_substep = log.true_state.last().map_or(0.0, |s| s.stamp_s);
        let last_command = log.command.last().map_or(f64::INFINITY, |c| c.stamp_s);
        assert!(
            last_substep > last_command,
            "{}: the true states reach past the last command ({last_substep} s)",
            v.id
        );
    }
    // `hexa export` writes every vehicle's rows in a folder of its own.
    let csv = dir.join("csv");
    let ok = Command::new(hexa_exe())
        .args(["export", "--csv"])
        .arg(&csv)
        .arg(dir.join("run/log.mcap"))
        .status()
        .expect("hexa export")
        .success();
    assert!(ok, "hexa export of a fleet's log");
    // `hexa report` of the fleet's log: the fleet's figures and every vehicle's report, the
    // vehicles paired by simulated time as the logger recorded the run's clock (so the least
    // separation is the flight's, bit for bit).
    let report = dir.join("report");
    let ok = Command::new(hexa_exe())
        .arg("report")
        .arg(dir.join("run/log.mcap"))
        .arg("--out")
        .arg(&report)
        .stdout(std::process::Stdio::null())
        .status()
        .expect("hexa report")
        .success();
    assert!(ok, "hexa report of a fleet's log");
    let fleet: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(report.join("fleet.json")).expect("fleet.json"),
    )
    .expect("fleet.json parses");
    assert_eq!(
        fleet["least_separation_m"].as_f64().map(f64::to_bits),
        Some(sim.least_separation_m.to_bits()),
        "the report pairs the vehicles as the lockstep run did"
    );
    for name in ["fleet.md", "fleet_top.png", "separation.svg"] {
        assert!(report.join(name).exists(), "the fleet report wrote {name}");
    }
    for v in &sim.vehicles {
        assert!(
            report.join(&v.id).join("report.md").exists(),
            "{}'s own report",
            v.id
        );
    }
    for v in &sim.vehicles {
        let text = std::fs::read_to_string(csv.join(&v.id).join("command.csv")).expect("csv");
        assert_eq!(
            text.lines().count(),
            ticks + 1,
            "{}: a header and a row per tick",
            v.id
        );
    }
}

/// A fleet's processes, started and stopped by the test.
struct FleetProcs {
    spec: StackSpec,
    /// Flags every service gets (the transport).
    flags: Vec<String>,
    procs: Vec<(ServiceName, Option<String>, Proc)>,
}

impl FleetProcs {
    fn new(spec: StackSpec) -> Self {
        Self {
            spec,
            flags: Vec::new(),
            procs: Vec::new(),
        }
    }

    /// Starts logger, obstacle-gen, the controllers and then the plants of `ids`.
    fn start_all(&mut self, ids: &[&str]) {
        self.start(ServiceName::Logger, None);
        self.start(ServiceName::ObstacleGen, None);
        for v in ids {
            self.start(ServiceName::Controller, Some(v));
        }
        for v in ids {
            self.start(ServiceName::PlantSim, Some(v));
        }
    }

    /// Waits for every plant to end with its scenario (within `limit` of `started`), then
    /// stops the others; returns what each plant printed on stdout after `ready`.
    fn finish(
        &mut self,
        ids: &[&str],
        started: Instant,
        limit: Duration,
    ) -> BTreeMap<String, Vec<String>> {
        let mut printed = BTreeMap::new();
        for v in ids {
            let mut plant = self.take(ServiceName::PlantSim, Some(v));
            let mut lines = Vec::new();
            let status = loop {
                while let Some(line) = plant.next_line(Duration::ZERO) {
                    lines.push(line);
                }
                if let Some(status) = plant.try_wait().expect("try_wait") {
                    break status;
                }
                assert!(started.elapsed() < limit, "the plant of {v} ends");
                std::thread::sleep(Duration::from_millis(50));
            };
            while let Some(line) = plant.next_line(Duration::from_millis(100)) {
                lines.push(line);
            }
            assert!(status.success(), "plant of {v}");
            printed.insert(v.to_string(), lines);
        }
        for (_, _, p) in self.procs.drain(..).rev() {
            let _ = p.terminate();
        }
        printed
    }

    fn start(&mut self, name: ServiceName, vehicle: Option<&str>) {
        let mut argv = self.spec.argv(name);
        argv.extend(self.flags.iter().cloned());
        if let Some(v) = vehicle {
            argv.extend(["--vehicle".to_string(), v.to_string()]);
        }
        let mut p = Proc::spawn_exe(&hexa_exe(), name.as_str(), &argv).expect("spawn");
        p.wait_line("ready", Duration::from_secs(60))
            .unwrap_or_else(|e| panic!("{name} {vehicle:?} ready: {e:#}"));
        self.procs.push((name, vehicle.map(str::to_string), p));
    }

    fn take(&mut self, name: ServiceName, vehicle: Option<&str>) -> Proc {
        let i = self
            .procs
            .iter()
            .position(|(n, v, _)| *n == name && v.as_deref() == vehicle)
            .expect("running");
        self.procs.remove(i).2
    }
}

/// A reader stopped for longer than the lossless wait is given up by the publishers it holds
/// back, the run goes on, and the heartbeats say so: the processes' `readers_given_up`
/// counts reach the log once the logger reads again. The logger stays stopped until a
/// publisher says it gave it up, however fast the machine flies the run.
#[test]
fn a_reader_stopped_past_the_lossless_wait_is_given_up_and_counted_in_health() {
    let dir = tmp_dir("given-up");
    let file = hexa_tests::stack::paper_sim();
    let log_path = dir.join("run/log.mcap");
    let mut run = Command::new(hexa_exe())
        .args([
            "run",
            "--clock",
            "lockstep",
            "--quiet",
            "--no-report",
            "--out",
        ])
        .arg(dir.join("run"))
        .arg(&file)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("hexa run");
    let stderr = run.stderr.take().expect("stderr");
    let (said_tx, said) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in std::io::BufRead::lines(std::io::BufReader::new(stderr)) {
            let Ok(line) = line else { break };
            if line.contains("no longer waiting for it") {
                let _ = said_tx.send(());
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    let file_arg = file.display().to_string();
    let log_arg = log_path.display().to_string();
    let deadline = Instant::now() + Duration::from_secs(60);
    let logger = loop {
        let logger = hexa_tests::stack::pid_with_args(&["logger", &log_arg]);
        let plant = hexa_tests::stack::pid_with_args(&["plant-sim", &file_arg]);
        if let (Some(l), Some(_)) = (logger, plant) {
            break l;
        }
        assert!(Instant::now() < deadline, "hexa run started no plant");
        std::thread::sleep(Duration::from_millis(2));
    };
    std::thread::sleep(Duration::from_millis(100));
    let signal = |sig: &str| {
        let ok = Command::new("kill")
            .args([sig, &logger.to_string()])
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "kill {sig} the logger");
    };
    signal("-STOP");
    let gave_up = said.recv_timeout(Duration::from_secs(60)).is_ok();
    signal("-CONT");
    let status = run.wait().expect("hexa run");
    let stderr = reader.join().expect("stderr reader");
    assert!(status.success(), "hexa run: {stderr}");
    assert!(gave_up, "a publisher said it gave its reader up: {stderr}");
    let log = hexa_log::read_run_logs(&log_path).expect("log");
    let given_up = log
        .health
        .iter()
        .map(|h| h.readers_given_up)
        .max()
        .unwrap_or(0);
    eprintln!("figure given up: the most readers given up in one heartbeat: {given_up}");
    assert!(
        given_up >= 1,
        "a heartbeat in the log counts the reader given up"
    );
}

/// A real-time stack of `file` at `speed` in `domain`, logging into `dir`.
fn realtime(file: &Path, speed: f64, domain: &str, dir: &Path) -> StackSpec {
    StackSpec {
        scenario: file.to_path_buf(),
        clock: hexa_service::Clock::Realtime,
        speed,
        domain: domain.to_string(),
        log: dir.join("log.mcap"),
        record_scenario: true,
        extra: Default::default(),
        live: None,
    }
}

/// Every vehicle's distance from its goal at the end (printed with the least separation).
fn ends(result: &hexa_sim::FleetResult) -> Vec<(&str, f64)> {
    let ends: Vec<(&str, f64)> = result
        .vehicles
        .iter()
        .map(|v| (v.id.as_str(), v.goal_error_m))
        .collect();
    eprintln!(
        "least separation {:.3} m; distance from the goal at the end {ends:?}",
        result.least_separation_m
    );
    ends
}

/// Lengthens the run of the scenario `file` by `extra_s` (simulated).
fn lengthen(file: &Path, extra_s: f64) {
    let text = std::fs::read_to_string(file).expect("scenario");
    let mut spec: hexa_scenario::ScenarioFile = toml::from_str(&text).expect("parses");
    spec.run.duration_s += extra_s;
    std::fs::write(file, toml::to_string_pretty(&spec).expect("writes")).expect("write");
}

#[test]
fn a_fleet_over_zenoh_hovers_while_its_router_is_down_and_resumes_after() {
    let dir = tmp_dir("fleet-zenoh");
    let file = swap(&dir, 4, 4.0);
    // The outage costs the vehicles some 6 s of their swap: as long again to settle.
    lengthen(&file, 6.0);
    let speed = 2.0;
    let endpoint = format!(
        "tcp/127.0.0.1:{}",
        hexa_tests::free_port().expect("a free port")
    );
    let start_router = || {
        let mut router = hexa_tests::spawn("router", &hexa::topology::router_argv(&endpoint));
        router
            .wait_line("ready", Duration::from_secs(30))
            .expect("router ready");
        router
    };
    let router = start_router();
    let mut fleet = FleetProcs::new(realtime(&file, speed, &hexa_tests::unique("fz"), &dir));
    fleet.flags = [
        "--transport",
        "zenoh",
        "--zenoh-mode",
        "client",
        "--connect",
        &endpoint,
    ]
    .map(String::from)
    .to_vec();
    let ids = ["uav0", "uav1", "uav2", "uav3"];
    fleet.start_all(&ids);
    let started = Instant::now();
    // Mid-swap (5 s simulated: 1.8 m on their way, 2.2 m short of the centre) the router
    // dies, and comes back on the same port 1.5 s (3 s simulated) later: every service is a
    // client of it, so nothing flows meanwhile and every plant's watchdog hovers it.
    std::thread::sleep(Duration::from_secs_f64(5.0 / speed));
    router.kill().expect("SIGKILL the router");
    std::thread::sleep(Duration::from_millis(1500));
    let router = start_router();
    let printed = fleet.finish(&ids, started, Duration::from_secs(90));
    let _ = router.terminate();
    for (v, lines) in &printed {
        let hovered = lines.iter().position(|l| l.starts_with("failsafe: hover"));
        let resumed = lines
            .iter()
            .rposition(|l| l.starts_with("failsafe: commands again"));
        assert!(
            matches!((hovered, resumed), (Some(h), Some(r)) if h < r),
            "{v} hovered while the router was down and took commands again: {lines:?}"
        );
        eprintln!("{v}: {lines:?}");
    }
    let scenario = hexa_scenario::Scenario::load(&file).expect("scenario");
    let logs = hexa_log::read_run_logs_by_vehicle(&dir.join("log.mcap")).expect("log");
    let result =
        hexa_report::fleet_from_logs(&scenario, &logs, hexa_report::Pairing::WallClock { speed });
    ends(&result);
    // All four cross the centre at once, after the outage: only the plans they exchanged
    // through the router (each controller subscribes to hexa/*/plan) keep them apart.
    assert_eq!(
        result.separation_violations, 0,
        "least {:.3} m",
        result.least_separation_m
    );
    for v in &result.vehicles {
        assert!(
            v.goal_error_m < 0.1,
            "{} at its goal: {}",
            v.id,
            v.goal_error_m
        );
        assert_eq!(v.metrics.safety_violations, 0);
        assert!(logs[&v.id].plan.len() > 200, "{}'s plans logged", v.id);
    }
}

#[test]
fn a_killed_controller_hovers_its_vehicle_and_the_others_pass_it() {
    let dir = tmp_dir("fleet-kill");
    let file = swap(&dir, 4, 4.0);
    let speed = 2.0;
    let domain = hexa_tests::unique("fleetkill");
    let mut fleet = FleetProcs::new(realtime(&file, speed, &domain, &dir));
    let ids = ["uav0", "uav1", "uav2", "uav3"];
    fleet.start_all(&ids);
    let started = Instant::now();
    // Mid-swap (6 s simulated: 2.4 m on their way, 1.6 m short of the centre).
    std::thread::sleep(Duration::from_secs_f64(6.0 / speed));
    fleet
        .take(ServiceName::Controller, Some("uav0"))
        .kill()
        .expect("SIGKILL");
    let killed_wall_ns = hexa_msgs::wall_ns();
    // Plans full of NaN in the dead controller's name, at its rate, for 2 s.
    let bus = Bus::open(
        &BusConfig {
            transport: TransportKind::Iceoryx2,
            iceoryx2: IceoryxSettings::new(domain, false),
            ..BusConfig::default()
        },
        "impostor",
    )
    .expect("bus");
    let uav0 = VehicleId::new("uav0").expect("id");
    let mut impostor = bus.publisher_of(&uav0, topics::PLAN).expect("publisher");
    let bad_plans = 20;
    for k in 0..bad_plans {
        let mut plan = Plan::new(6.0, 1_000_000 + k, k, 0.1, 0.2, &[[0.0; 3]; 5]).expect("plan");
        plan.positions[2] = [f64::NAN, 0.0, f64::INFINITY];
        impostor.publish(&plan).expect("publish");
        std::thread::sleep(Duration::from_secs_f64(0.1 / speed));
    }
    fleet.finish(&ids, started, Duration::from_secs(90));
    let scenario = hexa_scenario::Scenario::load(&file).expect("scenario");
    let logs = hexa_log::read_run_logs_by_vehicle(&dir.join("log.mcap")).expect("log");
    let result =
        hexa_report::fleet_from_logs(&scenario, &logs, hexa_report::Pairing::WallClock { speed });
    assert_eq!(
        result.separation_violations, 0,
        "least {:.3} m",
        result.least_separation_m
    );
    assert!(result.least_separation_m >= result.required_separation_m);
    let ends = ends(&result);
    for v in &result.vehicles[1..] {
        assert!(v.goal_error_m < 0.1, "{} at its goal: {ends:?}", v.id);
        assert_eq!(v.metrics.safety_violations, 0);
        // The impostor's plans were refused by every live controller.
        let refused = logs[&v.id]
            .health
            .iter()
            .filter(|h| h.service == ServiceKind::Controller.code())
            .map(|h| h.malformed)
            .max()
            .unwrap_or(0);
        assert!(refused >= 1, "{} counted the NaN plans ({refused})", v.id);
    }
    // The vehicle whose controller died hovered where it was, by its plant's watchdog.
    let log0 = &logs["uav0"];
    assert!(
        log0.health
            .iter()
            .any(|h| h.service == ServiceKind::PlantSim.code()
                && h.state == HealthState::Failsafe.code()
                && h.wall_ns > killed_wall_ns),
        "uav0's plant went to failsafe"
    );
    // Commanded zero velocity, it slows down at the model's pace (about 1 m of coasting from
    // 0.6 m/s) and then stays: 4 s (wall) after the kill it is at rest.
    let rest: Vec<&hexa_msgs::VehicleState> = log0
        .true_state
        .iter()
        .filter(|s| s.wall_ns > killed_wall_ns + 4_000_000_000)
        .collect();
    assert!(rest.len() > 100, "uav0 flew on after the kill");
    let first = rest[0].x;
    let drift = rest
        .iter()
        .map(|s| {
            (0..3)
                .map(|k| (s.x[k] - first[k]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max);
    let speed_max = rest
        .iter()
        .map(|s| (s.x[4].powi(2) + s.x[5].powi(2) + s.x[6].powi(2)).sqrt())
        .fold(0.0, f64::max);
    assert!(
        drift < 0.05 && speed_max < 0.05,
        "uav0 hovered: it moved {drift:.3} m, at up to {speed_max:.3} m/s"
    );
}
