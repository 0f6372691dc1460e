//! Bad input into real services: non-finite and out-of-range states and obstacles on iceoryx2,
//! obstacle counts above capacity, and on Zenoh keys garbage, truncated, oversized and
//! wrong-version payloads. Each is refused and counted (the subscriber's `malformed` counter in
//! the service's health, a `StateRefused` telemetry tick, an obstacle left out of the plan),
//! nothing bad reaches the plant as a command, and nothing panics: the service answers the
//! next valid message and exits 0 on SIGTERM.

use hexa_bus::{Bus, topics};
use hexa_msgs::{
    CommandMode, HealthState, Obstacle, ObstacleSet, SCHEMA_VERSION, ServiceKind, SolveOutcome,
    StateSource, VehicleState, VelocityCommand, encode, wall_ns,
};
use hexa_tests::observe::{Observer, Seen, iceoryx, zenoh_peer};
use hexa_tests::stack::paper_sim;
use hexa_tests::{Proc, free_port, hexa, unique};
use std::time::Duration;

const GUARD: Duration = Duration::from_secs(60);

/// A valid measured state near the scenario's start, stamped now.
fn state(t: f64, seq: u64) -> VehicleState {
    VehicleState::new(
        t,
        seq,
        [4.18, 1.88, 3.97, 1.05, 0.0, 0.0, 0.0, 0.0],
        StateSource::Measured,
    )
}

fn obstacle(id: u32, position: [f64; 3], radius: f64) -> Obstacle {
    Obstacle {
        id,
        reserved: 0,
        position,
        velocity: [0.0; 3],
        radius,
    }
}

fn service(name: &str, args: &[&str]) -> Proc {
    let scenario = paper_sim().display().to_string();
    let mut v = vec![name, "--scenario", &scenario, "--clock", "realtime"];
    v.extend(args);
    let mut p = hexa(name, &v);
    p.wait_line("ready", GUARD).expect("ready");
    p
}

/// The newest health of `kind`.
fn health(s: &Seen, kind: ServiceKind) -> Option<hexa_msgs::Health> {
    s.health_of(kind).last().copied()
}

/// Commands answering state `seq`.
fn answers(s: &Seen, seq: u64) -> usize {
    s.command.iter().filter(|c| c.state_seq == seq).count()
}

#[test]
fn bad_states_and_obstacles_on_shared_memory_are_refused_and_never_commanded() {
    let domain = unique("badiox");
    let obs = Observer::start(iceoryx(&domain), &unique("badioxobs"));
    let controller = service("controller", &["--domain", &domain]);
    let rogue = Bus::open(&iceoryx(&domain), &unique("badioxrogue")).expect("rogue node");
    let mut states = rogue.publisher(topics::STATE).expect("state publisher");
    let mut sets = rogue
        .publisher(topics::OBSTACLES)
        .expect("obstacle publisher");
    let mut seq = 0;
    // Waits for the controller's answer (a command or telemetry) to state `seq`.
    let answered = |seq: u64| {
        obs.wait_for(&format!("an answer to state {seq}"), GUARD, |s| {
            s.telemetry.iter().rfind(|t| t.state_seq == seq).copied()
        })
    };
    let mut send = |m: VehicleState| {
        states.publish(&m).expect("publish");
    };

    // A valid state first: it is answered with a command.
    send(state(0.0, seq));
    assert_ne!(answered(seq).outcome, SolveOutcome::StateRefused.code());
    seq += 1;

    // Non-finite values, then finite but absurd ones: refused, never commanded.
    let mut bad = Vec::new();
    for (what, k, v) in [
        ("NaN x", 0, f64::NAN),
        ("+inf z", 2, f64::INFINITY),
        ("-inf yaw rate", 7, f64::NEG_INFINITY),
        ("x = 1e300 m", 0, 1e300),
        ("z = -1e7 m", 2, -1e7),
        ("forward speed 1e6 m/s", 4, 1e6),
    ] {
        let mut m = state(0.1 * seq as f64, seq);
        m.x[k] = v;
        send(m);
        bad.push((what, seq));
        let t = answered(seq);
        assert_eq!(
            t.outcome,
            SolveOutcome::StateRefused.code(),
            "{what}: refused, not solved"
        );
        seq += 1;
    }
    let mut m = state(f64::NAN, seq);
    m.stamp_s = f64::NAN;
    send(m);
    bad.push(("NaN stamp", seq));
    let _ = answered(seq);
    seq += 1;
    // An unknown source code: malformed at the subscriber (counted, never delivered).
    let mut m = state(0.1 * seq as f64, seq);
    m.source = 99;
    send(m);
    let malformed_state_seq = seq;
    seq += 1;

    // Obstacles: NaN position and negative radius are left out of the plan; a count above the
    // capacity is malformed.
    let t = 0.1 * seq as f64;
    let set = ObstacleSet::from_slice(
        t,
        0,
        &[
            obstacle(1, [f64::NAN, 1.0, 7.0], 0.2),
            obstacle(2, [4.5, 2.0, 4.0], -1.0),
            obstacle(3, [4.5, 2.0, 4.2], f64::INFINITY),
            obstacle(4, [4.6, 2.1, 4.1], 0.2),
        ],
    )
    .expect("set");
    sets.publish(&set).expect("publish");
    let mut over = ObstacleSet::from_slice(t, 1, &[]).expect("set");
    over.count = 65;
    sets.publish(&over).expect("publish");
    send(state(t, seq));
    let with_obstacles = answered(seq);
    seq += 1;
    // And a last valid state: still answered.
    send(state(0.1 * seq as f64, seq));
    let last = answered(seq);

    // Health beats once a second: wait for one that has seen everything.
    let h = obs.wait_for("controller health with the counts", GUARD, |s| {
        health(s, ServiceKind::Controller).filter(|h| h.wall_ns > last.wall_ns)
    });
    let seen = obs.finish();
    let ok = controller.terminate().expect("terminates").success();
    let commanded_bad: Vec<_> = bad.iter().filter(|(_, q)| answers(&seen, *q) > 0).collect();
    let refused = seen.refused_ticks();
    eprintln!(
        "FIGURE bad-input-iceoryx2: {} bad states refused ({refused} StateRefused ticks), \
         commanded {}; malformed counted by the controller {} (unknown source, count 65); \
         obstacles considered with 3 invalid of 4: {}; last valid state answered: {}",
        bad.len(),
        commanded_bad.len(),
        h.malformed,
        with_obstacles.obstacles_considered,
        last.outcome != SolveOutcome::StateRefused.code(),
    );
    assert!(
        commanded_bad.is_empty(),
        "commanded on bad states: {commanded_bad:?}"
    );
    assert_eq!(answers(&seen, malformed_state_seq), 0);
    assert_eq!(refused, bad.len(), "one refusal per bad state");
    assert!(
        seen.command
            .iter()
            .all(|c| c.is_finite() && c.u.iter().all(|u| u.abs() <= 1.5)),
        "every command finite and within the input bounds"
    );
    assert_eq!(
        h.malformed, 2,
        "the unknown source and the count above capacity"
    );
    assert_eq!(
        with_obstacles.obstacles_considered, 1,
        "the three invalid obstacles are left out"
    );
    assert_ne!(last.outcome, SolveOutcome::StateRefused.code());
    assert!(
        seen.command.iter().all(|c| c.mode().is_ok()),
        "every command has a valid mode"
    );
    assert!(ok, "the controller exits 0: no panic");
}

/// Payloads no decoder accepts, each with what it is.
fn bad_payloads<T: hexa_msgs::Message>(valid: &T) -> Vec<(&'static str, Vec<u8>)> {
    let good = encode(valid);
    let mut trailing = good.clone();
    trailing.push(0);
    let mut version = good.clone();
    version[0] = version[0].wrapping_add(1);
    let mut tag = good.clone();
    tag[1] = tag[1].wrapping_add(1);
    vec![
        ("empty", Vec::new()),
        ("one byte", vec![0x01]),
        ("truncated by one", good[..good.len() - 1].to_vec()),
        ("truncated to half", good[..good.len() / 2].to_vec()),
        ("one trailing byte", trailing),
        ("1 MiB of 0xff", vec![0xff; 1 << 20]),
        ("another schema version", version),
        ("another message's tag", tag),
        ("text", b"{\"x\": [0, 0, 0]}".to_vec()),
    ]
}

/// An obstacle set of 65 on the wire (the wire form carries a length, so a peer can claim more
/// than the capacity).
fn over_capacity_set() -> Vec<u8> {
    #[derive(serde::Serialize)]
    struct Wire {
        stamp_s: f64,
        wall_ns: u64,
        seq: u64,
        obstacles: Vec<Obstacle>,
    }
    let w = Wire {
        stamp_s: 0.0,
        wall_ns: wall_ns(),
        seq: 0,
        obstacles: vec![obstacle(1, [0.0, 0.0, 7.0], 0.1); 65],
    };
    postcard::to_allocvec(&(SCHEMA_VERSION, 3u8, w)).expect("encodes")
}

fn rogue_session(endpoint: &str) -> zenoh::Session {
    use zenoh::Wait;
    let mut cfg = zenoh::Config::default();
    cfg.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]"))
        .expect("cfg");
    cfg.insert_json5("scouting/multicast/enabled", "false")
        .expect("cfg");
    zenoh::open(cfg).wait().expect("rogue session")
}

fn put(session: &zenoh::Session, key: &str, bytes: Vec<u8>) {
    use zenoh::Wait;
    session
        .put(key, bytes)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .expect("put");
}

#[test]
fn garbage_truncated_oversized_payloads_on_zenoh_keys_are_counted_and_dropped() {
    let ep = format!("tcp/127.0.0.1:{}", free_port().expect("port"));
    let controller = service("controller", &["--transport", "zenoh", "--listen", &ep]);
    let obs = Observer::start(zenoh_peer(&ep), &unique("badzobs"));
    let rogue = rogue_session(&ep);
    std::thread::sleep(Duration::from_millis(800)); // subscriptions propagate
    let mut sent = 0u64;
    for (what, bytes) in bad_payloads(&state(0.0, 0)) {
        put(&rogue, "hexa/hexa1/state", bytes);
        sent += 1;
        let _ = what;
    }
    let mut set =
        ObstacleSet::from_slice(0.0, 0, &[obstacle(1, [0.0, 0.0, 7.0], 0.1)]).expect("set");
    set.wall_ns = wall_ns();
    for (_, bytes) in bad_payloads(&set) {
        put(&rogue, "hexa/hexa1/obstacles", bytes);
        sent += 1;
    }
    put(&rogue, "hexa/hexa1/obstacles", over_capacity_set());
    sent += 1;
    // Then a valid state: answered.
    put(&rogue, "hexa/hexa1/state", encode(&state(0.0, 7)));
    let answer = obs.wait_for("the answer to the valid state", GUARD, |s| {
        s.command.iter().find(|c| c.state_seq == 7).copied()
    });
    let h = obs.wait_for("controller health with every payload counted", GUARD, |s| {
        health(s, ServiceKind::Controller).filter(|h| h.malformed >= sent && h.received >= 1)
    });
    let seen = obs.finish();
    let ok = controller.terminate().expect("terminates").success();
    eprintln!(
        "FIGURE bad-input-zenoh: {sent} bad payloads (garbage, truncated, +1 byte, 1 MiB, \
         version, tag, text, 65 obstacles) counted malformed {}; received {}; commands {} (all \
         answering the one valid state)",
        h.malformed,
        h.received,
        seen.command.len()
    );
    assert_eq!(h.malformed, sent, "every bad payload counted once");
    assert_eq!(h.received, 1, "only the valid state delivered");
    assert!(
        seen.command
            .iter()
            .all(|c| c.state_seq == 7 && c.is_finite())
    );
    assert!(answer.mode().is_ok_and(|m| m != CommandMode::Hover) || answer.is_finite());
    assert!(ok, "the controller exits 0: no panic");
}

#[test]
fn bad_commands_never_reach_the_plant() {
    let ep = format!("tcp/127.0.0.1:{}", free_port().expect("port"));
    let mut plant = service(
        "plant-sim",
        &["--transport", "zenoh", "--listen", &ep, "--speed", "2"],
    );
    let obs = Observer::start(zenoh_peer(&ep), &unique("badpobs"));
    let rogue = rogue_session(&ep);
    std::thread::sleep(Duration::from_millis(800));
    let command = |seq: u64, u: [f64; 4], mode: u32| VelocityCommand {
        stamp_s: 0.0,
        wall_ns: wall_ns(),
        seq,
        state_seq: seq,
        state_wall_ns: 0,
        u,
        mode,
        source: 0,
    };
    let mut malformed = 0u64;
    for (_, bytes) in bad_payloads(&command(0, [0.5; 4], 0)) {
        put(&rogue, "hexa/hexa1/command", bytes);
        malformed += 1;
    }
    put(
        &rogue,
        "hexa/hexa1/command",
        encode(&command(1, [0.5, 0.0, 0.0, 0.0], 7)),
    );
    malformed += 1; // unknown mode: refused by the decoder
    // Well-formed but non-finite: decoded, then refused by the watchdog. Sent for a while, so
    // the plant would have moved had any of it been applied.
    for i in 0..40 {
        put(
            &rogue,
            "hexa/hexa1/command",
            encode(&command(2 + i, [f64::NAN, f64::INFINITY, 0.0, 0.0], 0)),
        );
        std::thread::sleep(Duration::from_millis(25));
    }
    let h = obs.wait_for("plant health with the counts", GUARD, |s| {
        health(s, ServiceKind::PlantSim).filter(|h| h.malformed >= malformed && h.received >= 40)
    });
    let seen = obs.finish();
    // The plant is stopped by SIGTERM and prints its rejected count.
    let pid = plant.pid();
    let _ = std::process::Command::new("kill")
        .arg("-TERM")
        .arg(pid.to_string())
        .status();
    let mut rejected = None;
    while let Some(l) = plant.next_line(Duration::from_secs(5)) {
        rejected = rejected.or(l.contains("rejected").then_some(l));
    }
    assert!(plant.wait().expect("exits").success(), "plant exits 0");
    let x0 = seen.true_state.first().expect("true states").x;
    let moved = seen
        .true_state
        .iter()
        .map(|s| (s.x[0] - x0[0]).abs() + (s.x[1] - x0[1]).abs() + (s.x[2] - x0[2]).abs())
        .fold(0.0, f64::max);
    // (The first 0.3 s are within the watchdog's timeout of the start.)
    let never_ok = seen
        .health_of(ServiceKind::PlantSim)
        .filter(|h| h.stamp_s > 0.31)
        .all(|h| h.state().is_ok_and(|s| s != HealthState::Ok));
    eprintln!(
        "FIGURE bad-commands: {malformed} malformed commands counted {}, 40 non-finite decoded \
         {}; plant moved {moved:.2e} m, always failsafe {never_ok}",
        h.malformed, h.received
    );
    assert_eq!(h.malformed, malformed);
    assert_eq!(
        h.refused, h.received,
        "every decoded non-finite command refused"
    );
    assert!(
        seen.true_state.iter().all(VehicleState::is_finite),
        "NaN never reaches the plant"
    );
    assert!(
        moved < 1e-9,
        "no bad command was applied: moved {moved:e} m"
    );
    assert!(
        never_ok,
        "the plant stays in failsafe without a valid command"
    );
    let _ = rejected;
}

#[test]
fn out_of_envelope_commands_are_refused_or_bounded_counted_and_never_exceed_the_limits() {
    let scenario = hexa_scenario::Scenario::load(&paper_sim()).expect("scenario");
    let limits = &scenario.spec.controller.nmpc;
    let (input_max, rate_max) = (limits.input_max, limits.input_rate_max);
    let period = scenario.spec.run.period_s;
    let ep = format!("tcp/127.0.0.1:{}", free_port().expect("port"));
    let mut plant = service(
        "plant-sim",
        &["--transport", "zenoh", "--listen", &ep, "--speed", "2"],
    );
    let obs = Observer::start(zenoh_peer(&ep), &unique("envobs"));
    let rogue = rogue_session(&ep);
    std::thread::sleep(Duration::from_millis(800));
    let command = |seq: u64, u: [f64; 4]| VelocityCommand {
        stamp_s: 0.0,
        wall_ns: wall_ns(),
        seq,
        state_seq: seq,
        state_wall_ns: 0,
        u,
        mode: CommandMode::Tracking.code(),
        source: 77,
    };
    // Absurd values: refused (the 1e6 and 1e300, and -5 m/s of yaw rate).
    let absurd = [
        [1e6, 0.0, 0.0, 0.0],
        [0.0, 1e300, 0.0, 0.0],
        [0.0, 0.0, 0.0, -5.0],
    ];
    for (i, u) in absurd.iter().enumerate() {
        put(&rogue, "hexa/hexa1/command", encode(&command(i as u64, *u)));
        std::thread::sleep(Duration::from_millis(25));
    }
    // Beyond the bounds but plausible, with a step far above the rate limit, for 3 s of
    // simulated time: clamped to the bounds and ramped at the rate limit.
    // (Not the yaw rate: turning couples the body velocities, and their rates would not show
    // the ramp alone.)
    let over = [
        1.8 * input_max[0],
        -1.5 * input_max[1],
        1.9 * input_max[2],
        0.0,
    ];
    for i in 0..30 {
        put(&rogue, "hexa/hexa1/command", encode(&command(3 + i, over)));
        std::thread::sleep(Duration::from_millis(50));
    }
    let h = obs.wait_for("plant health with the counts", GUARD, |s| {
        health(s, ServiceKind::PlantSim).filter(|h| h.received >= 33 && h.refused >= 3)
    });
    let seen = obs.finish();
    let _ = std::process::Command::new("kill")
        .arg("-TERM")
        .arg(plant.pid().to_string())
        .status();
    while plant.next_line(Duration::from_secs(5)).is_some() {}
    assert!(plant.wait().expect("exits").success(), "plant exits 0");
    // The body velocities of the true state: within the bounds (give or take the model's
    // overshoot and the wind), and ramping: half a second after the vehicle starts moving the
    // rate limit allows at most 5 steps (0.25 m/s); the unbounded step would be near 1 m/s.
    let peak: Vec<f64> = (0..3)
        .map(|i| {
            seen.true_state
                .iter()
                .map(|s| s.x[4 + i].abs() / input_max[i])
                .fold(0.0, f64::max)
        })
        .collect();
    let start = seen
        .true_state
        .iter()
        .find(|s| s.x[4].abs() > 0.01)
        .map_or(0.0, |s| s.stamp_s);
    let early = seen
        .true_state
        .iter()
        .find(|s| s.stamp_s >= start + 0.5)
        .map_or([0.0; 3], |s| [s.x[4], s.x[5], s.x[6]]);
    let ramp_allows = 5.0 * rate_max[0];
    let moved = seen
        .true_state
        .first()
        .zip(seen.true_state.last())
        .map_or(0.0, |(a, b)| {
            ((b.x[0] - a.x[0]).powi(2) + (b.x[1] - a.x[1]).powi(2)).sqrt()
        });
    eprintln!(
        "FIGURE envelope: 3 absurd commands refused {}, 30 over-bound commands clamped {}; \
         peak velocity / bound {peak:.3?}; velocities 0.5 s after the start {early:.3?} m/s \
         (the ramp allows {ramp_allows:.2}); moved {moved:.2} m; period {period} s",
        h.refused, h.clamped
    );
    assert_eq!(h.refused, 3, "the absurd values are refused");
    assert_eq!(h.clamped, 30, "every over-bound command is bounded");
    assert_eq!((h.foreign, h.command_sources), (0, 1));
    assert!(
        peak.iter().all(|&p| p <= 1.15),
        "never beyond the input bounds: {peak:?}"
    );
    assert!(
        early.iter().all(|v| v.abs() <= ramp_allows + 0.1),
        "the step is ramped at the rate limit: {early:?}"
    );
    assert!(
        seen.true_state.iter().all(VehicleState::is_finite),
        "the plant stays finite"
    );
}

#[test]
fn bridge_counters_survive_its_sigkill_in_the_log_and_the_report() {
    let domain = unique("brkill");
    let ep = format!("tcp/127.0.0.1:{}", free_port().expect("port"));
    let dir = hexa_tests::stack::tmp_dir("brkill");
    let log = dir.join("log.mcap");
    let scenario = paper_sim().display().to_string();
    let mut logger = hexa(
        "logger",
        &[
            "logger",
            "--out",
            log.to_str().expect("path"),
            "--scenario",
            &scenario,
            "--domain",
            &domain,
            "--flush-s",
            "0.2",
        ],
    );
    logger.wait_line("ready", GUARD).expect("logger ready");
    let mut bridge = hexa(
        "bridge",
        &[
            "bridge",
            "--node",
            &unique("brk"),
            "--from-zenoh",
            "command",
            "--scenario",
            &scenario,
            "--domain",
            &domain,
            "--listen",
            &ep,
        ],
    );
    bridge.wait_line("ready", GUARD).expect("bridge ready");
    // A plant flies meanwhile, so the log holds a flight to report on.
    let mut plant = service("plant-sim", &["--domain", &domain, "--speed", "4"]);
    let rogue = rogue_session(&ep);
    std::thread::sleep(Duration::from_millis(800));
    let command = |seq: u64, u: [f64; 4]| VelocityCommand {
        stamp_s: 0.1 * seq as f64,
        wall_ns: wall_ns(),
        seq,
        state_seq: seq,
        state_wall_ns: 0,
        u,
        mode: CommandMode::Tracking.code(),
        source: 5,
    };
    let mut malformed = 0u64;
    for (_, bytes) in bad_payloads(&command(0, [0.1; 4])) {
        put(&rogue, "hexa/hexa1/command", bytes);
        malformed += 1;
    }
    for seq in 0..5 {
        put(
            &rogue,
            "hexa/hexa1/command",
            encode(&command(seq, [0.1, 0.0, 0.0, 0.0])),
        );
    }
    for seq in 5..8 {
        put(
            &rogue,
            "hexa/hexa1/command",
            encode(&command(seq, [1e300, 0.0, 0.0, 0.0])),
        );
    }
    // Two heartbeats later (one per second), SIGKILL: no chance to print its counters.
    std::thread::sleep(Duration::from_millis(2500));
    let _ = std::process::Command::new("kill")
        .args(["-KILL", &bridge.pid().to_string()])
        .status();
    let _ = bridge.wait();
    std::thread::sleep(Duration::from_millis(500));
    for p in [&plant, &logger] {
        let _ = std::process::Command::new("kill")
            .args(["-TERM", &p.pid().to_string()])
            .status();
    }
    while plant.next_line(Duration::from_secs(5)).is_some() {}
    assert!(plant.wait().expect("plant exits").success());
    assert!(logger.wait().expect("logger exits").success());
    let recorded = hexa_log::read_log(&log).expect("the log");
    let last = recorded
        .health
        .iter()
        .rfind(|h| h.service() == Ok(ServiceKind::Bridge))
        .copied()
        .expect("the bridge's heartbeat is in the log");
    eprintln!(
        "FIGURE bridge-counters: {malformed} malformed sent, counted {}; 5 valid forwarded \
         (published {}), 3 beyond the envelope refused {}; received {}",
        last.malformed, last.published, last.refused, last.received
    );
    assert_eq!(last.malformed, malformed);
    assert_eq!((last.published, last.refused, last.received), (5, 3, 8));
    assert_eq!(
        recorded.command.len(),
        5,
        "only the valid commands were forwarded"
    );
    // And the report's services table shows them.
    let report = dir.join("report");
    let out = std::process::Command::new(hexa_tests::hexa_exe())
        .arg("report")
        .arg(&log)
        .arg("--out")
        .arg(&report)
        .output()
        .expect("hexa report");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(report.join("report.md")).expect("report.md");
    let plant_row = recorded
        .health
        .iter()
        .rfind(|h| h.service() == Ok(ServiceKind::PlantSim))
        .map(|h| format!("| PlantSim | {} |", h.pid))
        .expect("the plant's heartbeat");
    assert!(
        text.contains(&format!(
            "| Bridge | {} | Ok | 8 | {malformed} | 0 | 5 | 3 |",
            last.pid
        )),
        "the report's services table has the bridge's counters: {text}"
    );
    assert!(text.contains(&plant_row), "and the plant's: {text}");
}

/// A process opening a lossless (lockstep) domain's topic without `--lossless` is refused with
/// an error that names the flag, instead of joining with the other delivery.
#[test]
fn a_process_without_lossless_is_refused_a_lossless_domains_topic_by_name() {
    let domain = unique("lossmix");
    let mut lossless = iceoryx(&domain);
    lossless.iceoryx2.lossless = true;
    let first = Bus::open(&lossless, &unique("lossfirst")).expect("lossless node");
    let _publisher = first.publisher(topics::STATE).expect("lossless topic");
    let other = Bus::open(&iceoryx(&domain), &unique("losssecond")).expect("node");
    let err = other
        .subscriber(topics::STATE)
        .err()
        .expect("an overflowing process is refused the topic");
    let text = err.to_string();
    assert!(
        text.contains("lossless in this domain") && text.contains("--lossless"),
        "{text}"
    );
}
