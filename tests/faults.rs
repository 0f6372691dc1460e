//! Fault injection on real processes with real signals, on the real-time clock (`--speed 2`):
//! each test starts the four services in a domain of its own with an observer node in the test
//! process, injects one fault, and measures detection and recovery from the messages'
//! simulated-time stamps (robust on a loaded machine). Each prints a one-line figure
//! (`cargo test --release -p hexa-tests --test faults -- --nocapture`).
//!
//! Bars (simulated time): the plant's watchdog hovers within `command_timeout_s` + one period
//! of the last command; a restarted service is back within 1 s of reporting ready; no safety
//! violation at any time; every kill leaves nothing in iceoryx2 that stops the restart.

use hexa_msgs::{CommandMode, HealthState, ServiceKind, SolveOutcome, wall_ns};
use hexa_scenario::Scenario;
use hexa_tests::observe::{Observer, Seen, iceoryx};
use hexa_tests::stack::{ServiceName, Stack, StackOptions, clearance, paper_sim};
use hexa_tests::unique;
use std::time::Duration;

use hexa_service::defaults::{COMMAND_TIMEOUT_S, OBSTACLE_TIMEOUT_S, STALE_MARGIN_RATE};
/// Guard against hangs (never a timing claim).
const GUARD: Duration = Duration::from_secs(60);

fn scenario() -> Scenario {
    Scenario::load(&paper_sim()).expect("scenario")
}

/// What the reference Python reader (`make_reader`, the default) reads from `log`.
fn read_with_python_mcap(log: &std::path::Path) -> serde_json::Value {
    hexa_tests::python::PythonEnv::for_tests().run_json(
        &hexa_tests::stack::root().join("tests/python/mcap_counts.py"),
        &[log.as_os_str()],
    )
}

/// Starts the stack and its observer.
fn start(tag: &str, opts: StackOptions) -> (Stack, Observer) {
    let mut stack = Stack::new(tag, opts);
    let obs = Observer::start(iceoryx(&stack.domain), &unique(&format!("{tag}obs")));
    stack.start_all();
    (stack, obs)
}

/// No iceoryx2 node of the domain is left dead (the restarted service swept them).
fn assert_no_dead_nodes(stack: &Stack) {
    let cfg = hexa_bus::IceoryxSettings::new(stack.domain.clone(), false)
        .iceoryx_config()
        .expect("config");
    let (alive, dead) = hexa_bus::list_nodes(&cfg).expect("list");
    assert_eq!(dead, 0, "dead nodes left in the domain ({alive} alive)");
}

/// Every true state is finite and the trajectory keeps `r_safe` from every obstacle.
fn assert_safe(seen: &Seen, what: &str) -> f64 {
    assert!(
        seen.true_state.iter().all(|s| s.is_finite()),
        "{what}: the plant's state stays finite"
    );
    let (min, violations) = clearance(&scenario(), &seen.true_state);
    assert_eq!(
        violations, 0,
        "{what}: safety violations (min clearance {min:.3} m)"
    );
    min
}

/// Speed of the vehicle (norm of the body velocities) at the true state nearest `t`.
fn speed_at(seen: &Seen, t: f64) -> f64 {
    let s = seen
        .true_state
        .iter()
        .min_by(|a, b| (a.stamp_s - t).abs().total_cmp(&(b.stamp_s - t).abs()))
        .expect("true states");
    (s.x[4].powi(2) + s.x[5].powi(2) + s.x[6].powi(2)).sqrt()
}

/// What the plant's watchdog did after the controller went away at wall time `gone_ns`:
/// `(simulated time the last command was published, failsafe stamp)`. The publication time is
/// read off the plant's own clock (the true state published just before it), so a slow
/// control loop on a loaded machine does not count against the watchdog.
fn watchdog_after(obs: &Observer, gone_ns: u64) -> (f64, f64) {
    let fs = obs.wait_for("the plant's failsafe", GUARD, |s| {
        s.first_health(ServiceKind::PlantSim, HealthState::Failsafe, gone_ns)
            .copied()
    });
    let last_cmd = obs.with(|s| {
        s.command
            .iter()
            .rfind(|c| c.wall_ns <= fs.wall_ns)
            .copied()
            .expect("commands before the fault")
    });
    let published_s = obs.with(|s| {
        s.true_state
            .iter()
            .rfind(|x| x.wall_ns <= last_cmd.wall_ns)
            .map_or(last_cmd.stamp_s, |x| x.stamp_s)
    });
    (published_s.max(last_cmd.stamp_s), fs.stamp_s)
}

/// The first command after wall time `after_ns` in tracking mode, and the plant's first
/// `Ok` health after it (the failsafe lifted).
fn resumed_after(obs: &Observer, after_ns: u64) -> (hexa_msgs::VelocityCommand, f64) {
    let first = obs.wait_for("a tracking command", GUARD, |s| {
        s.command
            .iter()
            .find(|c| c.wall_ns > after_ns && c.mode().is_ok_and(|m| m == CommandMode::Tracking))
            .copied()
    });
    // A plant whose failsafe never fired before the first command (a restarted plant answered
    // at once) is Ok from that command on; otherwise its next heartbeat says so.
    let failsafe_before = obs.wait_for("the plant's health so far", GUARD, |s| {
        Some(
            s.first_health(ServiceKind::PlantSim, HealthState::Failsafe, after_ns)
                .is_some_and(|h| h.wall_ns < first.wall_ns),
        )
    });
    if !failsafe_before {
        return (first, first.stamp_s);
    }
    let ok = obs.wait_for("the plant back to Ok", GUARD, |s| {
        s.first_health(ServiceKind::PlantSim, HealthState::Ok, first.wall_ns - 1)
            .map(|h| h.stamp_s)
    });
    (first, ok)
}

/// The largest input step the plant sees when commands return after a hover: the first new
/// command against the zero the failsafe applied, relative to the scenario's rate limit.
fn resume_step_ratio(first: &hexa_msgs::VelocityCommand) -> f64 {
    let limit = scenario().spec.controller.nmpc.input_rate_max;
    first
        .u
        .iter()
        .zip(limit)
        .map(|(u, l)| u.abs() / l)
        .fold(0.0, f64::max)
}

#[test]
fn controller_sigkill_plant_hovers_then_restarted_controller_tracks() {
    let (mut stack, obs) = start("ckill", StackOptions::default());
    let period = scenario().spec.run.period_s;
    obs.wait_sim(8.0, GUARD);
    let tracking_before = obs.with(|s| max_tracking_error(s, 4.0, 8.0, 0.0));
    let killed_s = obs.with(Seen::now_s);
    stack.kill(ServiceName::Controller);
    // After the kill returned: whatever is published later comes from the restarted process.
    let killed_ns = wall_ns();
    let (last_cmd_s, failsafe_s) = watchdog_after(&obs, killed_ns);
    let detect = failsafe_s - last_cmd_s;
    // Hover a while, then restart by hand (the supervisor's case is its own test below).
    obs.wait_sim(failsafe_s + 1.5, GUARD);
    let spawn_s = obs.with(Seen::now_s);
    stack.start(ServiceName::Controller);
    let ready_ns = wall_ns();
    let ready_s = obs.with(Seen::now_s);
    assert_no_dead_nodes(&stack);
    // The new process joins the flight: its reference starts where the vehicle stopped.
    let joined = stack.wait_line(ServiceName::Controller, "reference: joined", GUARD);
    let lag_s: f64 = joined
        .split(", ")
        .nth(1)
        .and_then(|p| p.split(' ').next())
        .and_then(|x| x.parse().ok())
        .unwrap_or_else(|| panic!("the lag in {joined:?}"));
    let (first, ok_s) = resumed_after(&obs, killed_ns);
    obs.wait_sim(first.stamp_s + 3.0, GUARD);
    let failed = stack.stop_all();
    let seen = obs.finish();
    let min = assert_safe(&seen, "controller SIGKILL");
    let tracking_resumed = max_tracking_error(&seen, first.stamp_s, first.stamp_s + 3.0, lag_s);
    let tracking_clock = max_tracking_error(&seen, first.stamp_s, first.stamp_s + 3.0, 0.0);
    let hover_speed = speed_at(&seen, failsafe_s + 1.0);
    eprintln!(
        "FIGURE controller-sigkill: killed at t={killed_s:.2}, last command t={last_cmd_s:.2}, \
         failsafe t={failsafe_s:.2} (detect {detect:.3} s after the last command, bar {:.2}); \
         speed {:.3} m/s at failsafe, {hover_speed:.3} m/s 1 s later; restart spawned t={spawn_s:.2} \
         ready t={ready_s:.2}; first tracking command t={:.2} ({:.3} s after ready), plant Ok \
         t={ok_s:.2}; resume step {:.2}x rate limit; min clearance {min:.3} m; reference \
         {lag_s:.3} s behind the clock; tracking before {tracking_before:.3} m, in the 3 s after \
         {tracking_resumed:.3} m (the clock's reference: {tracking_clock:.3} m)",
        COMMAND_TIMEOUT_S + period,
        speed_at(&seen, failsafe_s),
        first.stamp_s,
        first.stamp_s - ready_s,
        resume_step_ratio(&first),
    );
    // The vehicle stopped within the watchdog's braking of where the commands ended, and
    // hovered there until the restart: the reference lags by about that hover.
    let held_s = first.stamp_s - last_cmd_s;
    assert!(
        lag_s >= 0.5 * held_s && lag_s <= held_s + 1.0,
        "the reference resumed {lag_s:.3} s behind the clock after {held_s:.3} s without commands"
    );
    assert!(
        tracking_resumed <= tracking_before.max(0.1) + 0.25 && tracking_resumed < tracking_clock,
        "the restarted controller tracks the resumed reference: {tracking_resumed:.3} m (before the kill {tracking_before:.3} m, from the clock's reference {tracking_clock:.3} m)"
    );
    let _ = ready_ns;
    assert!(
        detect <= COMMAND_TIMEOUT_S + period + 1e-6,
        "failsafe {detect:.3} s after the last command"
    );
    assert!(
        first.stamp_s - ready_s <= 1.0,
        "tracking {:.3} s after the restarted controller was ready",
        first.stamp_s - ready_s
    );
    assert!(
        ok_s <= first.stamp_s + period + 1e-6,
        "the failsafe lifts with the first command"
    );
    let fs_speed = speed_at(&seen, failsafe_s);
    assert!(
        hover_speed <= (0.8 * fs_speed).max(0.05),
        "the vehicle slows towards hover: {fs_speed:.3} → {hover_speed:.3} m/s in 1 s"
    );
    assert!(
        failed.is_empty(),
        "services that did not stop cleanly: {failed:?}"
    );
}

#[test]
fn controller_sigstop_plant_hovers_and_sigcont_resumes() {
    let (mut stack, obs) = start("cstop", StackOptions::default());
    let period = scenario().spec.run.period_s;
    obs.wait_sim(8.0, GUARD);
    let stopped_ns = wall_ns();
    let stopped_s = obs.with(Seen::now_s);
    stack.signal(ServiceName::Controller, "STOP");
    let (last_cmd_s, failsafe_s) = watchdog_after(&obs, stopped_ns);
    obs.wait_sim(failsafe_s + 1.5, GUARD);
    let cont_ns = wall_ns();
    let cont_s = obs.with(Seen::now_s);
    stack.signal(ServiceName::Controller, "CONT");
    let (first, ok_s) = resumed_after(&obs, cont_ns);
    // The controller's first answer after SIGCONT: it acts on the newest state, not a backlog.
    let refused = obs.with(|s| {
        s.telemetry
            .iter()
            .filter(|t| t.wall_ns > cont_ns && t.outcome == SolveOutcome::StateRefused.code())
            .count()
    });
    obs.wait_sim(first.stamp_s + 3.0, GUARD);
    let failed = stack.stop_all();
    let seen = obs.finish();
    let min = assert_safe(&seen, "controller SIGSTOP");
    let detect = failsafe_s - last_cmd_s;
    eprintln!(
        "FIGURE controller-sigstop: stopped at t={stopped_s:.2}, last command t={last_cmd_s:.2}, \
         failsafe t={failsafe_s:.2} (detect {detect:.3} s); SIGCONT t={cont_s:.2}; first tracking \
         command t={:.2} ({:.3} s after SIGCONT, answering state t={:.2}), plant Ok t={ok_s:.2}; \
         stale states refused after SIGCONT {refused}; resume step {:.2}x rate limit; min \
         clearance {min:.3} m",
        first.stamp_s,
        first.stamp_s - cont_s,
        first.stamp_s,
        resume_step_ratio(&first),
    );
    assert!(
        detect <= COMMAND_TIMEOUT_S + period + 1e-6,
        "failsafe after {detect:.3} s"
    );
    assert!(
        first.stamp_s - cont_s <= 1.0,
        "tracking {:.3} s after SIGCONT",
        first.stamp_s - cont_s
    );
    assert!(
        first.stamp_s >= cont_s - period,
        "the first command answers a fresh state (t={:.2}), not the backlog",
        first.stamp_s
    );
    assert!(ok_s <= first.stamp_s + period + 1e-6);
    assert!(
        resume_step_ratio(&first) <= 1.001,
        "the first command after the hover respects the rate limit from the hover (zero): {:?}",
        first.u
    );
    assert!(failed.is_empty(), "{failed:?}");
}

/// Sequence numbers `0..n` in order, none missing or repeated.
fn contiguous_from(first: u64, seqs: impl Iterator<Item = u64>) -> bool {
    seqs.enumerate().all(|(i, s)| s == first + i as u64)
}

#[test]
fn plant_sim_killed_and_restarted_controller_waits_then_resumes_from_the_fresh_plant() {
    let (mut stack, obs) = start("pkill", StackOptions::default());
    let period = scenario().spec.run.period_s;
    obs.wait_sim(6.0, GUARD);
    let killed_ns = wall_ns();
    stack.kill(ServiceName::PlantSim);
    let last_state = obs.wait_for("the last state", GUARD, |s| {
        s.state.last().filter(|m| m.wall_ns <= killed_ns).copied()
    });
    let degraded = obs.wait_for("the controller's degraded health", GUARD, |s| {
        s.first_health(ServiceKind::Controller, HealthState::Degraded, killed_ns)
            .copied()
    });
    // How long the controller took to say so, in simulated seconds (wall × speed).
    let detect = (degraded.wall_ns - last_state.wall_ns) as f64 * 1e-9 * stack.speed();
    std::thread::sleep(Duration::from_millis(500));
    let restart_ns = wall_ns();
    stack.start(ServiceName::PlantSim);
    assert_no_dead_nodes(&stack);
    let (first, ok_s) = resumed_after(&obs, restart_ns);
    obs.wait_sim(first.stamp_s + 3.0, GUARD);
    let failed = stack.stop_all();
    let seen = obs.finish();
    // Nothing was commanded without a state: every command between the kill and the restart
    // answers a state published before the kill.
    let orphans = seen
        .command
        .iter()
        .filter(|c| c.wall_ns > killed_ns && c.wall_ns < restart_ns)
        .filter(|c| c.state_seq > last_state.seq || c.stamp_s > last_state.stamp_s)
        .count();
    let restarted: Vec<_> = seen
        .true_state
        .iter()
        .filter(|s| s.wall_ns > restart_ns)
        .collect();
    let x0 = restarted.first().expect("states from the restarted plant");
    let init = scenario().initial_state();
    let min = assert_safe(&seen, "plant-sim restart");
    let healthy_again = seen
        .first_health(ServiceKind::Controller, HealthState::Ok, restart_ns)
        .map(|h| h.stamp_s);
    eprintln!(
        "FIGURE plant-sim-restart: last state t={:.2} (seq {}); controller degraded {detect:.3} s \
         (sim) after it; commands without a state {orphans}; restarted plant starts at t={:.2} \
         from the scenario's initial state [{:.2}, {:.2}, {:.2}, yaw {:.2}] at rest; first \
         tracking command t={:.2}, plant Ok t={ok_s:.2}, controller Ok t={healthy_again:?}; \
         resume step {:.2}x rate limit; min clearance {min:.3} m",
        last_state.stamp_s,
        last_state.seq,
        x0.stamp_s,
        x0.x[0],
        x0.x[1],
        x0.x[2],
        x0.x[3],
        first.stamp_s,
        resume_step_ratio(&first),
    );
    assert_eq!(orphans, 0, "commands without a fresh state");
    // Bar: the state-age limit (0.25 s) twice over: it polls four times per limit, and the
    // figure is wall time × speed, so a loaded machine adds to it.
    assert!(
        detect <= 2.0 * 0.25,
        "the controller reports the missing state {detect:.3} s after the last one"
    );
    assert!(
        x0.stamp_s < period,
        "the restarted plant starts its clock at 0"
    );
    for k in 0..8 {
        assert!(
            (x0.x[k] - init[k]).abs() < 1e-9,
            "the restarted plant starts from the scenario's initial state: {:?}",
            x0.x
        );
    }
    assert!(
        first.stamp_s <= 1.0,
        "tracking at t={:.2} of the new plant",
        first.stamp_s
    );
    assert!(ok_s <= first.stamp_s + period + 1e-6);
    assert!(
        resume_step_ratio(&first) <= 1.001,
        "the first command to the fresh plant respects the rate limit from rest: {:?}",
        first.u
    );
    assert!(healthy_again.is_some(), "the controller reports Ok again");
    assert!(failed.is_empty(), "{failed:?}");
}

#[test]
fn obstacle_gen_killed_controller_degrades_with_growing_margin_then_recovers() {
    let (mut stack, obs) = start("okill", StackOptions::default());
    // Kill before the vehicle passes o2 (on the path at t = 15 s): it passes it degraded.
    obs.wait_sim(11.0, GUARD);
    let killed_ns = wall_ns();
    stack.kill(ServiceName::ObstacleGen);
    let last_set = obs.wait_for("the last obstacle set", GUARD, |s| {
        s.obstacles.last().copied()
    });
    let first_degraded = obs.wait_for("degraded telemetry", GUARD, |s| {
        s.telemetry
            .iter()
            .find(|t| t.wall_ns > killed_ns && t.degraded == 1)
            .copied()
    });
    obs.wait_sim(16.5, GUARD);
    stack.start(ServiceName::ObstacleGen);
    let ready_ns = wall_ns();
    let ready_s = obs.with(Seen::now_s);
    assert_no_dead_nodes(&stack);
    let normal = obs.wait_for("normal telemetry", GUARD, |s| {
        s.telemetry
            .iter()
            .find(|t| t.wall_ns > ready_ns && t.degraded == 0)
            .copied()
    });
    obs.wait_sim(normal.stamp_s + 2.0, GUARD);
    let failed = stack.stop_all();
    let seen = obs.finish();
    let min = assert_safe(&seen, "obstacle-gen kill");
    let outage: Vec<_> = seen
        .telemetry
        .iter()
        .filter(|t| t.wall_ns > first_degraded.wall_ns - 1 && t.wall_ns < normal.wall_ns)
        .collect();
    let rate = STALE_MARGIN_RATE;
    let max_age = outage.iter().map(|t| t.obstacle_age_s).fold(0.0, f64::max);
    let plant_failsafe = seen
        .first_health(ServiceKind::PlantSim, HealthState::Failsafe, killed_ns)
        .is_some();
    let detect = first_degraded.stamp_s - last_set.stamp_s;
    eprintln!(
        "FIGURE obstacle-gen-kill: last obstacle set t={:.2}; degraded from t={:.2} ({detect:.3} s \
         later, timeout {OBSTACLE_TIMEOUT_S}); {} degraded ticks, obstacle age up to {max_age:.2} s (margin up to \
         {:.2} m); restarted, ready t={ready_s:.2}; normal again t={:.2} ({:.3} s after ready); \
         plant failsafe {plant_failsafe}; min clearance {min:.3} m",
        last_set.stamp_s,
        first_degraded.stamp_s,
        outage.len(),
        rate * max_age,
        normal.stamp_s,
        normal.stamp_s - ready_s,
    );
    // Degraded exactly from the first tick whose obstacles are older than the timeout (ticks
    // the controller skipped while behind would only delay it, never hide it).
    let before = seen
        .telemetry
        .iter()
        .rfind(|t| t.wall_ns < first_degraded.wall_ns)
        .expect("a tick before");
    assert!(
        first_degraded.obstacle_age_s > OBSTACLE_TIMEOUT_S
            && before.obstacle_age_s <= OBSTACLE_TIMEOUT_S + 1e-9,
        "degraded from the first tick past the {OBSTACLE_TIMEOUT_S} s timeout: ages {:.2} then {:.2}",
        before.obstacle_age_s,
        first_degraded.obstacle_age_s
    );
    assert!(
        detect <= OBSTACLE_TIMEOUT_S + 0.3,
        "degraded {detect:.3} s after the last set"
    );
    assert!(
        outage.iter().all(|t| t.degraded == 1),
        "degraded on every tick of the outage"
    );
    assert!(
        outage
            .windows(2)
            .all(|w| w[1].obstacle_age_s >= w[0].obstacle_age_s),
        "the obstacles' age (and so the margin) only grows during the outage"
    );
    assert!(max_age > 4.0, "the outage lasted: age {max_age:.2} s");
    assert!(
        outage.iter().all(|t| t.obstacles_considered > 0),
        "the last known obstacles stay in the plan"
    );
    assert!(!plant_failsafe, "the controller keeps commanding");
    assert!(
        normal.stamp_s - ready_s <= 1.0,
        "normal {:.3} s after the restart",
        normal.stamp_s - ready_s
    );
    let degraded_health = seen
        .first_health(ServiceKind::Controller, HealthState::Degraded, killed_ns)
        .is_some();
    let ok_health = seen
        .first_health(ServiceKind::Controller, HealthState::Ok, ready_ns)
        .is_some();
    assert!(
        degraded_health && ok_health,
        "health says degraded, then ok"
    );
    assert!(failed.is_empty(), "{failed:?}");
}

#[test]
fn logger_killed_nothing_else_notices_file_readable_to_last_flush_restart_writes_a_new_file() {
    let mut opts = StackOptions::default();
    opts.extra
        .insert(ServiceName::Logger, vec!["--flush-s".into(), "0.5".into()]);
    let (mut stack, obs) = start("lkill", opts);
    obs.wait_sim(6.0, GUARD);
    let killed_ns = wall_ns();
    let killed_s = obs.with(Seen::now_s);
    stack.kill(ServiceName::Logger);
    obs.wait_sim(killed_s + 1.0, GUARD);
    let ready = stack.start(ServiceName::Logger);
    let restart_ns = wall_ns();
    let second = std::path::PathBuf::from(
        ready
            .split("→ ")
            .nth(1)
            .expect("the ready line names the file")
            .trim(),
    );
    assert_no_dead_nodes(&stack);
    let restart_s = obs.with(Seen::now_s);
    obs.wait_sim(restart_s + 3.0, GUARD);
    let counts = stack.stop_logger();
    let failed = stack.stop_all();
    let seen = obs.finish();
    assert_ne!(
        second,
        stack.log_path(),
        "the restarted logger starts a new file"
    );

    // The killed logger's file: readable, every message in order up to its last flush.
    let first = hexa_log::read_log(stack.log_path()).expect("the killed logger's file reads");
    assert!(!first.complete, "it has no summary");
    // The reference reader's default entry point opens it and reads the same messages.
    let python = read_with_python_mcap(stack.log_path());
    assert_eq!(
        python["summary"], false,
        "no summary: the logger was killed"
    );
    for (channel, n) in &first.counts {
        assert_eq!(
            python["counts"][channel].as_u64(),
            Some(*n),
            "{channel}: Python's make_reader reads what ours reads"
        );
    }
    // `hexa log recover` writes it out complete, every message kept.
    let recovered = stack.log_path().with_file_name("recovered.mcap");
    let out = std::process::Command::new(hexa_tests::hexa_exe())
        .args(["log", "recover"])
        .arg(stack.log_path())
        .arg("--out")
        .arg(&recovered)
        .output()
        .expect("hexa log recover runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let whole = hexa_log::read_log(&recovered).expect("the recovered file reads");
    assert!(whole.complete, "the recovered file has its summary");
    assert_eq!(whole.counts, first.counts, "recovery keeps every message");
    assert_eq!(read_with_python_mcap(&recovered)["summary"], true);
    let last_logged = first.true_state.last().expect("true states logged").stamp_s;
    for (topic, seqs) in [
        (
            "true_state",
            first.true_state.iter().map(|m| m.seq).collect::<Vec<_>>(),
        ),
        ("state", first.state.iter().map(|m| m.seq).collect()),
        ("command", first.command.iter().map(|m| m.seq).collect()),
        ("telemetry", first.telemetry.iter().map(|m| m.seq).collect()),
    ] {
        assert!(
            contiguous_from(0, seqs.iter().copied()),
            "{topic}: every message from the start up to the last flush"
        );
    }
    // The same bits as the observer received.
    for m in &first.true_state {
        let o = &seen.true_state[m.seq as usize];
        assert_eq!((o.seq, o.stamp_s.to_bits()), (m.seq, m.stamp_s.to_bits()));
        assert!(
            o.x.iter()
                .zip(&m.x)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }
    // Flushed every 0.5 s of wall time: lost at most that (× speed), plus a tick for the kill.
    let lost_s = killed_s - last_logged;
    let bar = 0.5 * stack.speed() + 0.2;

    // The new file: finished, from the restart on, nothing missing.
    let new = hexa_log::read_log(&second).expect("the new file reads");
    assert!(new.complete, "the restarted logger finished its file");
    let first_new = new.true_state.first().expect("true states").seq;
    assert!(
        contiguous_from(first_new, new.true_state.iter().map(|m| m.seq)),
        "the new file has every true state from its start"
    );
    // Nothing else lost or slowed down: the observer saw every message, the plant never hovered
    // and the controller never refused a stale state.
    // (health has one publisher per service: its sequence numbers interleave, so not counted.)
    for (name, st) in seen.sequenced_stats() {
        assert_eq!((st.gaps, st.restarts), (0, 0), "{name}: {st:?}");
    }
    let failsafe = seen
        .first_health(ServiceKind::PlantSim, HealthState::Failsafe, 0)
        .is_some();
    let refused = seen.refused_ticks();
    eprintln!(
        "FIGURE logger-kill: killed at t={killed_s:.2}; its file holds t <= {last_logged:.2} \
         ({lost_s:.2} s unflushed, bar {bar:.2}), {} true states, in order; restarted logger \
         writes {} from true-state seq {first_new} (restart at t={restart_s:.2}); observer gaps \
         0; plant failsafe {failsafe}; stale states refused {refused}; counts {:?}",
        first.true_state.len(),
        second.display(),
        counts.last(),
    );
    assert!(
        lost_s <= bar,
        "{lost_s:.2} s of messages unflushed at the kill"
    );
    assert!(!failsafe, "the plant never hovered");
    assert_eq!(refused, 0, "the controller never saw a stale state");
    let _ = (killed_ns, restart_ns);
    assert!(failed.is_empty(), "{failed:?}");
}

/// Wall time of the plant's first `Ok` heartbeat after `after_ns` (`u64::MAX` if none yet).
fn ok_wall(s: &Seen, after_ns: u64) -> u64 {
    s.first_health(ServiceKind::PlantSim, HealthState::Ok, after_ns)
        .map_or(u64::MAX, |h| h.wall_ns)
}

/// The pid a service's heartbeat reports (newest first), other than `not`.
fn pid_of(obs: &Observer, kind: ServiceKind, not: u32) -> u32 {
    obs.wait_for(&format!("a heartbeat of {kind:?}"), GUARD, |s| {
        s.health_of(kind)
            .map(|h| h.pid)
            .filter(|p| *p != not)
            .last()
    })
}

#[test]
fn hexa_run_supervisor_restarts_a_killed_controller_and_logger() {
    let dir = hexa_tests::stack::tmp_dir("supervisor");
    let file = paper_sim().display().to_string();
    let out = dir.display().to_string();
    let run = hexa_tests::hexa(
        "hexa run",
        &["run", &file, "--speed", "2", "--quiet", "--out", &out],
    );
    // `hexa run` names its domain after its pid.
    let obs = Observer::start(iceoryx(&format!("run{}", run.pid())), &unique("supobs"));
    let period = scenario().spec.run.period_s;
    obs.wait_sim(6.0, GUARD);
    let controller = pid_of(&obs, ServiceKind::Controller, 0);
    let ok = std::process::Command::new("kill")
        .args(["-KILL", &controller.to_string()])
        .status()
        .expect("kill")
        .success();
    assert!(ok);
    let killed_ns = wall_ns();
    let restarted = pid_of(&obs, ServiceKind::Controller, controller);
    let (first, ok_s) = resumed_after(&obs, killed_ns);
    // The supervisor restarts at once, so the new controller may answer before the watchdog
    // fires: either the plant hovered within the bar, or the gap stayed under the timeout.
    let (last_old_s, first_new_s, failsafe) = obs.with(|s| {
        let sim_at = |ns: u64| {
            s.true_state
                .iter()
                .rfind(|x| x.wall_ns <= ns)
                .map_or(0.0, |x| x.stamp_s)
        };
        let last_old = s
            .command
            .iter()
            .rfind(|c| c.wall_ns <= killed_ns)
            .expect("commands");
        let first_new = s
            .command
            .iter()
            .find(|c| c.wall_ns > killed_ns)
            .expect("commands");
        let fs = s
            .first_health(ServiceKind::PlantSim, HealthState::Failsafe, killed_ns)
            .filter(|h| h.wall_ns < ok_wall(s, first.wall_ns))
            .map(|h| h.stamp_s);
        (
            sim_at(last_old.wall_ns).max(last_old.stamp_s),
            sim_at(first_new.wall_ns),
            fs,
        )
    });
    // The restarted controller's first heartbeat (sent as it reports ready), in simulated time.
    let ready_s = obs.with(|s| {
        let h = s
            .health_of(ServiceKind::Controller)
            .find(|h| h.pid == restarted)
            .expect("heartbeat");
        s.true_state
            .iter()
            .rfind(|x| x.wall_ns <= h.wall_ns)
            .map_or(0.0, |x| x.stamp_s)
    });
    // Then the logger.
    let logger = pid_of(&obs, ServiceKind::Logger, 0);
    let _ = std::process::Command::new("kill")
        .args(["-KILL", &logger.to_string()])
        .status();
    let _ = pid_of(&obs, ServiceKind::Logger, logger);
    let now = obs.with(Seen::now_s);
    obs.wait_sim(now.max(first.stamp_s) + 2.0, GUARD);
    let ended = run.terminate().expect("hexa run stops");
    let seen = obs.finish();
    let min = assert_safe(&seen, "supervised controller SIGKILL");
    eprintln!(
        "FIGURE supervisor: controller pid {controller} killed; last command t={last_old_s:.2}, \
         failsafe {failsafe:?}, first command of the new controller t={first_new_s:.2} (gap \
         {:.3} s); restarted as pid {restarted}; tracking t={:.2} \
         ({:.3} s after its first heartbeat at t={ready_s:.2}), plant Ok t={ok_s:.2}; logger \
         pid {logger} killed and restarted; hexa run exit {ended}; min clearance {min:.3} m",
        first_new_s - last_old_s,
        first.stamp_s,
        first.stamp_s - ready_s,
    );
    match failsafe {
        Some(fs) => assert!(
            fs - last_old_s <= COMMAND_TIMEOUT_S + period + 1e-6,
            "failsafe {:.3} s after the last command",
            fs - last_old_s
        ),
        None => assert!(
            first_new_s - last_old_s <= COMMAND_TIMEOUT_S + 0.01 + 1e-6,
            "no failsafe, yet {:.3} s without a command",
            first_new_s - last_old_s
        ),
    }
    assert_ne!(
        restarted, controller,
        "the supervisor started a new controller"
    );
    assert!(
        first.stamp_s - ready_s <= 1.0,
        "tracking {:.3} s after the restarted controller's first heartbeat",
        first.stamp_s - ready_s
    );
    if failsafe.is_some() {
        assert!(
            ok_s <= first.stamp_s + period + 1e-6,
            "the failsafe lifts with the first command"
        );
    }
    // The killed logger's file is kept; the restarted logger wrote log-1.mcap beside it.
    let kept = hexa_log::read_log(&dir.join("log.mcap")).expect("the first log reads");
    let second = hexa_log::read_log(&dir.join("log-1.mcap")).expect("the second log reads");
    assert!(!kept.true_state.is_empty() && !kept.complete);
    assert!(
        second.complete,
        "the restarted logger finished its file on SIGTERM"
    );
    assert!(
        second.true_state.first().expect("states").seq
            > kept.true_state.last().expect("states").seq,
        "the new file continues after the old one"
    );
}

/// Largest distance between the vehicle and its reference over true states stamped in
/// `[from_s, to_s]`, the reference's clock `lag_s` behind the flight's.
fn max_tracking_error(seen: &Seen, from_s: f64, to_s: f64, lag_s: f64) -> f64 {
    let reference = &scenario().spec.reference;
    seen.true_state
        .iter()
        .filter(|s| s.stamp_s >= from_s && s.stamp_s <= to_s)
        .map(|s| {
            let r = reference.pose_at(s.stamp_s - lag_s);
            ((s.x[0] - r[0]).powi(2) + (s.x[1] - r[1]).powi(2) + (s.x[2] - r[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_second_commander_is_refused_reported_within_a_period_and_never_takes_over() {
    let (mut stack, obs) = start("twocmd", StackOptions::default());
    let period = scenario().spec.run.period_s;
    obs.wait_sim(6.0, GUARD);
    let before = obs.with(|s| max_tracking_error(s, 4.0, 6.0, 0.0));
    // An authorised second commander floods valid commands (backwards at 0.9 m/s, inside
    // the envelope) at 2 kHz for 2 s of wall time over the same shared memory.
    const FLOOD: u64 = 4000;
    const FLOOD_SOURCE: u32 = 0x0bad_f00d;
    let flood_ns = wall_ns();
    let out = std::process::Command::new(hexa_tests::hexa_exe())
        .args(["bus", "burst", "--topic", "command", "--rate", "2000"])
        .args(["--count", &FLOOD.to_string(), "--marker=-0.9"])
        .args(["--source", &FLOOD_SOURCE.to_string(), "--settle", "0.2"])
        .args(["--domain", &stack.domain])
        .output()
        .expect("hexa bus burst runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let flood_end_s = obs.with(Seen::now_s);
    // Detection: the plant's first heartbeat counting a foreign command, against the state
    // it had published when the observer saw the first flood command (the plant's own clock).
    let first_foreign = obs.wait_for("the plant reporting a foreign command", GUARD, |s| {
        s.health_of(ServiceKind::PlantSim)
            .find(|h| h.wall_ns > flood_ns && h.foreign > 0)
            .copied()
    });
    let (first_flood_s, sources) = obs.with(|s| {
        let first = s
            .command
            .iter()
            .find(|c| c.source == FLOOD_SOURCE)
            .expect("the observer saw the flood");
        let at = s
            .true_state
            .iter()
            .rfind(|x| x.wall_ns <= first.wall_ns)
            .map_or(0.0, |x| x.stamp_s);
        (at, first_foreign.command_sources)
    });
    obs.wait_sim(flood_end_s + 3.0, GUARD);
    let failed = stack.stop_all();
    let seen = obs.finish();
    let last = seen
        .health_of(ServiceKind::PlantSim)
        .last()
        .copied()
        .expect("plant health");
    let degraded = seen
        .health_of(ServiceKind::PlantSim)
        .any(|h| h.wall_ns > flood_ns && h.state().is_ok_and(|s| s == HealthState::Degraded));
    let during = max_tracking_error(&seen, first_flood_s, flood_end_s + 3.0, 0.0);
    let min = assert_safe(&seen, "second commander");
    eprintln!(
        "FIGURE second-commander: {FLOOD} flood commands; plant counted foreign {}, gaps {} \
         (received {}), {sources} sources; first report at t={:.2} for a flood first seen at \
         t={first_flood_s:.2}; degraded {degraded}; max tracking error {before:.3} m before (t 4–6 s), \
         {during:.3} m during and after; min clearance {min:.3} m",
        last.foreign, last.gaps, last.received, first_foreign.stamp_s,
    );
    assert_eq!(sources, 2, "the controller and the flood");
    assert!(
        first_foreign.stamp_s <= first_flood_s + period + 1e-6,
        "reported within one period"
    );
    assert!(degraded, "the plant's health says degraded while contested");
    // (Flood commands the plant's buffer overflowed count as that source's gaps; the last
    // few lost leave no gap behind them.)
    assert!(
        last.foreign + last.gaps >= FLOOD * 9 / 10 && last.foreign <= FLOOD,
        "every flood command refused or lost, never applied"
    );
    assert!(
        last.gaps < FLOOD,
        "gaps counted per source stay bounded by what was sent ({})",
        last.gaps
    );
    // Flown backwards at 0.9 m/s for its 4 s of simulated time, the vehicle would be metres
    // off its path; tracking as usual, it stays within the paper-sim's own errors.
    assert!(
        during <= 1.0,
        "the flood never took over: tracking error {during:.3} m (before {before:.3} m)"
    );
    assert!(
        failed.is_empty(),
        "services that did not stop cleanly: {failed:?}"
    );
}
