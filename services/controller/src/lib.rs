//! The controller service: runs the NMPC on each new measured state and publishes the command
//! and its telemetry.
//!
//! * A non-finite state, or (real time) one older than `--max-state-age-s`, is refused: nothing
//!   is commanded, so the plant's watchdog takes over; the refusal is published as telemetry.
//! * Lockstep: it waits for the obstacle set stamped with the state's time, so the run is
//!   deterministic. Real time: it uses the newest set; when that is older than
//!   `--obstacle-timeout-s` it keeps predicting the last known obstacles from their velocity,
//!   grows their radius by `--stale-margin-rate` × age, and reports degraded mode.

#![warn(missing_docs)]

use hexa_bus::{Bus, topics};
use hexa_model::{Input, State};
use hexa_msgs::{HealthState, ObstacleSet, ServiceKind};
use hexa_nmpc::{Deadline, ObstacleEstimate};
use hexa_service::convert::{self, TickMeta};
use hexa_service::{Clock, Heartbeat, ServiceArgs, StopFlag};
use hexa_sim::ControllerRunner;
use std::time::{Duration, Instant};

/// controller — the NMPC.
#[derive(Debug, clap::Parser)]
#[command(name = "controller", version, about)]
pub struct Args {
    /// Common service flags.
    #[command(flatten)]
    pub common: ServiceArgs,
    /// Real time: refuse states older than this \[s, simulated time\].
    #[arg(long, default_value_t = 0.25)]
    pub max_state_age_s: f64,
    /// Real time: obstacle data older than this \[s, simulated\] puts the controller in degraded mode.
    #[arg(long, default_value_t = 0.5)]
    pub obstacle_timeout_s: f64,
    /// Degraded mode: obstacle radii grow by this rate × the data's age \[m/s\].
    #[arg(long, default_value_t = 0.3)]
    pub stale_margin_rate: f64,
    /// Lockstep: wall seconds to wait for the obstacle set of a state.
    #[arg(long, default_value_t = 10.0)]
    pub lockstep_wait_s: f64,
}

/// Runs until SIGINT/SIGTERM.
pub fn run(args: &Args) -> anyhow::Result<()> {
    hexa_bus::quiet_iceoryx_logs();
    args.common.validate()?;
    let stop = StopFlag::install()?;
    let mut scenario = args.common.load_scenario()?;
    let lockstep = args.common.clock == Clock::Lockstep;
    if !lockstep {
        // A tick must end well within one period of wall time at this speed.
        let nmpc = &mut scenario.spec.controller.nmpc;
        let budget = 0.5 * scenario.spec.run.period_s / args.common.speed;
        nmpc.max_solve_time_s = nmpc.max_solve_time_s.min(budget);
    }
    let mut controller = ControllerRunner::new(&scenario)?;
    let bus = Bus::open(&args.common.bus_config()?, "controller")?;
    let mut states = bus.subscriber(topics::STATE)?;
    let mut obstacle_sub = bus.subscriber(topics::OBSTACLES)?;
    let mut commands = bus.publisher(topics::COMMAND)?;
    let mut telemetry = bus.publisher(topics::TELEMETRY)?;
    let mut heartbeat = Heartbeat::new(&bus, ServiceKind::Controller)?;
    let deadline = if lockstep {
        Deadline::IterationsOnly
    } else {
        Deadline::WallClock
    };
    let mut obstacles: Option<ObstacleSet> = None;
    let mut estimates: Vec<ObstacleEstimate> = Vec::new();
    let mut last_command = Input::zeros();
    let (mut seq, mut tel_seq) = (0u64, 0u64);
    let mut health = HealthState::Starting;
    println!(
        "ready: controller ({} backend), clock {:?}",
        controller.nmpc().backend_name(),
        args.common.clock
    );
    while !stop.is_set() {
        heartbeat.beat(
            0.0,
            health,
            &[states.stats(), obstacle_sub.stats()],
            commands.published(),
        )?;
        let Some(mut state) = states.recv_timeout(Duration::from_millis(100))? else {
            continue;
        };
        if !lockstep {
            // Behind? Act on the newest state, never on a backlog.
            if let Some(newer) = states.drain()? {
                state = newer;
            }
        }
        let t = state.stamp_s;
        let age_s =
            hexa_msgs::wall_ns().saturating_sub(state.wall_ns) as f64 * 1e-9 * args.common.speed;
        let stale = !lockstep && age_s > args.max_state_age_s;
        if !state.is_finite() || stale {
            let m = convert::refused_telemetry(&TickMeta {
                stamp_s: if t.is_finite() { t } else { 0.0 },
                seq: tel_seq,
                state_seq: state.seq,
                obstacle_age_s: 0.0,
                degraded: false,
            });
            telemetry.publish(&m)?;
            tel_seq += 1;
            health = HealthState::Degraded;
            continue;
        }
        if lockstep {
            let wait_until = Instant::now() + Duration::from_secs_f64(args.lockstep_wait_s);
            while obstacles.is_none_or(|o| o.stamp_s < t)
                && Instant::now() < wait_until
                && !stop.is_set()
            {
                if let Some(o) = obstacle_sub.recv_timeout(Duration::from_millis(100))? {
                    obstacles = Some(o);
                }
            }
        } else if let Some(o) = obstacle_sub.drain()? {
            obstacles = Some(o);
        }
        let (obstacle_age_s, degraded) = match &obstacles {
            Some(o) => {
                let age = (t - o.stamp_s).max(0.0);
                let degraded = !lockstep && age > args.obstacle_timeout_s;
                let inflate = if degraded {
                    args.stale_margin_rate * age
                } else {
                    0.0
                };
                convert::estimates(o, inflate, &mut estimates);
                (age, degraded)
            }
            None => {
                estimates.clear();
                (f64::INFINITY, !lockstep)
            }
        };
        let measured = State::from(state.x);
        match controller.tick(t, measured, last_command, &estimates, deadline) {
            Ok(r) => {
                let cmd = convert::command(
                    r.command.into(),
                    convert::mode(r.telemetry.mode),
                    seq,
                    t,
                    state.seq,
                    state.wall_ns,
                );
                commands.publish(&cmd)?;
                seq += 1;
                last_command = r.command;
                let meta = TickMeta {
                    stamp_s: t,
                    seq: tel_seq,
                    state_seq: state.seq,
                    obstacle_age_s: obstacle_age_s.min(1e9),
                    degraded,
                };
                telemetry.publish(&convert::telemetry(&r.telemetry, &meta))?;
                tel_seq += 1;
                health = if degraded {
                    HealthState::Degraded
                } else {
                    HealthState::Ok
                };
            }
            Err(e) => {
                eprintln!("controller: tick at t = {t}: {e}");
                health = HealthState::Degraded;
            }
        }
    }
    Ok(())
}
