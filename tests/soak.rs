//! Soak: the four services on the real-time clock at `--speed 10` with periodic random SIGKILLs
//! of the controller, obstacle-gen and the logger (the test restarts each at once, as the
//! supervisor does; the plant is the vehicle and is never killed). It reports resident memory
//! over time, message loss and the recovery time of every kill.
//!
//! * `soak_short` (CI): 300 simulated seconds (~30 s wall), a kill every 5 s of wall time.
//! * `soak_long` (ignored; `deploy/soak.sh`): 30 simulated minutes, a kill every 5–15 s;
//!   `HEXA_SOAK_SIM_S`, `HEXA_SOAK_SPEED`, `HEXA_SOAK_SEED` override.

use hexa_msgs::{CommandMode, HealthState, ServiceKind, wall_ns};
use hexa_tests::observe::{Observer, Seen, iceoryx};
use hexa_tests::stack::{SERVICES, ServiceName, Stack, StackOptions, clearance, root};
use hexa_tests::unique;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

const GUARD: Duration = Duration::from_secs(60);

struct SoakOptions {
    sim_s: f64,
    speed: f64,
    seed: u64,
    /// Wall seconds between kills: min, max.
    every_s: (f64, f64),
}

/// What a kill cost.
#[derive(Debug)]
struct Recovery {
    victim: ServiceName,
    killed_s: f64,
    /// Simulated seconds from the restarted service's `ready` to normal operation.
    back_s: f64,
    /// Simulated seconds from the kill to normal operation (the whole outage, restart included).
    outage_s: f64,
}

struct SoakReport {
    recoveries: Vec<Recovery>,
    rss: Vec<(f64, BTreeMap<ServiceName, u64>)>,
    seen: Seen,
    log_files: Vec<std::path::PathBuf>,
    failed: Vec<ServiceName>,
    min_clearance: f64,
    violations: usize,
    failsafe_episodes: usize,
    /// Failsafe episodes: (start, end) in simulated time.
    failsafe: Vec<(f64, f64)>,
    /// Simulated times of the samples closer than r_safe.
    violation_times: Vec<f64>,
    /// Ticks whose state the controller refused (stale: it fell behind).
    refused: usize,
}

/// A seeded stream (SplitMix64) for the kill schedule.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The paper's scenario lengthened to `sim_s` (model paths made absolute).
fn long_scenario(dir: &std::path::Path, sim_s: f64) -> std::path::PathBuf {
    let models = root().join("deploy/models");
    let text = std::fs::read_to_string(root().join("deploy/scenarios/paper-sim.toml"))
        .expect("scenario")
        .replace("\"../models/", &format!("\"{}/", models.display()))
        .replacen("duration_s = 100.0", &format!("duration_s = {sim_s:.1}"), 1);
    let path = dir.join("soak.toml");
    std::fs::write(&path, text).expect("write scenario");
    path
}

/// Among the messages published after wall time `ready_ns`, the stamp of the earliest that
/// is normal; `fields` gives a message's (wall time, stamp, normal).
fn earliest_after<M>(
    msgs: &[M],
    ready_ns: u64,
    fields: impl Fn(&M) -> (u64, f64, bool),
) -> Option<f64> {
    msgs.iter()
        .rev()
        .map(&fields)
        .take_while(|&(wall_ns, _, _)| wall_ns > ready_ns)
        .filter(|&(_, _, normal)| normal)
        .last()
        .map(|(_, stamp_s, _)| stamp_s)
}

/// Waits until `victim` is back to normal after wall time `ready_ns`; returns the stamp.
fn back_to_normal(obs: &Observer, victim: ServiceName, ready_ns: u64) -> f64 {
    match victim {
        ServiceName::Controller => {
            obs.wait_for("tracking after a controller restart", GUARD, |s| {
                earliest_after(&s.command, ready_ns, |c| {
                    (
                        c.wall_ns,
                        c.stamp_s,
                        c.mode().is_ok_and(|m| m == CommandMode::Tracking),
                    )
                })
            })
        }
        ServiceName::ObstacleGen => {
            obs.wait_for("normal mode after an obstacle-gen restart", GUARD, |s| {
                earliest_after(&s.telemetry, ready_ns, |t| {
                    (t.wall_ns, t.stamp_s, t.degraded == 0)
                })
            })
        }
        // The logger: measured from its new file at the end (its heartbeat is once a second).
        _ => obs.with(Seen::now_s),
    }
}

fn soak(tag: &str, o: &SoakOptions) -> SoakReport {
    let mut rng = Rng(o.seed);
    let dir = hexa_tests::stack::tmp_dir(&format!("{tag}-scenario"));
    let scenario_path = long_scenario(&dir, o.sim_s);
    let opts = StackOptions {
        scenario: scenario_path.clone(),
        speed: o.speed,
        ..StackOptions::default()
    };
    let mut stack = Stack::new(tag, opts);
    let obs = Observer::start(iceoryx(&stack.domain), &unique(&format!("{tag}obs")));
    stack.start_all();
    let mut log_files = vec![stack.log_path().to_path_buf()];
    let mut recoveries = Vec::new();
    let mut rss = Vec::new();
    let mut next_kill =
        Instant::now() + Duration::from_secs_f64(rng.uniform(o.every_s.0, o.every_s.1));
    let mut next_rss = Instant::now();
    let end_s = o.sim_s - 2.0;
    while obs.with(Seen::now_s) < end_s {
        if Instant::now() >= next_rss {
            let t = obs.with(Seen::now_s);
            let sample: BTreeMap<_, _> = SERVICES
                .iter()
                .filter_map(|s| stack.rss_kb(*s).map(|kb| (*s, kb)))
                .collect();
            rss.push((t, sample));
            next_rss += Duration::from_secs(2);
        }
        if Instant::now() >= next_kill {
            let victim = [
                ServiceName::Controller,
                ServiceName::ObstacleGen,
                ServiceName::Logger,
            ][(rng.next() % 3) as usize];
            let killed_s = obs.with(Seen::now_s);
            stack.kill(victim);
            let ready = stack.start(victim);
            let ready_ns = wall_ns();
            let ready_s = obs.with(Seen::now_s);
            if victim == ServiceName::Logger {
                let path = ready
                    .split("→ ")
                    .nth(1)
                    .expect("log path")
                    .trim()
                    .to_string();
                log_files.push(path.into());
            }
            let back = back_to_normal(&obs, victim, ready_ns);
            recoveries.push(Recovery {
                victim,
                killed_s,
                back_s: back - ready_s,
                outage_s: back - killed_s,
            });
            next_kill =
                Instant::now() + Duration::from_secs_f64(rng.uniform(o.every_s.0, o.every_s.1));
        }
        std::thread::sleep(Duration::from_millis(20));
        assert!(
            SERVICES.iter().all(|s| stack.is_running(*s)),
            "every service still runs"
        );
    }
    let _ = stack.stop_logger();
    let failed = stack.stop_all();
    let seen = obs.finish();
    let scenario = hexa_scenario::Scenario::load(&scenario_path).expect("scenario");
    let (min_clearance, violations) = clearance(&scenario, &seen.true_state);
    // Entries into the failsafe (heartbeats repeat the state once a second).
    let failsafe: Vec<bool> = seen
        .health_of(ServiceKind::PlantSim)
        .map(|h| h.state().is_ok_and(|s| s == HealthState::Failsafe))
        .collect();
    let failsafe_episodes = failsafe.windows(2).filter(|w| !w[0] && w[1]).count();
    let mut episodes = Vec::new();
    let mut start = None;
    for h in seen.health_of(ServiceKind::PlantSim) {
        let fs = h.state().is_ok_and(|s| s == HealthState::Failsafe);
        match (fs, start) {
            (true, None) => start = Some(h.stamp_s),
            (false, Some(t0)) => {
                episodes.push((t0, h.stamp_s));
                start = None;
            }
            _ => {}
        }
    }
    let r_safe = scenario.spec.controller.nmpc.safety_radius_m;
    let mut obstacles = Vec::new();
    let violation_times: Vec<f64> = seen
        .true_state
        .iter()
        .filter(|x| {
            hexa_sim::obstacles_at(&scenario, x.stamp_s, &mut obstacles);
            obstacles.iter().any(|o| {
                let d = (0..3)
                    .map(|k| (x.x[k] - o.position[k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                d - o.radius < r_safe
            })
        })
        .map(|x| x.stamp_s)
        .collect();
    let refused = seen.refused_ticks();
    // The logger's outage: from its kill to the first true state in its next file.
    let mut logger_kills = recoveries
        .iter_mut()
        .filter(|x| x.victim == ServiceName::Logger);
    for f in log_files.iter().skip(1) {
        let Some(k) = logger_kills.next() else { break };
        if let Some(first) = hexa_log::read_log(f)
            .ok()
            .and_then(|l| l.true_state.first().copied())
        {
            k.outage_s = first.stamp_s - k.killed_s;
            k.back_s = f64::NAN;
        }
    }
    SoakReport {
        recoveries,
        rss,
        seen,
        log_files,
        failed,
        min_clearance,
        violations,
        failsafe_episodes,
        failsafe: episodes,
        violation_times,
        refused,
    }
}

/// Prints the report; returns the messages missing from the logs (the logger's outages).
fn print(tag: &str, r: &SoakReport) -> u64 {
    eprintln!("SOAK {tag}: RSS [kB] over simulated time");
    let step = (r.rss.len() / 12).max(1);
    for (t, sample) in r.rss.iter().step_by(step) {
        let cols: Vec<String> = sample.iter().map(|(k, v)| format!("{k} {v}")).collect();
        eprintln!("  t={t:7.1} s  {}", cols.join("  "));
    }
    let plant: Vec<u64> = r
        .rss
        .iter()
        .filter_map(|(_, s)| s.get(&ServiceName::PlantSim).copied())
        .collect();
    let (first, last, max) = (
        plant.first().copied().unwrap_or(0),
        plant.last().copied().unwrap_or(0),
        plant.iter().copied().max().unwrap_or(0),
    );
    eprintln!(
        "SOAK {tag}: plant-sim (never killed) RSS first {first} kB, last {last} kB, max {max} kB"
    );
    for victim in [
        ServiceName::Controller,
        ServiceName::ObstacleGen,
        ServiceName::Logger,
    ] {
        let kills: Vec<&Recovery> = r.recoveries.iter().filter(|x| x.victim == victim).collect();
        if kills.is_empty() {
            continue;
        }
        let v: Vec<f64> = kills.iter().map(|x| x.back_s).collect();
        let max = v.iter().copied().fold(f64::MIN, f64::max);
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let outage = kills.iter().map(|x| x.outage_s).fold(f64::MIN, f64::max);
        if victim == ServiceName::Logger {
            let mean = kills.iter().map(|x| x.outage_s).sum::<f64>() / kills.len() as f64;
            eprintln!(
                "SOAK {tag}: logger killed {} times; kill to the first message in its new file: mean {mean:.3} s, max {outage:.3} s (simulated)",
                kills.len()
            );
            continue;
        }
        eprintln!(
            "SOAK {tag}: {victim} killed {} times; back to normal after ready: mean {mean:.3} s, max {max:.3} s; kill to normal max {outage:.3} s (simulated)",
            v.len()
        );
    }
    for x in &r.recoveries {
        eprintln!(
            "  kill {:<12} at t={:7.1}  back {:.3} s after ready, {:.3} s after the kill",
            x.victim, x.killed_s, x.back_s, x.outage_s
        );
    }
    let stats: Vec<String> = r
        .seen
        .sequenced_stats()
        .map(|(n, s)| {
            format!(
                "{n} {}/{} gaps/restarts of {}",
                s.gaps, s.restarts, s.received
            )
        })
        .collect();
    eprintln!("SOAK {tag}: observer: {}", stats.join(", "));
    // The logs: true states across every file against what the observer saw.
    let mut logged = 0u64;
    for f in &r.log_files {
        if let Ok(l) = hexa_log::read_log(f) {
            logged += l.true_state.len() as u64;
        }
    }
    let seen = r.seen.true_state.len() as u64;
    let missing = seen.saturating_sub(logged);
    eprintln!(
        "SOAK {tag}: logs: {} files, {logged} of {seen} true states ({missing} missed during logger outages, {:.2} %)",
        r.log_files.len(),
        100.0 * missing as f64 / seen.max(1) as f64
    );
    if let Some(l) = hexa_report::control_loop_latency(&r.seen.health) {
        eprintln!(
            "SOAK {tag}: control-loop latency (the plant process that measured the most commands): p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms over {} commands",
            l.p50, l.p99, l.max, l.commands
        );
    }
    eprintln!(
        "SOAK {tag}: plant failsafe episodes {}, min clearance {:.3} m, safety violations {} samples, services not exiting 0: {:?}",
        r.failsafe_episodes, r.min_clearance, r.violations, r.failed
    );
    let eps: Vec<String> = r
        .failsafe
        .iter()
        .map(|(a, b)| format!("{a:.1}-{b:.1}"))
        .collect();
    eprintln!("SOAK {tag}: failsafe episodes (t): {}", eps.join(" "));
    let mut spans: Vec<(f64, f64)> = Vec::new();
    for &t in &r.violation_times {
        match spans.last_mut() {
            Some(s) if t - s.1 < 0.5 => s.1 = t,
            _ => spans.push((t, t)),
        }
    }
    let spans: Vec<String> = spans
        .iter()
        .map(|(a, b)| format!("{a:.2}-{b:.2}"))
        .collect();
    eprintln!(
        "SOAK {tag}: closer than r_safe at (t): {}; stale states refused {}",
        spans.join(" "),
        r.refused
    );
    missing
}

/// Invariants that hold however loaded the machine is.
fn assert_invariants(r: &SoakReport) {
    assert!(
        r.failed.is_empty(),
        "services exited non-zero: {:?}",
        r.failed
    );
    let [true_state, state, ..] = &r.seen.stats;
    assert_eq!(
        (true_state.gaps, true_state.restarts),
        (0, 0),
        "the plant's true state reaches the observer whole"
    );
    assert_eq!((state.gaps, state.restarts), (0, 0), "measured state whole");
    assert!(r.seen.true_state.iter().all(|s| s.is_finite()));
    for f in &r.log_files {
        let l = hexa_log::read_log(f).expect("every log file reads");
        let seqs: Vec<u64> = l.true_state.iter().map(|m| m.seq).collect();
        assert!(
            seqs.windows(2).all(|w| w[1] == w[0] + 1),
            "{}: in order, nothing missing within a file",
            f.display()
        );
    }
    assert!(!r.recoveries.is_empty(), "the soak killed something");
}

#[test]
fn soak_short() {
    let r = soak(
        "soakshort",
        &SoakOptions {
            sim_s: 300.0,
            speed: 10.0,
            seed: 8,
            every_s: (4.0, 6.0),
        },
    );
    print("short", &r);
    assert_invariants(&r);
}

#[test]
#[ignore = "30 simulated minutes (~3.5 min wall): deploy/soak.sh"]
fn soak_long() {
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let r = soak(
        "soaklong",
        &SoakOptions {
            sim_s: env("HEXA_SOAK_SIM_S", 1800.0),
            speed: env("HEXA_SOAK_SPEED", 10.0),
            seed: env("HEXA_SOAK_SEED", 1.0) as u64,
            every_s: (5.0, 15.0),
        },
    );
    print("long", &r);
    assert_invariants(&r);
}
