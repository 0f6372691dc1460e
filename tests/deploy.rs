//! Docker deployments (issue 7): real containers, real TLS, real Zenoh, nothing mocked.
//!
//! * `one_host_compose_flies_paper_sim` — `deploy/compose.yaml`: five containers over iceoryx2
//!   around the shared-memory holder, the live viewer among them (a Foxglove WebSocket client
//!   receives the state and the scene).
//! * `one_host_compose_restarts_each_crashed_service` — the same file under `hexa deploy up`;
//!   the containers of the logger, the controller, obstacle-gen and the viewer `docker kill`ed
//!   in turn mid-flight: the supervisor starts each again into the same shared memory, the new
//!   logger file holds every topic, the new controller commands again.
//! * `split_*_flies_paper_sim` — `deploy/compose.split.yaml`, controller on the ground and
//!   onboard (the env files `deploy/split-*.env`), through the TLS router with its ACL; on the
//!   ground one, a ground-identity client announcing `plant-sim` is not seen by the air side
//!   (a `ground-…` node is).
//! * `vehicle_compose_flies_paper_sim_through_mavlink` — `deploy/compose.vehicle.yaml`: the
//!   companion computer and a simulated PX4 over MAVLink, bridged to the ground.
//! * `split_partition_and_rogues` — rogue containers without a certificate and with a valid
//!   certificate of the wrong identity, then the ground network cut for 5 s, then, under
//!   `hexa deploy up`, the containers of the ground logger and the controller `docker kill`ed
//!   (started again by the supervisor) and the processes of the router and both bridges killed
//!   (restarted by Docker) in turn; the vehicle hovers and resumes each time.
//! * `fleet_compose_flies_the_swap_through_a_router_and_a_controller_crash_and_no_vehicle_speaks_for_another`
//!   — `deploy/compose.fleet.yaml`: four vehicle containers (each `hexa vehicle`: bridge,
//!   controller, logger and plant as supervised processes, on a network of its own) and the
//!   ground (obstacle-gen, logger) fly the antipodal swap of 4 through the TLS router with an
//!   ACL per vehicle; the router's process is killed mid-swap and restarted by Docker: every
//!   vehicle stops while it hears no other and flies on after; then uav2's controller process
//!   is killed and its container's supervisor starts it again (it joins the flight where the
//!   vehicle stopped); 0 separation and 0 obstacle violations (from the vehicles' own logs,
//!   complete through the outage), every vehicle at its goal; states for uav0 published with
//!   uav1's certificate never reach the ground's log, and the router's audit trail names that
//!   burst once.
//!
//! Each flight is the whole `paper-sim` scenario (100 s) in real time; its log must show zero
//! safety violations and a tracking RMSE within 15 % of the lockstep figure of the same
//! scenario (`hexa sim`, computed here). Every container must exit 0 on `compose down`.
//! Figures are measured from the logs' simulated-time stamps and printed as `figure …` lines.
//!
//! The image is built here with no registry (`deploy/build-image.sh`: debootstrap base, the
//! release binary); it is rebuilt only when the binary or the shipped configuration changed.
//! Docker is required: without it these tests fail, unless `HEXA_SKIP_DOCKER=1` is set.

use hexa_msgs::{CommandMode, HealthState, ServiceKind};
use hexa_tests::compose::{Deployment, IMAGE, docker_ready, now_ns, run, tmp_dir};
use hexa_tests::stack::paper_sim;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::Duration;

/// Lockstep figure × this is the tracking bound (the issue: within 15 %).
const TRACKING_TOLERANCE: f64 = 1.15;
use hexa_service::defaults::COMMAND_TIMEOUT_S;
/// How long the ground network stays cut.
const PARTITION: Duration = Duration::from_secs(5);

/// The lockstep figures of the scenario (`hexa sim`, one process, deterministic).
fn lockstep_reference() -> &'static hexa_sim::Metrics {
    static REF: OnceLock<hexa_sim::Metrics> = OnceLock::new();
    REF.get_or_init(|| {
        let dir = tmp_dir("lockstep");
        let json = dir.join("metrics.json");
        run(Command::new(hexa_tests::hexa_exe())
            .arg("sim")
            .arg(paper_sim())
            .arg("--json")
            .arg(&json)
            .arg("--quiet")
            .stdout(Stdio::null()));
        let text = std::fs::read_to_string(&json).expect("lockstep metrics");
        let m: hexa_sim::Metrics = serde_json::from_str(&text).expect("metrics JSON");
        let _ = std::fs::remove_dir_all(&dir);
        eprintln!(
            "figure lockstep paper-sim: rmse {:.4} m, violations {}",
            m.rmse_pos_m, m.safety_violations
        );
        m
    })
}

/// The flight's figures from a log, checked against the lockstep reference.
fn check_flight(name: &str, log: &Path) -> hexa_sim::Metrics {
    let scenario = hexa_scenario::Scenario::load(&paper_sim()).expect("scenario");
    let recorded = hexa_log::read_log(log).expect("log");
    let m = hexa_report::metrics_from_log(&scenario.spec, &recorded);
    let lockstep = lockstep_reference();
    let flown = recorded.true_state.last().map_or(0.0, |s| s.stamp_s);
    eprintln!(
        "figure {name}: flown {flown:.2} s, rmse {:.4} m ({:+.1} % vs lockstep {:.4}), max err {:.3} m, \
         min clearance {:?} m, violations {}, hover ticks {}, control-loop latency {}",
        m.rmse_pos_m,
        100.0 * (m.rmse_pos_m / lockstep.rmse_pos_m - 1.0),
        lockstep.rmse_pos_m,
        m.max_pos_err_m,
        m.min_clearance_m,
        m.safety_violations,
        m.hover_ticks,
        m.control_loop_latency_ms
            .map_or("not in the log".to_string(), |l| format!(
                "p50 {:.3} / p99 {:.3} / max {:.3} ms over {} commands",
                l.p50, l.p99, l.max, l.commands
            ))
    );
    assert!(flown >= 60.0, "{name}: only {flown} s in the log");
    assert_eq!(m.safety_violations, 0, "{name}: safety violations");
    assert!(
        m.rmse_pos_m <= TRACKING_TOLERANCE * lockstep.rmse_pos_m,
        "{name}: rmse {} is beyond {TRACKING_TOLERANCE} × lockstep {}",
        m.rmse_pos_m,
        lockstep.rmse_pos_m
    );
    m
}

/// Flies a whole deployment: up, the plant's run to its end, down, then the log's figures.
fn fly(d: &mut Deployment, log: &str, containers: usize) {
    d.up();
    let plant = d.wait_exit("plant-sim", Duration::from_secs(300));
    assert_eq!(plant, 0, "plant-sim exit code");
    d.down_all_zero(containers);
    check_flight(&d.project, &d.log(log));
}

/// Deployments flown at once unless `--test-threads` says otherwise. Each test mostly waits on
/// a real-time flight in containers, so libtest's default of one test per core would leave
/// the machine idle for most of the run; the flights' bars (tracking against the lockstep
/// figure, recovery times) hold with four at once on 2 cores.
const DEPLOYMENTS_AT_ONCE: usize = 4;

/// The trials, each named after its function.
macro_rules! trials {
    ($($test:ident),* $(,)?) => {
        vec![$(libtest_mimic::Trial::test(stringify!($test), || {
            $test();
            Ok(())
        })),*]
    };
}

fn main() -> std::process::ExitCode {
    let mut args = libtest_mimic::Arguments::from_args();
    args.test_threads = args.test_threads.or(Some(DEPLOYMENTS_AT_ONCE));
    let trials = trials![
        one_host_compose_flies_paper_sim,
        split_ground_controller_flies_paper_sim,
        split_onboard_controller_flies_paper_sim,
        vehicle_compose_flies_paper_sim_through_mavlink,
        one_host_compose_restarts_each_crashed_service,
        split_partition_and_rogues,
        fleet_compose_flies_the_swap_through_a_router_and_a_controller_crash_and_no_vehicle_speaks_for_another,
    ];
    libtest_mimic::run(&args, trials).exit_code()
}

fn one_host_compose_flies_paper_sim() {
    if !docker_ready() {
        return;
    }
    let mut d = Deployment::new("onehost", "compose.yaml", None);
    d.up();
    // The live view, as Foxglove would open it: the state and the scene as the flight goes.
    let url = format!("ws://{}", d.published("viewer", 8765));
    let mut live = hexa::live_client::LiveClient::connect(&url, Duration::from_secs(60))
        .unwrap_or_else(|e| panic!("the compose viewer at {url}: {e:#}"));
    let watched = ["/hexa/hexa1/state", "/hexa/hexa1/foxglove/scene"];
    live.subscribe(&watched).expect("subscribes");
    let mut seen = std::collections::BTreeMap::<String, u64>::new();
    let until = std::time::Instant::now() + Duration::from_secs(60);
    while seen.len() < watched.len() || seen.values().any(|&n| n < 20) {
        assert!(
            std::time::Instant::now() < until,
            "the compose viewer sent only {seen:?} in 60 s"
        );
        if let Some(m) = live
            .next(Duration::from_secs(1))
            .expect("the viewer stays up")
        {
            *seen.entry(m.topic).or_insert(0) += 1;
        }
    }
    drop(live);
    fly(&mut d, "log.mcap", 6);
    // The README's next step: `hexa report` on the compose log (its scenario is recorded).
    let report = d.dir.join("report");
    run(Command::new(hexa_tests::hexa_exe())
        .arg("report")
        .arg(d.log("log.mcap"))
        .arg("--out")
        .arg(&report)
        .stdout(Stdio::null()));
    assert!(
        report.join("metrics.json").exists(),
        "hexa report wrote no metrics.json"
    );
}

fn split_ground_controller_flies_paper_sim() {
    if !docker_ready() {
        return;
    }
    let mut d = Deployment::new(
        "splitground",
        "compose.split.yaml",
        Some("split-ground.env"),
    );
    d.make_certs();
    d.up();
    liveliness_is_tied_to_identity(&d);
    fly(&mut d, "ground.mcap", 11);
}

fn split_onboard_controller_flies_paper_sim() {
    if !docker_ready() {
        return;
    }
    let mut d = Deployment::new(
        "splitonboard",
        "compose.split.yaml",
        Some("split-onboard.env"),
    );
    d.make_certs();
    fly(&mut d, "ground.mcap", 11);
}

/// The vehicle deployment: the loop closes through MAVLink between the companion computer's
/// vehicle-link and the flight controller's container (a simulated PX4), and the ground
/// records what the air bridge sends down over Zenoh with mutual TLS.
fn vehicle_compose_flies_paper_sim_through_mavlink() {
    if !docker_ready() {
        return;
    }
    let mut d = Deployment::new("vehicle", "compose.vehicle.yaml", None);
    d.make_certs();
    fly(&mut d, "air.mcap", 12);
    let ground = hexa_log::read_log(&d.log("ground.mcap")).expect("the ground log");
    assert!(
        ground.true_state.len() > 1000 && !ground.telemetry.is_empty(),
        "the ground saw the flight: {} true states, {} telemetry",
        ground.true_state.len(),
        ground.telemetry.len()
    );
}

/// A command marker (u\[0\]) no controller produces: what the rogues publish.
const ROGUE_MARKER: f64 = 9.5;

/// `hexa bus burst`: 50 messages of `topic` marked with [`ROGUE_MARKER`], as `vehicle`, over
/// Zenoh with the client configuration `cfg`.
fn burst_argv(topic: &str, vehicle: &str, cfg: &str) -> Vec<String> {
    let marker = ROGUE_MARKER.to_string();
    [
        "bus",
        "burst",
        "--topic",
        topic,
        "--count",
        "50",
        "--rate",
        "50",
        "--settle",
        "1",
        "--marker",
        &marker,
        "--vehicle",
        vehicle,
        "--transport",
        "zenoh",
        "--zenoh-config",
        cfg,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// Rogues publish commands for the flying vehicle; which of them got out of the router is seen
/// by a probe on the air network on another vehicle id, with a positive control (ground).
fn rogues(d: &Deployment) {
    let certs = d.certs();
    // Without a certificate (it trusts the CA but has no key): mTLS refuses the link.
    let nocert = certs.join("nocert");
    std::fs::create_dir_all(&nocert).expect("dir");
    std::fs::copy(certs.join("ca.pem"), nocert.join("ca.pem")).expect("ca");
    let burst = |cfg: &str, vehicle: &str| burst_argv("command", vehicle, cfg);
    fn as_refs(v: &[String]) -> Vec<&str> {
        v.iter().map(String::as_str).collect()
    }
    // The two refused clients wait out their connect timeouts side by side.
    let mut plain = burst("/etc/hexa/zenoh/client-nocert.json5", "hexa1");
    plain.extend(["--connect".into(), "tcp/router:7447".into()]);
    let nocert_argv = burst("/etc/hexa/zenoh/client-nocert.json5", "hexa1");
    let (nocert_run, plain_run) = std::thread::scope(|s| {
        let nocert_run = s.spawn(|| d.docker_run("ground", &nocert, &as_refs(&nocert_argv)));
        // Plain TCP to the router's port: no plaintext link is open (it listens on QUIC only).
        let plain_run = s.spawn(|| d.docker_run("ground", &nocert, &as_refs(&plain)));
        (
            nocert_run.join().expect("the rogue without a certificate"),
            plain_run.join().expect("the rogue over plain tcp"),
        )
    });
    let err = String::from_utf8_lossy(&nocert_run.stderr);
    eprintln!(
        "figure rogue without certificate: exit {:?}: {}",
        nocert_run.status.code(),
        err.trim()
    );
    assert!(
        !nocert_run.status.success() && err.contains("Unable to connect"),
        "a client without a certificate joined"
    );
    eprintln!(
        "figure rogue over plain tcp: exit {:?}",
        plain_run.status.code()
    );
    assert!(!plain_run.status.success(), "a plain-TCP client joined");

    // Valid certificates, wrong identity for commands: the rogue CN and the air CN publish
    // commands for the flying vehicle; the ground CN publishes on a probe vehicle only.
    let probe_name = format!("{}-probe", d.project);
    let probe = Command::new("docker")
        .args(["run", "--rm", "--name", &probe_name, "--network"])
        .arg(format!("{}_air", d.project))
        .arg("-v")
        .arg(format!(
            "{}:/etc/hexa/certs:ro",
            certs.join("air").display()
        ))
        .args([
            IMAGE,
            "bus",
            "echo",
            "command",
            "--vehicle",
            "probe",
            "--idle-timeout",
            "120",
            "--transport",
            "zenoh",
            "--zenoh-config",
            "/etc/hexa/zenoh/client.json5",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("probe");
    std::thread::sleep(Duration::from_secs(3));
    let client = "/etc/hexa/zenoh/client.json5";
    // The ground identity first: the positive control shows the probe's subscription is live.
    let fire = |(id, network, vehicle): (&str, &str, &str)| {
        let out = d.docker_run(network, &certs.join(id), &as_refs(&burst(client, vehicle)));
        assert!(
            out.status.success(),
            "{id} burst on {vehicle}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    fire(("ground", "ground", "probe"));
    // The wrong identities side by side (they share the flight's time with the crashes).
    std::thread::scope(|s| {
        let fired: Vec<_> = [
            ("rogue", "ground", "hexa1"),
            ("rogue", "ground", "probe"),
            ("air", "air", "hexa1"),
            ("air", "air", "probe"),
        ]
        .into_iter()
        .map(|burst| s.spawn(move || fire(burst)))
        .collect();
        for burst in fired {
            burst.join().expect("a rogue burst");
        }
    });
    std::thread::sleep(Duration::from_secs(2));
    // Every line is flushed as it comes: stop the probe hard (it is PID 1 without a handler).
    let _ = Command::new("docker")
        .args(["kill", &probe_name])
        .stdout(Stdio::null())
        .status();
    let probe = probe.wait_with_output().expect("probe output");
    let text = String::from_utf8_lossy(&probe.stdout);
    let received = text.lines().filter_map(hexa_tests::message).count();
    eprintln!(
        "figure probe vehicle: commands received {received} (ground identity sent 50; rogue and air identities 50 each)"
    );
    assert_eq!(
        received, 50,
        "the probe must see exactly the ground identity's commands: {text}"
    );
}

/// Whether an air-side client sees the liveliness token of a node `name` that a ground-identity
/// client announces (a bridge of that name on the ground network).
fn air_sees_ground_announce(d: &Deployment, name: &str) -> bool {
    let certs = d.certs();
    let announcer = format!("{}-announce-{name}", d.project);
    let bridge = |node: &str| -> Vec<String> {
        [
            "bridge",
            "--node",
            node,
            "--from-zenoh",
            "obstacles",
            "--vehicle",
            "hexa1",
            "--zenoh-config",
            "/etc/hexa/zenoh/client.json5",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    run(Command::new("docker")
        .args(["run", "-d", "--rm", "--name", &announcer, "--network"])
        .arg(format!("{}_ground", d.project))
        .arg("-v")
        .arg(format!(
            "{}:/etc/hexa/certs:ro",
            certs.join("ground").display()
        ))
        .arg(IMAGE)
        .args(bridge(name)));
    std::thread::sleep(Duration::from_secs(2));
    let mut watch = bridge("air-watch");
    watch.extend(["--wait-peer".to_string(), name.to_string()]);
    let out = Command::new("docker")
        .args(["run", "--rm", "--network"])
        .arg(format!("{}_air", d.project))
        .arg("-v")
        .arg(format!(
            "{}:/etc/hexa/certs:ro",
            certs.join("air").display()
        ))
        .args(["--entrypoint", "timeout", IMAGE, "8", "hexa"])
        .args(&watch)
        .output()
        .expect("docker run");
    let _ = Command::new("docker")
        .args(["rm", "-f", &announcer])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status();
    String::from_utf8_lossy(&out.stdout).contains("ready")
}

/// The ACL ties liveliness to identity: the ground announces its own nodes (`ground-…`), not
/// the vehicle's.
fn liveliness_is_tied_to_identity(d: &Deployment) {
    let own = air_sees_ground_announce(d, "ground-probe");
    let foreign = air_sees_ground_announce(d, "plant-sim");
    eprintln!(
        "figure liveliness: the air side sees the ground's `ground-probe` {own}, its `plant-sim` {foreign}"
    );
    assert!(own, "the positive control: a ground node is seen");
    assert!(!foreign, "the ground identity announced plant-sim");
}

/// Services killed in turn: each one's name, when it was killed and when it ran again (wall
/// ns).
#[derive(Debug, Clone)]
struct Crashes(Vec<(&'static str, u64, u64)>);

impl Crashes {
    fn of(&self, service: &str) -> (u64, u64) {
        self.0
            .iter()
            .find(|(s, _, _)| *s == service)
            .map(|&(_, k, b)| (k, b))
            .unwrap_or_else(|| panic!("{service} was not crashed"))
    }

    fn names(&self) -> Vec<&'static str> {
        self.0.iter().map(|(s, _, _)| *s).collect()
    }
}

/// How a service is taken down in [`crash_in_turn`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    /// Its process is SIGKILLed from the host, as a crash or the OOM killer does: Docker's
    /// restart policy brings it back.
    Crash,
    /// `docker kill`: an operator's stop to Docker; `hexa deploy up` brings it back.
    DockerKill,
}

/// Takes each service down in turn (the logger first, then the controller, then the
/// others), waiting each time for it to run again and the flight to go on for a while.
fn crash_in_turn(d: &Deployment, faults: &[(&'static str, Fault)]) -> Crashes {
    let mut out = Vec::new();
    for &(service, fault) in faults {
        let back = match fault {
            Fault::Crash => {
                let killed = d.crash(service);
                (
                    killed,
                    d.wait_restarted(service, 1, Duration::from_secs(60)),
                )
            }
            Fault::DockerKill => {
                let pid = d.pid(service);
                let killed = d.docker_kill(service);
                (
                    killed,
                    d.wait_running_again(service, &pid, Duration::from_secs(60)),
                )
            }
        };
        out.push((service, back.0, back.1));
        // Long enough for the loop to close again before the next kill, short enough that
        // the last restart is well inside the 100 s flight on a loaded machine.
        std::thread::sleep(Duration::from_secs(5));
    }
    Crashes(out)
}

/// `hexa deploy up` ended with the flight (exit 0) and says it started each of `killed`
/// again after its `docker kill`, once.
fn check_supervisor(d: &mut Deployment, name: &str, killed: &[&str]) {
    let (code, out) = d.wait_supervisor(Duration::from_secs(300));
    eprintln!("{name}: hexa deploy up:\n{out}");
    assert_eq!(code, 0, "{name}: hexa deploy up's exit code:\n{out}");
    for service in killed {
        let restarts = out
            .lines()
            .filter(|l| {
                l.contains(&format!("] {service} ("))
                    && l.contains("died (exit 137) and Docker left it stopped")
                    && l.contains("started again")
            })
            .count();
        assert_eq!(restarts, 1, "{name}: {service} started again once:\n{out}");
    }
    assert!(
        out.lines()
            .any(|l| l.contains("] plant-sim (") && l.contains("stopped (exit 0); done")),
        "{name}: the flight's end ended the deployment:\n{out}"
    );
}

/// The logs after the crashes: the killed logger's file reads to its last flush, the new one
/// holds every topic and is complete, the restarted controller (a new command source) commands
/// again, and the whole flight keeps out of every sphere.
fn check_restarts(log: &Path, name: &str, crashes: &Crashes) {
    let first = hexa_log::read_log(log).expect("the killed logger's file");
    assert!(
        !first.complete,
        "{name}: the killed logger's file has no summary"
    );
    let second_path = log.with_file_name(format!(
        "{}-1.mcap",
        log.file_stem().expect("stem").to_string_lossy()
    ));
    let second = hexa_log::read_log(&second_path).expect("the restarted logger's file");
    assert!(
        second.complete,
        "{name}: the restarted logger closed its file"
    );
    let topics = [
        ("state", second.state.len()),
        ("true_state", second.true_state.len()),
        ("command", second.command.len()),
        ("obstacles", second.obstacles.len()),
        ("telemetry", second.telemetry.len()),
        ("health", second.health.len()),
        ("plan", second.plan.len()),
    ];
    assert!(
        topics.iter().all(|(_, n)| *n > 0),
        "{name}: the new file holds every topic: {topics:?}"
    );
    let all = hexa_log::read_run_logs(log).expect("both files");
    // Simulated time at wall time `ns`: the first true state published at or after it, and
    // (for a kill, after which the ground may hear nothing for a while) the last one before.
    let at = |ns: u64| {
        all.true_state
            .iter()
            .find(|s| s.wall_ns >= ns)
            .map_or(f64::NAN, |s| s.stamp_s)
    };
    let before = |ns: u64| {
        all.true_state
            .iter()
            .rfind(|s| s.wall_ns <= ns)
            .map_or(f64::NAN, |s| s.stamp_s)
    };
    let old_source = all
        .command
        .iter()
        .rfind(|c| c.wall_ns < crashes.of("controller").0)
        .expect("commands before the crash")
        .source;
    let resumed = all
        .command
        .iter()
        .find(|c| c.wall_ns > crashes.of("controller").0 && c.source != old_source)
        .expect("the restarted controller commands again");
    let crash_s = before(crashes.of("controller").0);
    let back_s = at(crashes.of("controller").1);
    let scenario = hexa_scenario::Scenario::load(&paper_sim()).expect("scenario");
    let m = hexa_report::metrics_from_log(&scenario.spec, &all);
    eprintln!(
        "figure {name} restarts: logger killed at t = {:.2} s, running again at {:.2} s ({} + {}          messages in the two files); controller killed at t = {crash_s:.2} s, running again at          {back_s:.2} s, first command of its new source ({:#010x}) stamped {:.2} s: tracking          resumed {:.2} s after the kill; violations {}, min clearance {:?} m, rmse {:.4} m",
        before(crashes.of("logger").0),
        at(crashes.of("logger").1),
        first.counts.values().sum::<u64>(),
        second.counts.values().sum::<u64>(),
        resumed.source,
        resumed.stamp_s,
        resumed.stamp_s - crash_s,
        m.safety_violations,
        m.min_clearance_m,
        m.rmse_pos_m
    );
    // Every other crash: the vehicle is commanded again once the service is back.
    for (service, killed, back) in &crashes.0 {
        if matches!(*service, "logger" | "controller") {
            continue;
        }
        let next = all
            .command
            .iter()
            .find(|c| c.wall_ns > *back)
            .unwrap_or_else(|| panic!("{name}: commands after {service} came back"));
        eprintln!(
            "figure {name} restart of {service}: killed at t = {:.2} s, running again at {:.2} s, next command stamped {:.2} s ({:.2} s after the kill)",
            before(*killed),
            at(*back),
            next.stamp_s,
            next.stamp_s - before(*killed)
        );
        assert!(
            next.stamp_s - before(*killed) <= 15.0,
            "{name}: commands {:.2} s after {service} was killed",
            next.stamp_s - before(*killed)
        );
    }
    assert_eq!(m.safety_violations, 0, "{name}: safety violations");
    assert!(
        resumed.stamp_s - crash_s <= 10.0,
        "{name}: tracking resumed {:.2} s after the kill",
        resumed.stamp_s - crash_s
    );
}

fn one_host_compose_restarts_each_crashed_service() {
    if !docker_ready() {
        return;
    }
    let mut d = Deployment::new("crash", "compose.yaml", None);
    d.up_supervised("plant-sim");
    std::thread::sleep(Duration::from_secs(15));
    let killed = ["logger", "controller", "obstacle-gen", "viewer"];
    let faults: Vec<_> = killed.iter().map(|&s| (s, Fault::DockerKill)).collect();
    let crashes = crash_in_turn(&d, &faults);
    check_supervisor(&mut d, "one-host", &killed);
    d.down_after_crashes(6, &crashes.names());
    check_restarts(&d.log("log.mcap"), "one-host", &crashes);
}

/// The router's log (saved by `down`) names the rogue without a certificate (a refused
/// handshake) and the rogue identity (no ACL subject).
fn audit_trail(d: &Deployment) {
    let log = std::fs::read_to_string(d.dir.join("compose.log")).expect("the compose log");
    let router: Vec<&str> = log.lines().filter(|l| l.contains("router_1")).collect();
    let refused = router
        .iter()
        .filter(|l| l.contains("acceptor failed") || l.contains("certificate"))
        .count();
    let unknown = router
        .iter()
        .filter(|l| l.contains("did not match any configured ACL subject"))
        .count();
    eprintln!(
        "figure router audit: {} lines; refused handshakes {refused}; identities without a subject {unknown}",
        router.len()
    );
    assert!(
        refused > 0,
        "the router logs refused handshakes: {router:?}"
    );
    assert!(
        unknown > 0,
        "the router logs identities without an ACL subject: {router:?}"
    );
}

fn split_partition_and_rogues() {
    if !docker_ready() {
        return;
    }
    let mut d = Deployment::new("partition", "compose.split.yaml", Some("split-ground.env"));
    d.make_certs();
    d.up_supervised("plant-sim");
    std::thread::sleep(Duration::from_secs(8));
    rogues(&d);

    // The partition: the router loses the ground network for 5 s.
    let router = d.container("router");
    let ground = format!("{}_ground", d.project);
    std::thread::sleep(Duration::from_secs(3));
    let cut_ns = now_ns();
    run(Command::new("docker").args(["network", "disconnect", &ground, &router]));
    std::thread::sleep(PARTITION);
    run(Command::new("docker").args(["network", "connect", "--alias", "router", &ground, &router]));
    let rejoin_ns = now_ns();
    std::thread::sleep(Duration::from_secs(4));
    let states = d.states();
    assert!(
        states.iter().all(|(_, s, _)| s == "running"),
        "after the partition every container runs: {states:?}"
    );
    // The ground's logger and controller by `docker kill` (started again by hexa deploy up),
    // the router and both bridges by a crash of their process (restarted by Docker).
    let crashes = crash_in_turn(
        &d,
        &[
            ("logger", Fault::DockerKill),
            ("controller", Fault::DockerKill),
            ("router", Fault::Crash),
            ("air-bridge", Fault::Crash),
            ("ground-bridge", Fault::Crash),
        ],
    );
    check_supervisor(&mut d, "split", &["logger", "controller"]);
    for service in ["router", "air-bridge", "ground-bridge"] {
        let out = d.supervisor_output();
        assert!(
            out.lines()
                .any(|l| l.contains(&format!("] {service} (")) && l.contains("Docker restarts it")),
            "split: hexa deploy up left {service}'s restart to Docker:\n{out}"
        );
    }
    d.down_after_crashes(11, &crashes.names());
    check_restarts(&d.log("ground.mcap"), "split", &crashes);
    audit_trail(&d);

    // What the vehicle saw (the onboard recorder).
    let air = hexa_log::read_log(&d.log("air.mcap")).expect("air log");
    assert!(air.complete, "air log complete");
    let rogue_cmds = air
        .command
        .iter()
        .filter(|c| (c.u[0] - ROGUE_MARKER).abs() < 1e-9)
        .count();
    eprintln!(
        "figure plant commands from rogues: {rogue_cmds} of {} commands",
        air.command.len()
    );
    assert_eq!(rogue_cmds, 0, "the plant received a rogue command");

    let plant_health: Vec<_> = air
        .health
        .iter()
        .filter(|h| h.service().ok() == Some(ServiceKind::PlantSim))
        .collect();
    let failsafe = plant_health
        .iter()
        .find(|h| h.wall_ns > cut_ns && h.state().ok() == Some(HealthState::Failsafe))
        .expect("the plant went to failsafe hover after the cut");
    let last_cmd = air
        .command
        .iter()
        .filter(|c| c.wall_ns < failsafe.wall_ns)
        .max_by(|a, b| a.stamp_s.total_cmp(&b.stamp_s))
        .expect("a command before the cut");
    let hover_after_s = failsafe.stamp_s - last_cmd.stamp_s;
    // Simulated time of the reconnection: the true state published then.
    let rejoin_s = air
        .true_state
        .iter()
        .find(|s| s.wall_ns >= rejoin_ns)
        .expect("true state after reconnection")
        .stamp_s;
    let cut_s = air
        .true_state
        .iter()
        .find(|s| s.wall_ns >= cut_ns)
        .expect("true state after the cut")
        .stamp_s;
    let resumed = plant_health
        .iter()
        .find(|h| h.stamp_s > failsafe.stamp_s && h.state().ok() == Some(HealthState::Ok))
        .expect("the plant left failsafe");
    let tracking = air
        .command
        .iter()
        .filter(|c| c.stamp_s > failsafe.stamp_s && c.mode().ok() == Some(CommandMode::Tracking))
        .min_by(|a, b| a.stamp_s.total_cmp(&b.stamp_s))
        .expect("tracking commands after reconnection");
    let recovery_s = resumed.stamp_s - rejoin_s;
    eprintln!(
        "figure partition: cut at t = {cut_s:.2} s, last command (state stamp) {:.2} s, failsafe hover at {:.2} s \
         ({hover_after_s:.3} s after the last command; bound {:.1} s), reconnected at {rejoin_s:.2} s, \
         commands valid again at {:.2} s ({recovery_s:.3} s after reconnection), first tracking command stamped {:.2} s",
        last_cmd.stamp_s,
        failsafe.stamp_s,
        COMMAND_TIMEOUT_S + 0.1,
        resumed.stamp_s,
        tracking.stamp_s
    );
    assert!(
        hover_after_s <= COMMAND_TIMEOUT_S + 0.1,
        "hover {hover_after_s} s after the last command"
    );
    assert!(
        (cut_s..rejoin_s).contains(&failsafe.stamp_s) && resumed.stamp_s > cut_s + 1.0,
        "the failsafe episode is the partition's"
    );
    assert!(
        recovery_s <= 2.0 && tracking.stamp_s - rejoin_s <= 2.0,
        "tracking resumed {recovery_s} s after reconnection (first tracking command {} s)",
        tracking.stamp_s
    );
}

/// For a vehicle that did not end at its goal: its last 12 s, each second (where it was, what
/// it was told, how its controller fared), so a failure says how it ended.
fn print_last_seconds(log: &hexa_log::Log) {
    let Some(end) = log.true_state.last().map(|s| s.stamp_s) else {
        return;
    };
    for k in (0..=12).rev() {
        let t = end - k as f64;
        let at = |stamp: f64| stamp >= t - 1e-6;
        let (Some(x), Some(c), Some(m)) = (
            log.true_state.iter().find(|s| at(s.stamp_s)),
            log.command.iter().find(|c| at(c.stamp_s)),
            log.telemetry.iter().find(|m| at(m.stamp_s)),
        ) else {
            continue;
        };
        eprintln!(
            "figure   t = {:6.2} s  at ({:+.3}, {:+.3}, {:+.3}) moving ({:+.3}, {:+.3}, {:+.3})  command ({:+.3}, {:+.3}, {:+.3})  outcome {} sqp {} solve {:.2} ms margin {:.3} m degraded {}",
            x.stamp_s,
            x.x[0],
            x.x[1],
            x.x[2],
            x.x[4],
            x.x[5],
            x.x[6],
            c.u[0],
            c.u[1],
            c.u[2],
            m.outcome,
            m.sqp_iterations,
            m.solve_time_s * 1e3,
            m.margin_m,
            m.degraded
        );
    }
}

fn fleet_compose_flies_the_swap_through_a_router_and_a_controller_crash_and_no_vehicle_speaks_for_another()
 {
    if !docker_ready() {
        return;
    }
    let ids = ["uav0", "uav1", "uav2", "uav3"];
    let mut d = Deployment::new("fleet", "compose.fleet.yaml", None);
    d.make_certs_for(&["ground", "uav0", "uav1", "uav2", "uav3"]);
    d.up();
    // uav1's certificate speaking for uav0: the router drops it; speaking for itself, the
    // same burst gets through (the check can fail). Its controller does not read states
    // from Zenoh, so the burst on its own key changes nothing in the flight.
    for vehicle in ["uav0", "uav1"] {
        let argv = burst_argv("state", vehicle, "/etc/hexa/zenoh/client.json5");
        let argv: Vec<&str> = argv.iter().map(String::as_str).collect();
        let burst = d.docker_run("uav1", &d.certs().join("uav1"), &argv);
        assert!(
            burst.status.success(),
            "uav1's burst as {vehicle} ran: {}",
            String::from_utf8_lossy(&burst.stderr)
        );
    }
    // The router crashes mid-swap and Docker restarts it. Each vehicle's loop is onboard, so
    // its commands go on, but it hears no other vehicle: after 1 s of silence from all of them
    // its controller stops commanding and its plant's failsafe stops it, until they are heard
    // again.
    let router_killed = d.crash("router");
    let router_back = d.wait_restarted("router", 1, Duration::from_secs(60));
    // Once the fleet flies again, uav2's controller crashes inside its container: the
    // vehicle's supervisor (`hexa vehicle`) starts it again, the new process joins the flight
    // where the vehicle stopped, and the others pass uav2 by its stale plan meanwhile.
    std::thread::sleep(Duration::from_secs(4));
    let scenario_path = "/etc/hexa/scenarios/swap-4.toml";
    let controller = hexa_tests::stack::pid_with_args(&["controller", "uav2", scenario_path])
        .expect("uav2's controller process (seen from the host)");
    let controller_killed = now_ns();
    let _ = Command::new("kill")
        .args(["-KILL", &controller.to_string()])
        .status();
    for v in ids {
        let exit = d.wait_exit(v, Duration::from_secs(300));
        assert_eq!(exit, 0, "{v}'s container exit code");
    }
    d.down_after_crashes(3 + ids.len(), &["router"]);
    let printed = std::fs::read_to_string(d.dir.join("compose.log")).expect("the compose log");
    // A line of `v`'s container: compose prefixes `uav0_1 |` (v1) or `…-uav0-1 |` (v2).
    let is_of = |l: &str, v: &str| {
        let head = l.split('|').next().unwrap_or("").trim();
        head.starts_with(&format!("{v}_"))
            || head.contains(&format!("_{v}_"))
            || head.contains(&format!("-{v}-"))
            || head.starts_with(&format!("{v}-"))
    };
    let of = |v: &str, text: &str| {
        printed
            .lines()
            .filter(|l| is_of(l, v) && l.contains(text))
            .count()
    };
    for line in printed
        .lines()
        .filter(|l| is_of(l, "uav2") && (l.contains("hexa vehicle:") || l.contains("reference:")))
    {
        eprintln!("figure fleet compose uav2: {}", line.trim());
    }
    // The router's audit trail names the refused burst at the shipped log level.
    for line in printed
        .lines()
        .filter(|l| is_of(l, "router") && l.contains("audit:"))
    {
        eprintln!("figure fleet compose router: {}", line.trim());
    }
    assert_eq!(
        of(
            "router",
            "audit: denied: uav1 Put (ingress) on hexa/uav0/state"
        ),
        1,
        "the router's audit trail names uav1's put on uav0's state, once"
    );
    assert_eq!(
        of("router", "audit: denied: ground"),
        0,
        "nothing the ground does is denied"
    );
    assert_eq!(
        of("uav2", "hexa vehicle: controller exited"),
        1,
        "uav2's supervisor saw its controller die once"
    );
    for v in ids {
        assert_eq!(
            of(v, "did not stop cleanly"),
            0,
            "{v}'s services stopped cleanly at the end of the flight"
        );
        assert_eq!(of(v, "ready: vehicle"), 1, "{v} flew once");
    }
    assert!(
        of("uav2", "reference: joined the flight") >= 1,
        "uav2's restarted controller joined the flight where the vehicle was"
    );
    for v in ids {
        let (cut, heard) = (
            of(v, "no plan from any other vehicle"),
            of(v, "planning resumes"),
        );
        let (hovered, again) = (
            of(v, "failsafe: hover from"),
            of(v, "failsafe: commands again"),
        );
        eprintln!(
            "figure fleet compose router crash, {v}: controller cut off {cut}×, heard the others again {heard}×; plant failsafe {hovered}×, commands again {again}×"
        );
        for line in printed.lines().filter(|l| {
            is_of(l, v) && (l.contains("planning resumes") || l.contains("no plan from any other"))
        }) {
            eprintln!("figure fleet compose {v}: {}", line.trim());
        }
        assert!(
            cut >= 1 && heard >= 1 && hovered >= 1 && again >= 1,
            "{v} stopped while the router was down and flew on after"
        );
    }
    let scenario = hexa_scenario::Scenario::load(
        &hexa_tests::stack::root().join("deploy/scenarios/swap-4.toml"),
    )
    .expect("scenario");
    let logs = hexa_log::read_run_logs_by_vehicle(&d.log("fleet.mcap")).expect("the fleet's log");
    // The separation from each vehicle's own log: the ground's misses what was flown while
    // the router was down.
    let onboard: std::collections::BTreeMap<String, hexa_log::Log> = ids
        .iter()
        .map(|v| {
            let mut by_vehicle = hexa_log::read_run_logs_by_vehicle(&d.log(&format!("{v}.mcap")))
                .unwrap_or_else(|e| panic!("{v}'s onboard log: {e}"));
            let own = by_vehicle
                .remove(*v)
                .unwrap_or_else(|| panic!("{v}'s onboard log holds its topics"));
            (v.to_string(), own)
        })
        .collect();
    let result = hexa_report::fleet_from_logs(
        &scenario,
        &onboard,
        hexa_report::Pairing::WallClock { speed: 1.0 },
    );
    let ground_states: usize = ids.iter().map(|v| logs[*v].true_state.len()).sum();
    let onboard_states: usize = ids.iter().map(|v| onboard[*v].true_state.len()).sum();
    eprintln!(
        "figure fleet compose logs: true states onboard {onboard_states}, on the ground {ground_states} (lost with the router)"
    );
    let sim_at = |ns: u64| {
        onboard["uav0"]
            .true_state
            .iter()
            .rfind(|s| s.wall_ns <= ns)
            .map_or(f64::NAN, |s| s.stamp_s)
    };
    eprintln!(
        "figure fleet compose router crash: killed at t = {:.2} s (uav0's clock), running again {:.2} s later; uav2's controller killed at t = {:.2} s",
        sim_at(router_killed),
        (router_back - router_killed) as f64 * 1e-9,
        sim_at(controller_killed)
    );
    eprintln!(
        "figure fleet compose: least separation {:.3} m (must keep {:.3} m), farthest from its goal {:.3} m",
        result.least_separation_m,
        result.required_separation_m,
        result
            .vehicles
            .iter()
            .map(|v| v.goal_error_m)
            .fold(0.0, f64::max)
    );
    for v in &result.vehicles {
        eprintln!(
            "figure fleet compose {}: {:.3} m from its goal at the end, rmse {:.3} m",
            v.id, v.goal_error_m, v.metrics.rmse_pos_m
        );
        if v.goal_error_m >= 0.1 {
            print_last_seconds(&onboard[&v.id]);
        }
    }
    assert_eq!(result.separation_violations, 0);
    for v in &result.vehicles {
        assert!(
            v.goal_error_m < 0.1,
            "{} at its goal: {}",
            v.id,
            v.goal_error_m
        );
        assert_eq!(v.metrics.safety_violations, 0, "{}", v.id);
        assert!(
            logs[&v.id].plan.len() > 150,
            "{}'s plans reached the ground",
            v.id
        );
    }
    let spoofed = logs["uav0"]
        .state
        .iter()
        .filter(|s| (s.x[0] - ROGUE_MARKER).abs() < 1e-9)
        .count();
    let own = logs["uav1"]
        .state
        .iter()
        .filter(|s| (s.x[0] - ROGUE_MARKER).abs() < 1e-9)
        .count();
    eprintln!(
        "figure fleet compose: uav1's certificate: {own} of 50 states as uav1 logged, {spoofed} of 50 as uav0"
    );
    assert_eq!(
        spoofed, 0,
        "states for uav0 under uav1's certificate got through"
    );
    assert!(
        own > 0,
        "uav1's own states never reached the ground: the check proves nothing"
    );
}
