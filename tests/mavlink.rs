//! The vehicle link (issue 16) against MAVLink implementations nobody here wrote, and the
//! whole stack flown through MAVLink: real processes, real UDP sockets on loopback.
//!
//! * pymavlink as the autopilot: a Python vehicle (`tests/python/pymavlink_autopilot.py`)
//!   sends a PX4 heartbeat and telemetry and records what the link sends — frame, type mask,
//!   signs, rate, nothing before arming is permitted, zero velocity then silence when the
//!   commands stop or the controller is killed;
//! * `hexa run --vehicle-link mavlink`: paper-sim through the simulated PX4, 0 violations and
//!   the lockstep run's tracking within 10 %;
//! * MAVSDK as the ground station (`tests/python/mavsdk_box.py`): a box of body velocities on
//!   the simulated PX4, each leg the commanded way in NED, and a hold once offboard stops.

use hexa_bus::{Bus, topics};
use hexa_msgs::{CommandMode, VelocityCommand};
use hexa_tests::observe::iceoryx;
use hexa_tests::python::PythonEnv;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

const PYMAVLINK: &[&str] = &["pymavlink==2.4.50"];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("repo root")
        .to_path_buf()
}

fn wall_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .expect("clock")
        .as_secs_f64()
}

/// Forward 1, left 0.5, up 0.25 m/s, counter-clockwise 0.1 rad/s: a command whose every sign
/// shows at the autopilot.
fn known_command(seq: u64, state_seq: u64) -> VelocityCommand {
    VelocityCommand {
        stamp_s: 0.0,
        wall_ns: hexa_msgs::wall_ns(),
        seq,
        state_seq,
        state_wall_ns: 0,
        u: [1.0, 0.5, 0.25, 0.1],
        mode: CommandMode::Tracking.code(),
        source: 0,
    }
}

/// The pymavlink autopilot, started; returns it and its UDP port.
fn python_vehicle(py: &PythonEnv, out: &Path, extra: &[&str]) -> (Child, u16) {
    let mut child = Command::new("python3")
        .arg(repo().join("tests/python/pymavlink_autopilot.py"))
        .arg("--out")
        .arg(out)
        .args(extra)
        .env("PYTHONPATH", py.site())
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("python3");
    let mut line = String::new();
    let stdout = child.stdout.take().expect("stdout");
    std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut line)
        .expect("the vehicle's port");
    let port = line
        .trim()
        .strip_prefix("port ")
        .and_then(|p| p.parse().ok())
        .unwrap_or_else(|| panic!("expected `port N`, got {line:?}"));
    (child, port)
}

fn records(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out).expect("the vehicle's record"))
        .expect("JSON")
}

fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

fn link(domain: &str, port: u16, extra: &[&str]) -> hexa::procs::Proc {
    let scenario = repo().join("deploy/scenarios/paper-sim.toml");
    let mut args = vec![
        "vehicle-link".to_string(),
        "--scenario".into(),
        scenario.display().to_string(),
        "--domain".into(),
        domain.into(),
        "--mavlink".into(),
        format!("udpout:127.0.0.1:{port}"),
        "--arm".into(),
        "--offboard".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let mut p = hexa_tests::spawn("vehicle-link", &args);
    p.wait_line("ready", Duration::from_secs(20))
        .expect("link ready");
    p
}

/// Signs, frame, mask, rate and the watchdog, with the test itself as the commanding source.
#[test]
fn a_pymavlink_autopilot_gets_body_velocities_in_its_frame_only_once_armed() {
    let py = PythonEnv::for_tests_with(PYMAVLINK);
    let domain = hexa_tests::unique("mavsign");
    let out = std::env::temp_dir().join(format!("{domain}.json"));
    let (mut vehicle, port) = python_vehicle(
        &py,
        &out,
        &[
            "--duration",
            "7",
            "--arm-after",
            "1.5",
            "--ned",
            "1,2,-3",
            "--vel",
            "0.5,0,0",
        ],
    );
    let started = wall_s();
    let link = link(&domain, port, &[]);
    let bus = Bus::open(&iceoryx(&domain), "test-commander").expect("bus");
    let mut commands = bus.publisher(topics::COMMAND).expect("publisher");
    let mut states = bus.subscriber(topics::STATE).expect("subscriber");
    // Forward 1, left 0.5, up 0.25 m/s, counter-clockwise 0.1 rad/s, for 4 s of the vehicle's
    // 7; then nothing, as from a dead controller.
    let mut seq = 0;
    let mut last_state = None;
    while wall_s() < started + 4.0 {
        if let Some(s) = states.try_recv().expect("recv") {
            last_state = Some(s);
        }
        commands
            .publish(&known_command(seq, last_state.map_or(0, |s| s.seq)))
            .expect("publish");
        seq += 1;
        std::thread::sleep(Duration::from_millis(100));
    }
    let stopped = wall_s();
    let status = vehicle.wait().expect("the vehicle ends");
    assert!(status.success(), "the pymavlink vehicle failed");
    link.terminate().expect("link stops");
    let r = records(&out);
    let _ = std::fs::remove_file(&out);

    // The state, in hexa's frames: NED (1, 2, −3) is ENU (2, 1, 3); yaw 0 (north) is ψ = π/2;
    // 0.5 m/s north, facing north, is 0.5 forward.
    let s = last_state.expect("states from the link");
    let want = [
        2.0,
        1.0,
        3.0,
        std::f64::consts::FRAC_PI_2,
        0.5,
        0.0,
        0.0,
        0.0,
    ];
    for (i, (got, w)) in s.x.iter().zip(want).enumerate() {
        assert!(
            (got - w).abs() < 1e-4,
            "state[{i}] = {got}, want {w}: {:?}",
            s.x
        );
    }
    let armed_at = f(&r, "armed_at");
    assert!(
        r["refused_arm"].as_u64() >= Some(1),
        "the link asked before arming was permitted: {r}"
    );
    let sps = r["setpoints"].as_array().expect("setpoints");
    assert!(sps.len() > 20, "setpoints: {}", sps.len());
    for sp in sps {
        assert!(
            sp["armed"].as_bool() == Some(true),
            "a setpoint before arming: {sp}"
        );
        assert_eq!(sp["frame"], 8, "MAV_FRAME_BODY_NED: {sp}");
        assert_eq!(sp["type_mask"], 0x05C7, "velocity and yaw rate only: {sp}");
        assert_eq!(sp["target"], serde_json::json!([1, 1]));
        assert_eq!(sp["source"], serde_json::json!([1, 191]));
    }
    // While commanded: forward → +x, left → −y (right), up → −z (down), counter-clockwise → −.
    let t_stop = stopped - started; // ≈ the vehicle's clock (both start within milliseconds)
    let flowing: Vec<_> = sps
        .iter()
        .filter(|sp| f(sp, "t") > armed_at + 0.3 && f(sp, "t") < t_stop - 0.2)
        .collect();
    assert!(!flowing.is_empty());
    for sp in &flowing {
        let v = [f(sp, "vx"), f(sp, "vy"), f(sp, "vz"), f(sp, "yaw_rate")];
        let want = [1.0, -0.5, -0.25, -0.1];
        assert!(
            v.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6),
            "setpoint {v:?}, want {want:?}"
        );
    }
    let span = f(flowing.last().expect("one"), "t") - f(flowing[0], "t");
    let rate = (flowing.len() - 1) as f64 / span;
    assert!(rate >= 15.0, "stream rate {rate:.1} Hz, asked for 20");
    // Offboard was asked for, as PX4 numbers it (main mode 6).
    assert!(
        r["commands"]
            .as_array()
            .expect("commands")
            .iter()
            .any(|c| c["command"] == 176 && c["params"][1] == 6.0),
        "no DO_SET_MODE to offboard: {r}"
    );
    // Commands stopped: zero velocity for the watchdog time (0.3 s), then silence.
    let last = f(sps.last().expect("one"), "t");
    assert!(
        last < t_stop + 0.6 + 0.4,
        "still streaming {:.2} s after the last command",
        last - t_stop
    );
    let zeros = sps
        .iter()
        .filter(|sp| f(sp, "t") > t_stop && f(sp, "vx") == 0.0 && f(sp, "vy") == 0.0)
        .count();
    assert!(zeros >= 2, "zero velocity before silence: {zeros}");
}

/// The real controller commands; killed, the link streams zero and then nothing.
#[test]
fn streaming_stops_after_the_controller_is_killed() {
    let py = PythonEnv::for_tests_with(PYMAVLINK);
    let domain = hexa_tests::unique("mavkill");
    let out = std::env::temp_dir().join(format!("{domain}.json"));
    let scenario = repo().join("deploy/scenarios/paper-sim.toml");
    let scenario = scenario.display().to_string();
    let common = |name: &str| -> Vec<String> {
        vec![
            name.to_string(),
            "--scenario".into(),
            scenario.clone(),
            "--domain".into(),
            domain.clone(),
        ]
    };
    let mut controller = hexa_tests::spawn("controller", &common("controller"));
    controller
        .wait_line("ready", Duration::from_secs(20))
        .expect("controller ready");
    let mut obstacles = hexa_tests::spawn("obstacle-gen", &common("obstacle-gen"));
    obstacles
        .wait_line("ready", Duration::from_secs(20))
        .expect("obstacle-gen ready");
    // paper-sim's initial pose (4.18, 1.88, 3.97, ψ 1.05) in NED.
    let (mut vehicle, port) = python_vehicle(
        &py,
        &out,
        &[
            "--duration",
            "6",
            "--arm-after",
            "0.5",
            "--ned",
            "1.88,4.18,-3.97",
            "--vel",
            "0,0,0",
            "--yaw",
            "0.5208",
        ],
    );
    let started = wall_s();
    let link = link(&domain, port, &[]);
    let until = Instant::now() + Duration::from_secs(3);
    while Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    controller.kill().expect("kill the controller");
    let killed = wall_s() - started;
    assert!(vehicle.wait().expect("vehicle").success());
    link.terminate().expect("link");
    obstacles.terminate().expect("obstacle-gen");
    let r = records(&out);
    let _ = std::fs::remove_file(&out);
    let sps = r["setpoints"].as_array().expect("setpoints");
    let moving = sps
        .iter()
        .filter(|sp| {
            f(sp, "t") < killed
                && (f(sp, "vx").abs() + f(sp, "vy").abs() + f(sp, "vz").abs()) > 1e-6
        })
        .count();
    assert!(
        moving > 10,
        "the controller's commands reached the vehicle: {moving}"
    );
    let last = f(sps.last().expect("setpoints"), "t");
    assert!(
        last < killed + 0.6 + 0.4,
        "setpoints {:.2} s after the controller died",
        last - killed
    );
    assert!(f(&r, "armed_at") <= sps.iter().map(|sp| f(sp, "t")).fold(f64::MAX, f64::min));
}

/// paper-sim through the simulated PX4: 0 violations, tracking within 10 % of lockstep.
#[test]
fn paper_sim_flies_through_mavlink_as_well_as_in_lockstep() {
    let dir = std::env::temp_dir().join(hexa_tests::unique("mavrun"));
    let json = dir.join("metrics.json");
    let scenario = repo().join("deploy/scenarios/paper-sim.toml");
    let out = Command::new(hexa_tests::hexa_exe())
        .arg("run")
        .arg(&scenario)
        .args([
            "--vehicle-link",
            "mavlink",
            "--quiet",
            "--no-report",
            "--out",
        ])
        .arg(&dir)
        .arg("--json")
        .arg(&json)
        .output()
        .expect("hexa run");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "hexa run --vehicle-link mavlink:\n{stderr}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("metrics")).expect("JSON");
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(m["safety_violations"], 0, "{m}");
    let rmse = m["rmse_pos_m"].as_f64().expect("rmse");
    // The lockstep run of the same scenario.
    let sim_json = std::env::temp_dir().join(format!("{}.json", hexa_tests::unique("mavsim")));
    let sim = Command::new(hexa_tests::hexa_exe())
        .arg("sim")
        .arg(&scenario)
        .arg("--json")
        .arg(&sim_json)
        .output()
        .expect("hexa sim");
    assert!(sim.status.success());
    let lockstep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sim_json).expect("sim metrics"))
            .expect("JSON");
    let _ = std::fs::remove_file(&sim_json);
    let lockstep = lockstep["rmse_pos_m"].as_f64().expect("rmse");
    assert!(
        rmse <= 1.10 * lockstep,
        "rmse {rmse:.4} m through MAVLink against {lockstep:.4} m in lockstep"
    );
    assert!(
        stderr.contains("control-loop latency through MAVLink"),
        "the plant's latency line:\n{stderr}"
    );
}

/// `plant-sim --mavlink udpin:127.0.0.1:0` (the simulated PX4) on `domain`, and its UDP port.
fn simulated_px4(domain: &str, extra: &[&str]) -> (hexa::procs::Proc, u16) {
    let scenario = repo().join("deploy/scenarios/paper-sim.toml");
    let mut args = vec![
        "plant-sim".to_string(),
        "--scenario".into(),
        scenario.display().to_string(),
        "--domain".into(),
        domain.into(),
        "--mavlink".into(),
        "udpin:127.0.0.1:0".into(),
        "--linger-s".into(),
        "0".into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let mut p = hexa_tests::spawn("plant-sim", &args);
    let ready = p
        .wait_line("ready", Duration::from_secs(20))
        .expect("plant ready");
    let addr = hexa::launch::local_address(&ready).expect("the plant's address");
    let port = addr
        .rsplit(':')
        .next()
        .and_then(|p| p.parse().ok())
        .expect("port");
    (p, port)
}

fn service(name: &str, domain: &str) -> hexa::procs::Proc {
    let scenario = repo().join("deploy/scenarios/paper-sim.toml");
    let args = vec![
        name.to_string(),
        "--scenario".into(),
        scenario.display().to_string(),
        "--domain".into(),
        domain.into(),
    ];
    let mut p = hexa_tests::spawn(name, &args);
    p.wait_line("ready", Duration::from_secs(20))
        .expect("ready");
    p
}

/// The link killed: the simulated PX4 holds within `COM_OF_LOSS_T` and stays where it was.
/// The autopilot killed: the link reports degraded health and publishes no more states, and
/// the controller, without states, reports degraded health.
#[test]
fn losing_either_end_gives_the_defined_safe_behaviour() {
    use hexa_msgs::{HealthState, ServiceKind};
    let domain = hexa_tests::unique("mavloss");
    let observer = hexa_tests::observe::Observer::start(iceoryx(&domain), "observer");
    let controller = service("controller", &domain);
    let obstacles = service("obstacle-gen", &domain);
    let (plant, port) = simulated_px4(&domain, &[]);
    let link = link(&domain, port, &[]);
    // Offboard: the plant reports Ok.
    observer.wait_for("the plant in offboard", Duration::from_secs(20), |s| {
        s.first_health(ServiceKind::PlantSim, HealthState::Ok, 0)
            .map(|_| ())
    });
    observer.wait_sim(observer.snapshot().now_s() + 2.0, Duration::from_secs(10));
    let killed_s = observer.snapshot().now_s();
    let killed_ns = hexa_msgs::wall_ns();
    link.kill().expect("kill the link");
    let hold = observer.wait_for("the plant's hold", Duration::from_secs(10), |s| {
        s.first_health(ServiceKind::PlantSim, HealthState::Failsafe, killed_ns)
            .copied()
    });
    assert!(
        hold.stamp_s - killed_s <= 1.0 + 0.25,
        "hold {:.2} s after the link died (COM_OF_LOSS_T 1 s)",
        hold.stamp_s - killed_s
    );
    let at_hold = observer.wait_for("a state at the hold", Duration::from_secs(5), |s| {
        s.true_state
            .iter()
            .find(|x| x.stamp_s >= hold.stamp_s)
            .copied()
    });
    observer.wait_sim(hold.stamp_s + 4.0, Duration::from_secs(10));
    let later = *observer.snapshot().true_state.last().expect("states");
    let drift = ((later.x[0] - at_hold.x[0]).powi(2)
        + (later.x[1] - at_hold.x[1]).powi(2)
        + (later.x[2] - at_hold.x[2]).powi(2))
    .sqrt();
    assert!(drift < 0.5, "held within {drift:.3} m of where it stopped");

    // The other way round, with a fresh link: kill the autopilot.
    let link = self::link(&domain, port, &[]);
    observer.wait_for(
        "the new link hears the autopilot",
        Duration::from_secs(10),
        |s| {
            s.first_health(ServiceKind::VehicleLink, HealthState::Ok, killed_ns)
                .map(|_| ())
        },
    );
    let dead_ns = hexa_msgs::wall_ns();
    plant.kill().expect("kill the autopilot");
    let degraded = observer.wait_for("the link degraded", Duration::from_secs(10), |s| {
        s.first_health(ServiceKind::VehicleLink, HealthState::Degraded, dead_ns)
            .copied()
    });
    let after_s = (degraded.wall_ns - dead_ns) as f64 * 1e-9;
    assert!(
        after_s < 1.5 + 1.2,
        "degraded {after_s:.2} s after the autopilot died"
    );
    // The controller, without states, reports degraded health and commands nothing.
    observer.wait_for("the controller degraded", Duration::from_secs(10), |s| {
        s.first_health(ServiceKind::Controller, HealthState::Degraded, dead_ns)
            .map(|_| ())
    });
    let states_then = observer.snapshot().state.len();
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(
        observer.snapshot().state.len(),
        states_then,
        "no states without an autopilot"
    );
    link.terminate().expect("link");
    controller.terminate().expect("controller");
    obstacles.terminate().expect("obstacle-gen");
    observer.finish();
}

/// With signing on, unsigned frames move nothing; bad CRC, MAVLink 1, truncated frames, NaN
/// setpoints and frames to another system are counted and dropped, and the plant runs on.
#[test]
fn bad_frames_are_counted_and_an_unsigned_injector_moves_nothing() {
    use hexa_mavlink::dialect::{MavMessage, MavResult};
    use hexa_mavlink::frames::FrdVelocity;
    use hexa_mavlink::messages::{arm, body_velocity_setpoint, set_mode};
    use hexa_mavlink::{Firmware, FlightMode, LinkConfig, SigningKey};
    use hexa_msgs::ServiceKind;
    let domain = hexa_tests::unique("mavsign");
    let key_file = std::env::temp_dir().join(format!("{domain}.key"));
    let key = "0123456789abcdef".repeat(4);
    std::fs::write(&key_file, format!("{key}\n")).expect("key file");
    let observer = hexa_tests::observe::Observer::start(iceoryx(&domain), "observer");
    let key_arg = key_file.display().to_string();
    let (mut plant, port) = simulated_px4(&domain, &["--signing-key", &key_arg]);
    let endpoint: hexa_mavlink::Endpoint = format!("udpout:127.0.0.1:{port}")
        .parse()
        .expect("endpoint");
    let open = |signing: Option<SigningKey>| {
        hexa_mavlink::open(&LinkConfig {
            endpoint: endpoint.clone(),
            system_id: 255,
            component_id: 190,
            signing,
        })
        .expect("injector")
    };
    let (good, good_rx) = open(Some(SigningKey::load(&key_file).expect("key")));
    let good_rx = good_rx.spawn().expect("rx");
    let (bad, _bad_rx) = open(None);
    let to = (1, 1);
    let sp = |vx: f64| {
        body_velocity_setpoint(
            to,
            Firmware::Px4,
            0,
            &FrdVelocity {
                velocity: forward(vx),
                yaw_rate: 0.0,
            },
        )
    };
    // The signed ground arms, streams zero and enters offboard; its commands are acknowledged
    // with signed frames it verifies.
    good.send(&arm(to, true)).expect("send");
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut accepted = false;
    while Instant::now() < deadline && !accepted {
        if let Some(f) = good_rx.recv_timeout(Duration::from_millis(50)).expect("rx")
            && let MavMessage::COMMAND_ACK(a) = f.message
        {
            accepted = a.result == MavResult::MAV_RESULT_ACCEPTED;
        }
    }
    assert!(accepted, "the signed arm command was not accepted");
    for _ in 0..10 {
        good.send(&sp(0.0)).expect("send");
        std::thread::sleep(Duration::from_millis(50));
    }
    good.send(&set_mode(to, Firmware::Px4, FlightMode::Offboard).expect("px4"))
        .expect("send");
    std::thread::sleep(Duration::from_millis(100));
    let start = *observer
        .snapshot()
        .true_state
        .last()
        .expect("the plant runs");
    // Now only the unsigned injector speaks: 5 m/s forward for 2.5 s, with garbage between.
    let good_frame = hexa_mavlink::encode(Default::default(), &sp(5.0), None);
    let mut v1 = Vec::new();
    mavlink_v1(&mut v1);
    let until = Instant::now() + Duration::from_millis(2500);
    while Instant::now() < until {
        bad.send(&sp(5.0)).expect("send");
        let mut crc = good_frame.clone();
        let n = crc.len();
        crc[n - 2] ^= 0x55;
        bad.send_raw(&crc).expect("send");
        bad.send_raw(&good_frame[..good_frame.len() / 2])
            .expect("send");
        bad.send_raw(&v1).expect("send");
        std::thread::sleep(Duration::from_millis(50));
    }
    // Signed but refused: NaN, and a setpoint for another system.
    good.send(&sp(f64::NAN)).expect("send");
    good.send(&body_velocity_setpoint(
        (2, 1),
        Firmware::Px4,
        0,
        &FrdVelocity {
            velocity: forward(5.0),
            yaw_rate: 0.0,
        },
    ))
    .expect("send");
    std::thread::sleep(Duration::from_millis(1500));
    let end = *observer.snapshot().true_state.last().expect("states");
    let moved = ((end.x[0] - start.x[0]).powi(2) + (end.x[1] - start.x[1]).powi(2)).sqrt();
    assert!(
        moved < 0.3,
        "the unsigned injector moved the vehicle {moved:.2} m"
    );
    let malformed = observer.wait_for("the plant's counts", Duration::from_secs(5), |s| {
        s.health_of(ServiceKind::PlantSim)
            .last()
            .map(|h| h.malformed)
            .filter(|&m| m >= 4 * 40)
    });
    assert!(
        plant.try_wait().expect("wait").is_none(),
        "the plant survived"
    );
    plant.terminate().expect("plant");
    let _ = std::fs::remove_file(&key_file);
    observer.finish();
    assert!(malformed >= 160, "malformed {malformed}");
}

fn forward(vx: f64) -> hexa_mavlink::frames::Vector3<f64> {
    hexa_mavlink::frames::Vector3::new(vx, 0.0, 0.0)
}

/// A MAVLink 1 heartbeat.
fn mavlink_v1(out: &mut Vec<u8>) {
    let hb = hexa_mavlink::dialect::MavMessage::HEARTBEAT(Default::default());
    hexa_mavlink::encode_v1(out, &hb);
}

const MAVSDK: &[&str] = &["mavsdk==4.1.0"];

/// MAVSDK (the official C++ library, through its v4 Python binding) as the ground station of
/// the simulated PX4: `tests/python/mavsdk_box.py` waits for its health, arms, starts offboard,
/// flies a box with body velocities (forward, right, back, left, 1 m/s for 3 s each, from rest),
/// stops offboard and watches the hold. Every leg moves the vehicle the commanded way in NED,
/// body axes rotated by the yaw MAVSDK reads, and the hold stays put.
#[test]
fn mavsdk_flies_a_box_on_the_simulated_px4_and_it_holds_when_offboard_stops() {
    use std::io::BufRead;
    let py = PythonEnv::for_tests_with(MAVSDK);
    let domain = hexa_tests::unique("mavsdkbox");
    let out = std::env::temp_dir().join(format!("{domain}.json"));
    let _ = std::fs::remove_file(&out);
    // MAVSDK listens (udpin) on a port it picks; the plant sends to it (udpout).
    let mut ground = Command::new("python3")
        .arg(repo().join("tests/python/mavsdk_box.py"))
        .arg("--out")
        .arg(&out)
        .args(["--timeout", "120"])
        .env("PYTHONPATH", py.site())
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("python3");
    let mut line = String::new();
    std::io::BufReader::new(ground.stdout.take().expect("stdout"))
        .read_line(&mut line)
        .expect("MAVSDK's port");
    let Some(port) = line
        .trim()
        .strip_prefix("port ")
        .and_then(|p| p.parse::<u16>().ok())
    else {
        let _ = ground.kill();
        panic!("expected `port N` from mavsdk_box.py, got {line:?}");
    };
    let scenario = repo().join("deploy/scenarios/paper-sim.toml");
    let args = vec![
        "plant-sim".to_string(),
        "--scenario".into(),
        scenario.display().to_string(),
        "--domain".into(),
        domain.clone(),
        "--mavlink".into(),
        format!("udpout:127.0.0.1:{port}"),
        "--linger-s".into(),
        "0".into(),
    ];
    let mut plant = hexa_tests::spawn("plant-sim", &args);
    plant
        .wait_line("ready", Duration::from_secs(20))
        .expect("plant ready");
    // The script bounds itself (--timeout 120); this bounds the test should it not.
    let deadline = Instant::now() + Duration::from_secs(150);
    let status = loop {
        if let Some(s) = ground.try_wait().expect("wait for mavsdk_box.py") {
            break s;
        }
        if Instant::now() > deadline {
            let _ = ground.kill();
            panic!("mavsdk_box.py still running after 150 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(
        plant.try_wait().expect("plant").is_none(),
        "the simulated PX4 died during the flight"
    );
    plant.terminate().expect("plant stops");
    let text = std::fs::read_to_string(&out).unwrap_or_default();
    let _ = std::fs::remove_file(&out);
    assert!(
        status.success(),
        "mavsdk_box.py failed ({status}); its record: {text}"
    );
    let r: serde_json::Value = serde_json::from_str(&text).expect("the record is JSON");
    assert_eq!(r["ok"], true, "{r}");
    assert_eq!(r["autopilot"]["autopilot"], "PX4", "{}", r["autopilot"]);
    for k in [
        "is_local_position_ok",
        "is_armable",
        "is_home_position_ok",
        "is_global_position_ok",
    ] {
        assert_eq!(r["health"][k], true, "health {k}: {}", r["health"]);
    }

    // Positions throughout: LOCAL_POSITION_NED at the control period (10 Hz).
    let positions = r["positions"].as_array().expect("positions");
    let first_t = positions[0][0].as_f64().expect("t");
    let last_t = positions.last().expect("positions")[0].as_f64().expect("t");
    let rate = (positions.len() - 1) as f64 / (last_t - first_t);
    assert!(rate > 8.0, "position_velocity_ned at {rate:.1} Hz");

    // The scenario starts at ψ = 1.05 rad (ENU, from east): MAVLink's yaw from north is
    // 90° − 60.16° = 29.84°.
    let yaw0_deg = 90.0 - 1.05f64.to_degrees();
    let leg_s = f(&r, "leg_s");
    let legs = r["legs"].as_array().expect("legs");
    assert_eq!(legs.len(), 4, "{r}");
    eprintln!("MAVSDK box on the simulated PX4 (displacements in NED over each {leg_s} s leg):");
    for leg in legs {
        let name = leg["name"].as_str().expect("name");
        let yaw_deg = f(leg, "yaw_mean_deg");
        assert!(
            (yaw_deg - yaw0_deg).abs() < 5.0,
            "{name}: yaw {yaw_deg:.1}°, the vehicle's is {yaw0_deg:.2}°"
        );
        // Body forward and right in NED at this yaw.
        let (s, c) = yaw_deg.to_radians().sin_cos();
        let (fwd, right) = (f(leg, "forward_m_s"), f(leg, "right_m_s"));
        let cmd = [fwd * c - right * s, fwd * s + right * c];
        let speed = cmd[0].hypot(cmd[1]);
        let u = [cmd[0] / speed, cmd[1] / speed];
        let p = |k: &str, i: usize| leg[k][i].as_f64().unwrap_or_else(|| panic!("{k} {leg}"));
        let d = [
            p("end_ned", 0) - p("start_ned", 0),
            p("end_ned", 1) - p("start_ned", 1),
            p("end_ned", 2) - p("start_ned", 2),
        ];
        let along = d[0] * u[0] + d[1] * u[1];
        let across = (d[1] * u[0] - d[0] * u[1]).abs();
        let commanded = speed * leg_s;
        let coast = [
            p("settled_ned", 0) - p("start_ned", 0),
            p("settled_ned", 1) - p("start_ned", 1),
        ];
        eprintln!(
            "  {name:>7}: N {:+.2} E {:+.2} D {:+.2} m — along {along:.2} m ({:.0} % of {commanded:.1}), across {across:.2} m ({:.0} %); once still: along {:.2} m, across {:.2} m; yaw {yaw_deg:.1}°",
            d[0],
            d[1],
            d[2],
            100.0 * along / commanded,
            100.0 * across / commanded,
            coast[0] * u[0] + coast[1] * u[1],
            (coast[1] * u[0] - coast[0] * u[1]).abs(),
        );
        assert!(
            along > 0.6 * commanded,
            "{name}: {along:.2} m along the commanded direction, want > 60 % of {commanded:.1} m: {leg}"
        );
        assert!(
            across < 0.4 * commanded,
            "{name}: {across:.2} m across the commanded direction, want < 40 % of {commanded:.1} m: {leg}"
        );
        assert!(d[2].abs() < 0.3, "{name}: climbed or sank {:.2} m", d[2]);
    }

    // Offboard stopped: HOLD, and the vehicle stays where it was.
    // From the call: HOLD may be reported before `stop()` returns.
    let stopped = f(&r, "offboard_stop_called_at");
    let modes: Vec<(f64, &str)> = r["flight_modes"]
        .as_array()
        .expect("flight modes")
        .iter()
        .map(|m| (m[0].as_f64().expect("t"), m[1].as_str().expect("mode")))
        .collect();
    assert!(
        modes.iter().any(|&(t, m)| m == "OFFBOARD" && t < stopped),
        "never in offboard: {modes:?}"
    );
    let after: Vec<_> = modes.iter().filter(|(t, _)| *t >= stopped).collect();
    assert_eq!(
        after.iter().map(|(_, m)| *m).collect::<Vec<_>>(),
        ["HOLD"],
        "modes after offboard stopped: {modes:?}"
    );
    let (hold_at, hold_until) = (f(&r, "hold_at"), f(&r, "hold_until"));
    assert!(
        hold_until - hold_at >= 1.9,
        "held {:.2} s",
        hold_until - hold_at
    );
    let window: Vec<[f64; 3]> = positions
        .iter()
        .filter_map(|p| {
            let q = [
                p[0].as_f64()?,
                p[1].as_f64()?,
                p[2].as_f64()?,
                p[3].as_f64()?,
            ];
            (q[0] >= hold_at && q[0] <= hold_until).then_some([q[1], q[2], q[3]])
        })
        .collect();
    assert!(window.len() >= 15, "{} positions in the hold", window.len());
    let drift = window
        .iter()
        .map(|q| {
            ((q[0] - window[0][0]).powi(2)
                + (q[1] - window[0][1]).powi(2)
                + (q[2] - window[0][2]).powi(2))
            .sqrt()
        })
        .fold(0.0, f64::max);
    eprintln!(
        "  hold: {:.1} s after offboard stopped, drift {drift:.3} m over {:.1} s ({} positions)",
        hold_at - stopped,
        hold_until - hold_at,
        window.len()
    );
    assert!(
        drift < 0.5,
        "drifted {drift:.3} m in the hold (positions from the telemetry, noise ±0.05 m)"
    );
}

/// Signing on both ends: a link with the wrong key never hears the autopilot and arms nothing;
/// with the right key it hears it and arms it.
#[test]
fn with_signing_only_a_link_holding_the_key_reaches_the_vehicle() {
    use hexa_msgs::{HealthState, ServiceKind};
    let domain = hexa_tests::unique("mavkeys");
    let dir = std::env::temp_dir();
    let key = dir.join(format!("{domain}-right.key"));
    let wrong = dir.join(format!("{domain}-wrong.key"));
    std::fs::write(&key, "00112233445566778899aabbccddeeff".repeat(2)).expect("key");
    std::fs::write(&wrong, "ffeeddccbbaa99887766554433221100".repeat(2)).expect("key");
    let (key_arg, wrong_arg) = (key.display().to_string(), wrong.display().to_string());
    let observer = hexa_tests::observe::Observer::start(iceoryx(&domain), "observer");
    let (plant, port) = simulated_px4(&domain, &["--signing-key", &key_arg]);
    let impostor = link(&domain, port, &["--signing-key", &wrong_arg]);
    std::thread::sleep(Duration::from_secs(3));
    let seen = observer.snapshot();
    assert!(
        seen.health_of(ServiceKind::VehicleLink)
            .all(|h| h.state().is_ok_and(|s| s == HealthState::Starting)),
        "the wrong key heard the autopilot"
    );
    assert!(
        seen.health_of(ServiceKind::PlantSim)
            .all(|h| h.vehicle_armed == 0),
        "the wrong key armed the vehicle"
    );
    impostor.terminate().expect("link");
    let since = hexa_msgs::wall_ns();
    let owner = link(&domain, port, &["--signing-key", &key_arg]);
    observer.wait_for("armed by the right key", Duration::from_secs(15), |s| {
        s.health_of(ServiceKind::PlantSim)
            .find(|h| h.wall_ns > since && h.vehicle_armed == 1)
            .map(|_| ())
    });
    observer.wait_for(
        "the right key hears the autopilot",
        Duration::from_secs(5),
        |s| {
            s.first_health(ServiceKind::VehicleLink, HealthState::Ok, since)
                .map(|_| ())
        },
    );
    owner.terminate().expect("link");
    plant.terminate().expect("plant");
    observer.finish();
    let _ = std::fs::remove_file(&key);
    let _ = std::fs::remove_file(&wrong);
}

/// `--arm --takeoff 2`: the simulated PX4 climbs 2 m above where it was armed and holds there.
#[test]
fn take_off_climbs_to_the_asked_height_and_holds() {
    use hexa_msgs::{ServiceKind, VehicleMode};
    let domain = hexa_tests::unique("mavtakeoff");
    let observer = hexa_tests::observe::Observer::start(iceoryx(&domain), "observer");
    let (plant, port) = simulated_px4(&domain, &[]);
    let start_z = observer.wait_for("the plant's first state", Duration::from_secs(10), |s| {
        s.true_state.first().map(|x| x.x[2])
    });
    let link = hexa_tests::spawn(
        "vehicle-link",
        &[
            "vehicle-link".to_string(),
            "--scenario".into(),
            repo()
                .join("deploy/scenarios/paper-sim.toml")
                .display()
                .to_string(),
            "--domain".into(),
            domain.clone(),
            "--mavlink".into(),
            format!("udpout:127.0.0.1:{port}"),
            "--arm".into(),
            "--takeoff".into(),
            "2".into(),
        ],
    );
    let held = observer.wait_for("hold after the take-off", Duration::from_secs(30), |s| {
        let took_off = s
            .health_of(ServiceKind::PlantSim)
            .any(|h| h.vehicle_mode == VehicleMode::Takeoff.code());
        let hold = s
            .health_of(ServiceKind::PlantSim)
            .filter(|h| h.vehicle_mode == VehicleMode::Hold.code())
            .last()
            .copied();
        hold.filter(|_| took_off && s.true_state.last().is_some_and(|x| x.x[2] > start_z + 1.8))
    });
    observer.wait_sim(held.stamp_s + 3.0, Duration::from_secs(10));
    let z = observer.snapshot().true_state.last().expect("states").x[2];
    assert!(
        (z - (start_z + 2.0)).abs() < 0.25,
        "holding at {z:.2} m, asked for {:.2} m",
        start_z + 2.0
    );
    link.terminate().expect("link");
    plant.terminate().expect("plant");
    observer.finish();
}

/// An autopilot that sends `ODOMETRY` (local NED pose, body-FRD velocity) instead of
/// `LOCAL_POSITION_NED` and `ATTITUDE` gives the same hexa state.
#[test]
fn odometry_from_a_pymavlink_autopilot_becomes_the_same_state() {
    let py = PythonEnv::for_tests_with(PYMAVLINK);
    let domain = hexa_tests::unique("mavodom");
    let out = std::env::temp_dir().join(format!("{domain}.json"));
    // Facing east (yaw π/2 from north), 0.5 m/s forward, turning at 0.2 rad/s about down.
    let (mut vehicle, port) = python_vehicle(
        &py,
        &out,
        &[
            "--duration",
            "3",
            "--odometry",
            "--ned",
            "1,2,-3",
            "--vel",
            "0.5,0,0",
            "--yaw",
            "1.5707963",
            "--yawspeed",
            "0.2",
        ],
    );
    let bus = Bus::open(&iceoryx(&domain), "test-odometry").expect("bus");
    let mut states = bus.subscriber(topics::STATE).expect("subscriber");
    let link = link(&domain, port, &[]);
    let s = states
        .recv_timeout(Duration::from_secs(5))
        .expect("recv")
        .expect("a state from ODOMETRY");
    assert!(vehicle.wait().expect("vehicle").success());
    link.terminate().expect("link");
    let _ = std::fs::remove_file(&out);
    // ENU (2, 1, 3), facing east is ψ = 0, 0.5 forward, counter-clockwise rate −0.2.
    let want = [2.0, 1.0, 3.0, 0.0, 0.5, 0.0, 0.0, -0.2];
    for (i, (got, w)) in s.x.iter().zip(want).enumerate() {
        assert!(
            (got - w).abs() < 1e-4,
            "state[{i}] = {got}, want {w}: {:?}",
            s.x
        );
    }
}

/// Announced as ArduPilot, the vehicle gets its conventions: velocities in
/// `MAV_FRAME_BODY_OFFSET_NED` and GUIDED (custom mode 4) for offboard.
#[test]
fn an_ardupilot_vehicle_gets_guided_mode_and_its_body_frame() {
    let py = PythonEnv::for_tests_with(PYMAVLINK);
    let domain = hexa_tests::unique("mavapm");
    let out = std::env::temp_dir().join(format!("{domain}.json"));
    let (mut vehicle, port) = python_vehicle(
        &py,
        &out,
        &[
            "--duration",
            "4",
            "--arm-after",
            "0",
            "--firmware",
            "ardupilot",
        ],
    );
    let started = wall_s();
    let link = link(&domain, port, &[]);
    let bus = Bus::open(&iceoryx(&domain), "test-commander").expect("bus");
    let mut commands = bus.publisher(topics::COMMAND).expect("publisher");
    let mut seq = 0;
    while wall_s() < started + 3.5 {
        commands.publish(&known_command(seq, 0)).expect("publish");
        seq += 1;
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(vehicle.wait().expect("vehicle").success());
    link.terminate().expect("link");
    let r = records(&out);
    let _ = std::fs::remove_file(&out);
    let sps = r["setpoints"].as_array().expect("setpoints");
    assert!(sps.len() > 10, "setpoints: {}", sps.len());
    for sp in sps {
        assert_eq!(sp["frame"], 9, "MAV_FRAME_BODY_OFFSET_NED: {sp}");
        assert_eq!(sp["type_mask"], 0x05C7);
        let zero = f(sp, "vx") == 0.0 && f(sp, "vy") == 0.0;
        assert!(zero || (f(sp, "vy") + 0.5).abs() < 1e-6, "left is −y: {sp}");
    }
    assert!(
        sps.iter().any(|sp| f(sp, "vx") == 1.0),
        "the commands arrived"
    );
    assert_eq!(r["final_mode"], 4, "GUIDED: {r}");
}

/// `hexa bench-link` on a short paper-sim: both loops flown, both latencies and the
/// difference printed (the figures themselves are the machine's; nothing is asserted of them).
#[test]
fn bench_link_flies_both_loops_and_prints_both_latencies() {
    let dir = std::env::temp_dir().join(hexa_tests::unique("benchlink"));
    std::fs::create_dir_all(&dir).expect("dir");
    let models = repo().join("deploy/models");
    let short = std::fs::read_to_string(repo().join("deploy/scenarios/paper-sim.toml"))
        .expect("paper-sim")
        .replace("duration_s = 100.0", "duration_s = 6.0")
        .replace("metrics_from_s = 20.0", "metrics_from_s = 1.0")
        .replace("\"../models/", &format!("\"{}/", models.display()));
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, short).expect("scenario");
    let out = Command::new(hexa_tests::hexa_exe())
        .args(["bench-link", "--rounds", "1", "--scenario"])
        .arg(&scenario)
        .output()
        .expect("hexa bench-link");
    let _ = std::fs::remove_dir_all(&dir);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for want in [
        "iceoryx2",
        "mavlink",
        "median p50: iceoryx2",
        "the link adds",
    ] {
        assert!(stdout.contains(want), "{want:?} missing:\n{stdout}");
    }
}
