//! The controller service: runs the NMPC on each new measured state and publishes the command
//! and its telemetry.
//!
//! * A non-finite or implausible state (beyond [`STATE_LIMITS`]), or (real time) one older than
//!   `--max-state-age-s`, is refused: nothing is commanded, so the plant's watchdog takes over;
//!   the refusal is published as telemetry.
//! * Lockstep: it waits for the obstacle set stamped with the state's time, so the run is
//!   deterministic. Real time: it uses the newest set; when that is older than
//!   `--obstacle-timeout-s` it keeps predicting the last known obstacles from their velocity,
//!   grows their radius by `--stale-margin-rate` × age, and reports degraded mode.
//! * Real time: no state for longer than `--max-state-age-s` (the plant is gone or hung) is
//!   reported as degraded health at once; nothing is commanded until states return.
//! * After a gap in its commands longer than the plant's watchdog timeout
//!   (`--plant-command-timeout-s`), or when the state's time goes back (a restarted plant), the
//!   plant has been hovering: the next plan starts from a zero last command (the rate limit
//!   holds against what the plant really applied, not the command from before the gap).
//! * Started into a flight (its first state stamped later than the plant's watchdog timeout:
//!   a restarted controller, or one that came up late), its reference starts at the pose
//!   nearest the vehicle, searched from the start to now (the latest of equals), instead of
//!   chasing the reference's clock; it says so on stdout (`reference: joined the flight …`).
//! * In a fleet (a scenario with `[[vehicles]]`, this one chosen by `--vehicle`), it plans
//!   among the other vehicles' plans ([`fleet_link`]) and announces its own after every tick
//!   it answers (where it is, when the tick failed).

#![warn(missing_docs)]

pub mod fleet_link;

use fleet_link::FleetLink;
use hexa_bus::{Bus, VehicleId, topics};
use hexa_convert::{self as convert, TickMeta};
use hexa_model::{Input, State};
use hexa_msgs::{HealthState, ObstacleSet, ServiceKind};
use hexa_nmpc::{Deadline, ObstacleEstimate};
use hexa_service::{Clock, Heartbeat, ServiceArgs, StopFlag, defaults};
use hexa_sim::ControllerRunner;
use std::time::{Duration, Instant};

/// controller — the NMPC.
#[derive(Debug, clap::Parser)]
#[command(name = hexa_service::ServiceName::Controller.as_str(), version, about)]
pub struct Args {
    /// Common service flags.
    #[command(flatten)]
    pub common: ServiceArgs,
    /// Real time: refuse states older than this \[s, simulated time\].
    #[arg(long, default_value_t = defaults::MAX_STATE_AGE_S)]
    pub max_state_age_s: f64,
    /// Real time: obstacle data older than this \[s, simulated\] puts the controller in degraded mode.
    #[arg(long, default_value_t = defaults::OBSTACLE_TIMEOUT_S)]
    pub obstacle_timeout_s: f64,
    /// Degraded mode: obstacle radii grow by this rate × the data's age \[m/s\].
    #[arg(long, default_value_t = defaults::STALE_MARGIN_RATE)]
    pub stale_margin_rate: f64,
    /// The plant's watchdog timeout \[s, simulated\]: after a longer gap in the commands the
    /// plant has hovered, so planning restarts from a zero last command.
    #[arg(long, default_value_t = defaults::COMMAND_TIMEOUT_S)]
    pub plant_command_timeout_s: f64,
    /// Real time: wall seconds to wait for the obstacle set stamped with the state's time
    /// before planning on the newest one.
    #[arg(long, default_value_t = defaults::OBSTACLE_GRACE_S)]
    pub obstacle_grace_s: f64,
    /// Lockstep: wall seconds to wait for the obstacle set of a state.
    #[arg(long, default_value_t = defaults::LOCKSTEP_WAIT_S)]
    pub lockstep_wait_s: f64,
}

/// Magnitudes beyond which a finite state is refused as implausible: position \[m\], yaw
/// \[rad\], body velocities \[m/s\], yaw rate \[rad/s\]. Far outside any flight, well inside
/// what the NMPC's arithmetic survives.
pub const STATE_LIMITS: [f64; 8] = [1e4, 1e4, 1e4, 1e3, 100.0, 100.0, 100.0, 100.0];

/// True when every component is within [`STATE_LIMITS`] (false for NaN).
pub fn plausible(x: &[f64; 8]) -> bool {
    x.iter().zip(STATE_LIMITS).all(|(v, l)| v.abs() <= l)
}

/// The vehicles of the scenario at `path` when it is a fleet's (empty otherwise).
fn fleet_vehicles(path: &std::path::Path) -> anyhow::Result<Vec<VehicleId>> {
    let scenario = hexa_scenario::Scenario::load(path)?;
    scenario
        .spec
        .vehicles
        .iter()
        .map(|v| Ok(VehicleId::new(&v.id)?))
        .collect()
}

/// Runs until SIGINT/SIGTERM.
pub fn run(args: &Args) -> anyhow::Result<()> {
    hexa_bus::quiet_iceoryx_logs();
    args.common.validate()?;
    let stop = StopFlag::install()?;
    let mut scenario = args.common.vehicle_scenario()?;
    let lockstep = args.common.clock == Clock::Lockstep;
    if !lockstep {
        // A tick must end well within one period of wall time at this speed.
        let nmpc = &mut scenario.spec.controller.nmpc;
        let budget = 0.5 * scenario.spec.run.period_s / args.common.speed;
        nmpc.max_solve_time_s = nmpc.max_solve_time_s.min(budget);
    }
    let mut controller = ControllerRunner::new(&scenario)?;
    let bus_config = args.common.bus_config()?;
    let bus = Bus::open(&bus_config, hexa_service::ServiceName::Controller.as_str())?;
    let mut states = bus.subscriber(topics::STATE)?;
    let mut obstacle_sub = bus.subscriber(topics::OBSTACLES)?;
    let mut commands = bus.publisher(topics::COMMAND)?;
    let mut telemetry = bus.publisher(topics::TELEMETRY)?;
    let mut plans = bus.publisher(topics::PLAN)?;
    let (sample_time_s, radius_m) = (
        scenario.spec.controller.nmpc.sample_time_s,
        scenario.spec.plant.radius_m,
    );
    let fleet_ids = fleet_vehicles(&args.common.scenario)?;
    let mut fleet = if fleet_ids.is_empty() {
        None
    } else {
        Some(FleetLink::open(
            &bus,
            &bus_config.vehicle,
            &fleet_ids,
            radius_m,
            scenario.spec.run.period_s,
        )?)
    };
    let mut heartbeat = Heartbeat::new(&bus, ServiceKind::Controller)?;
    let deadline = if lockstep {
        Deadline::IterationsOnly
    } else {
        Deadline::WallClock
    };
    let mut obstacles: Option<ObstacleSet> = None;
    let mut estimates: Vec<ObstacleEstimate> = Vec::new();
    let mut last_command = Input::zeros();
    // Stamp of the state the last command answered.
    let mut last_command_s: Option<f64> = None;
    let mut last_state_s = 0.0;
    let (mut seq, mut tel_seq, mut plan_seq) = (0u64, 0u64, 0u64);
    let mut health = HealthState::Starting;
    let mut was_cut_off = false;
    let mut first_state = true;
    let source = hexa_msgs::new_source_id();
    let among = match &fleet {
        Some(f) => format!(
            ", vehicle {} among {}",
            bus_config.vehicle,
            f.others()
                .map(VehicleId::as_str)
                .collect::<Vec<_>>()
                .join(" ")
        ),
        None => String::new(),
    };
    println!(
        "ready: controller ({} backend), clock {:?}, command source {source:#010x}{among}",
        controller.nmpc().backend_name(),
        args.common.clock
    );
    while !stop.is_set() {
        let fleet_stats = fleet.as_ref().map(FleetLink::stats);
        let mut links = vec![states.stats(), obstacle_sub.stats()];
        links.extend(fleet_stats.as_ref());
        heartbeat.beat(last_state_s, health, &links, commands.published())?;
        // Real time: look for silence four times per state-age limit.
        let wait_ms = if lockstep {
            100.0
        } else {
            250.0 * args.max_state_age_s / args.common.speed
        };
        let wait = Duration::from_secs_f64(wait_ms.clamp(1.0, 100.0) * 1e-3);
        let Some(mut state) = states.recv_timeout(wait)? else {
            // No state within the age limit: the plant is gone or hung.
            let silent = states
                .latest()
                .is_none_or(|(_, at)| at.as_secs_f64() * args.common.speed > args.max_state_age_s);
            if !lockstep && silent && health != HealthState::Starting {
                health = HealthState::Degraded;
            }
            continue;
        };
        if !lockstep {
            // Behind? Act on the newest state, never on a backlog.
            if let Some(newer) = states.drain()? {
                state = newer;
            }
        }
        let t = state.stamp_s;
        if t.is_finite() {
            last_state_s = t;
        }
        let age_s =
            hexa_msgs::wall_ns().saturating_sub(state.wall_ns) as f64 * 1e-9 * args.common.speed;
        let stale = !lockstep && age_s > args.max_state_age_s;
        if !state.is_finite() || !plausible(&state.x) || stale {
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
        } else {
            if let Some(o) = obstacle_sub.drain()? {
                obstacles = Some(o);
            }
            // obstacle-gen answers the same state: a moment's wait for its set beats planning
            // on last period's (a fast solve otherwise wins that race most ticks).
            let grace = if args.obstacle_grace_s.is_finite() {
                args.obstacle_grace_s.clamp(0.0, 1.0)
            } else {
                0.0
            };
            let grace_until = Instant::now() + Duration::from_secs_f64(grace);
            while obstacles.is_none_or(|o| o.stamp_s < t) && !stop.is_set() {
                let left = grace_until.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    break;
                }
                if let Some(o) = obstacle_sub.recv_timeout(left)? {
                    obstacles = Some(o);
                }
            }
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
        if std::mem::take(&mut first_state) && t > args.plant_command_timeout_s {
            // Started (or restarted) into a flight: the plant's watchdog has been holding the
            // vehicle without this process, so the reference starts at the pose nearest where
            // the vehicle is, not where the clock has run on to (the rule of a cut-off's end).
            let here = [measured[0], measured[1], measured[2]];
            let added = controller.resume_reference(0.0, t, here);
            println!(
                "reference: joined the flight at t = {t:.3} s, {added:.3} s behind the clock (the pose nearest the vehicle)"
            );
        }
        if last_command_s.is_some_and(|tc| t - tc > args.plant_command_timeout_s + 1e-9 || t < tc) {
            // The plant's watchdog has been hovering (zero command) since the gap.
            last_command = Input::zeros();
        }
        if let Some(f) = fleet.as_mut() {
            if lockstep {
                let wait = Duration::from_secs_f64(args.lockstep_wait_s);
                for v in f.gather_lockstep(t, wait, &stop)? {
                    eprintln!("controller: t = {t}: no plan from vehicle {v}; it goes stale");
                }
            } else {
                f.gather_realtime(t, state.wall_ns, args.common.speed)?;
            }
        }
        // Real time, every other vehicle silent: this vehicle has lost the fleet (its link or
        // the router), and the others, as they see it, hover where its plan put it. It must not
        // fly on among plans that no longer tell where they are: no command, so its plant's
        // failsafe stops it, and it announces where it is until they are heard again.
        let cut_off = !lockstep && fleet.as_ref().is_some_and(|f| f.cut_off(t));
        if cut_off != was_cut_off {
            was_cut_off = cut_off;
            if cut_off {
                eprintln!(
                    "controller: t = {t:.2} s: no plan from any other vehicle for over {} s: no commands (the plant's failsafe stops the vehicle) until they are heard again",
                    hexa_fleet::PeerSettings::default().hover_after_s
                );
            } else {
                // The vehicle stopped where the failsafe left it: its reference resumes from
                // there, not from where it has flown on to meanwhile.
                let paused_from_s = last_command_s.unwrap_or(t);
                let here = [measured[0], measured[1], measured[2]];
                let added = controller.resume_reference(paused_from_s, t, here);
                eprintln!(
                    "controller: t = {t:.2} s: the other vehicles are heard again: planning resumes, the reference {added:.2} s later than before ({:.2} s behind the clock)",
                    controller.reference_clock().lag_s()
                );
            }
        }
        if cut_off {
            let meta = TickMeta {
                stamp_s: t,
                seq: plan_seq,
                state_seq: state.seq,
                obstacle_age_s: 0.0,
                degraded: true,
            };
            let here = [measured[0], measured[1], measured[2]];
            if let Some(plan) = convert::announced_plan(None, here, &meta, sample_time_s, radius_m)
            {
                plans.publish(&plan)?;
                plan_seq += 1;
            }
            health = HealthState::Degraded;
            continue;
        }
        let mut paths = Vec::new();
        if let Some(f) = &fleet {
            f.paths(t, &mut paths);
        }
        let outcome =
            controller.tick_among(t, measured, last_command, &estimates, &paths, deadline);
        if fleet.is_some() {
            // Announce the plan (or, without one, where the vehicle is) to the others.
            let meta = TickMeta {
                stamp_s: t,
                seq: plan_seq,
                state_seq: state.seq,
                obstacle_age_s: 0.0,
                degraded: false,
            };
            let here = [measured[0], measured[1], measured[2]];
            if let Some(plan) = convert::announced_plan(
                controller.nmpc().plan_made_at(t),
                here,
                &meta,
                sample_time_s,
                radius_m,
            ) {
                plans.publish(&plan)?;
                plan_seq += 1;
            }
        }
        match outcome {
            Ok(r) => {
                let cmd = convert::command(
                    r.command.into(),
                    convert::mode(r.telemetry.mode),
                    seq,
                    t,
                    state.seq,
                    state.wall_ns,
                    source,
                );
                if !cmd.is_finite() {
                    // Never hand the plant a NaN: its watchdog hovers instead.
                    eprintln!("controller: tick at t = {t}: non-finite command withheld");
                    health = HealthState::Degraded;
                    continue;
                }
                commands.publish(&cmd)?;
                seq += 1;
                last_command = r.command;
                last_command_s = Some(t);
                let meta = TickMeta {
                    stamp_s: t,
                    seq: tel_seq,
                    state_seq: state.seq,
                    obstacle_age_s: obstacle_age_s.min(1e9),
                    degraded,
                };
                telemetry.publish(&convert::telemetry(&r.telemetry, &meta))?;
                // Plans count on their own: a refused tick has telemetry but no plan.
                let plan_meta = TickMeta {
                    seq: plan_seq,
                    ..meta
                };
                if let Some(plan) = controller
                    .nmpc()
                    .plan()
                    .filter(|_| fleet.is_none())
                    .and_then(|p| convert::plan(p, &plan_meta, sample_time_s, radius_m))
                {
                    plans.publish(&plan)?;
                    plan_seq += 1;
                }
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
