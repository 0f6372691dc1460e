//! The plant simulator service: integrates the scenario's plant model (RK4 at the plant
//! substep) from the commands it receives, with the scenario's wind; publishes the measured
//! state (with the scenario's noise) each control period on `state` and the true state each
//! substep on `true_state`.
//!
//! **Watchdog**: without a valid command (finite, known mode) for `--command-timeout-s`
//! (default 0.3 s of simulated time) it brakes the vehicle to a stop and hovers — failsafe
//! (`--failsafe zero-velocity`: zero velocity at once, and the vehicle coasts; see
//! `failsafe.rs`) — and says so in its health message and on stdout (`failsafe: hover from
//! t = …`, `failsafe: commands again at t = …`); tracking resumes as soon as fresh commands
//! return. A non-finite command is counted and ignored: NaN never reaches the integrator.
//!
//! **Envelope and source** (`hexa_service::CommandGate`): commands are bounded to the
//! scenario's input limits and rate limits (absurd values refused), and one source commands at
//! a time — a second one is refused, counted as foreign and makes the health `degraded` while
//! it lasts; the source in control loses it only by falling silent for the command timeout.
//! The counts (refused, clamped, foreign, sources) are in every heartbeat.
//!
//! **Control-loop latency**: each command carries the wall stamp of the state it answers; the
//! plant measures the time to its arrival (solve and both transports included), prints the
//! figures at the end and publishes them in every heartbeat, so the log and `hexa run`'s
//! summary and metrics have them.
//!
//! **As a MAVLink vehicle** (`--mavlink ENDPOINT`): a simulated PX4 flies the plant and
//! speaks MAVLink 2 instead of reading `command` and publishing `state` (see
//! `mavlink_vehicle.rs` and `autopilot.rs`); `true_state` and `health` stay on the bus.
//!
//! **Clocks**: `lockstep` publishes state k and waits for the command answering it before
//! integrating the period (a missing answer after `--lockstep-wait-s` wall seconds counts as
//! a timeout: hover); `realtime` paces substeps on the wall clock (× `--speed`) and applies the
//! newest command from its arrival. A plant process that was descheduled for longer than
//! `--max-lag-ms` does not integrate the missed substeps in a burst (blind to commands, 5× as
//! long in simulated time at `--speed 5`): its clock slips, and the slip is reported.

#![warn(missing_docs)]

mod autopilot;
mod failsafe;
mod loop_latency;
mod mavlink_vehicle;
mod pacer;

pub use failsafe::{BRAKE_GAIN, Failsafe};
pub use mavlink_vehicle::MavlinkArgs;

use hexa_bus::{Bus, topics};
use hexa_model::{Input, State};
use hexa_msgs::{Health, HealthState, ServiceKind, StateSource, VehicleState, VelocityCommand};
use hexa_service::{
    Clock, CommandEnvelope, CommandGate, Heartbeat, ServiceArgs, StopFlag, Verdict, defaults,
};
use hexa_sim::{PlantRunner, TrueSample};
use loop_latency::LoopLatency;
use pacer::Pacer;
use std::time::{Duration, Instant};

/// plant-sim — the simulated hexacopter.
#[derive(Debug, clap::Parser)]
#[command(name = hexa_service::ServiceName::PlantSim.as_str(), version, about)]
pub struct Args {
    /// Common service flags.
    #[command(flatten)]
    pub common: ServiceArgs,
    /// The failsafe after this long without a valid command \[s, simulated time\].
    #[arg(long, default_value_t = defaults::COMMAND_TIMEOUT_S)]
    pub command_timeout_s: f64,
    /// The failsafe: brake to a stop, then hover; or command zero velocity at once (coast).
    /// (With --mavlink the simulated autopilot's offboard-loss hold applies instead.)
    #[arg(long, value_enum, default_value_t = Failsafe::Brake)]
    pub failsafe: Failsafe,
    /// Lockstep: wall seconds to wait for the command of a tick before treating it as missing.
    #[arg(long, default_value_t = defaults::LOCKSTEP_WAIT_S)]
    pub lockstep_wait_s: f64,
    /// Real time: when the plant finds itself this many wall milliseconds behind its
    /// schedule (its process was descheduled), it re-bases its clock instead of integrating the
    /// missed substeps in a burst that no command could answer; the slip is reported.
    #[arg(long, default_value_t = 2.0)]
    pub max_lag_ms: f64,
    /// Seconds to stay after the last message so subscribers can drain.
    #[arg(long, default_value_t = 1.0)]
    pub linger_s: f64,
    /// The simulated autopilot (MAVLink instead of the bus).
    #[command(flatten)]
    pub mavlink: MavlinkArgs,
}

/// What the watchdog decided.
struct Watchdog {
    timeout_s: f64,
    last_valid_s: f64,
    command: Input,
    failsafe: Failsafe,
    input_max: [f64; 4],
    gate: CommandGate,
    /// Control-loop latency: state publication → command received.
    latency: LoopLatency,
    /// Since when the failsafe holds (simulated time), while it does.
    failsafe_since_s: Option<f64>,
    /// Failsafe episodes so far and their simulated time in all.
    failsafe_episodes: u64,
    failsafe_s: f64,
}

impl Watchdog {
    fn new(timeout_s: f64, failsafe: Failsafe, envelope: CommandEnvelope) -> Self {
        Self {
            timeout_s,
            last_valid_s: 0.0,
            command: Input::zeros(),
            failsafe,
            input_max: envelope.input_max,
            gate: CommandGate::new(envelope, timeout_s),
            latency: LoopLatency::new(),
            failsafe_since_s: None,
            failsafe_episodes: 0,
            failsafe_s: 0.0,
        }
    }

    /// Notes whether the failsafe holds at `now_s`, and says on stdout when it begins and
    /// ends (`failsafe: …` lines a supervisor or test can read beside `ready`).
    fn observe(&mut self, failsafe: bool, now_s: f64) {
        match (self.failsafe_since_s, failsafe) {
            (None, true) => {
                self.failsafe_since_s = Some(now_s);
                self.failsafe_episodes += 1;
                println!(
                    "failsafe: hover from t = {now_s:.2} s (no valid command since t = {:.2} s)",
                    self.last_valid_s
                );
            }
            (Some(since), false) => {
                self.failsafe_since_s = None;
                self.failsafe_s += now_s - since;
                println!(
                    "failsafe: commands again at t = {now_s:.2} s after {:.2} s of hover",
                    now_s - since
                );
            }
            _ => {}
        }
    }

    /// Failsafe episodes and their simulated time in all, up to `now_s`.
    fn failsafe_totals(&self, now_s: f64) -> (u64, f64) {
        let open = self.failsafe_since_s.map_or(0.0, |since| now_s - since);
        (self.failsafe_episodes, self.failsafe_s + open)
    }

    /// Takes a command if the gate lets it through (bounded); true when it did.
    fn offer(&mut self, c: &VelocityCommand, now_s: f64) -> bool {
        if now_s - self.last_valid_s > self.timeout_s + 1e-9 {
            // The plant has been in its failsafe (braked to rest, then zero): the next step
            // is limited from zero, as the controller assumes after such a gap.
            self.gate.hovering();
        }
        match self.gate.offer(c, now_s) {
            Verdict::Accepted {
                u, took_control, ..
            } => {
                if took_control {
                    eprintln!(
                        "plant-sim: t = {now_s:.2} s: command source {:#010x} in control",
                        c.source
                    );
                }
                if c.state_wall_ns > 0 {
                    let now = hexa_msgs::wall_ns();
                    self.latency.record(now.saturating_sub(c.state_wall_ns));
                }
                self.command = Input::from(u);
                self.last_valid_s = now_s;
                true
            }
            Verdict::Refused(why) => {
                let c = self.gate.counts();
                if (c.refused + c.foreign).is_power_of_two() {
                    eprintln!(
                        "plant-sim: t = {now_s:.2} s: command refused ({why}); {} refused, {} foreign so far",
                        c.refused, c.foreign
                    );
                }
                false
            }
        }
    }

    /// The command to apply now from the true state `x`, and whether the failsafe is active.
    fn apply(&self, now_s: f64, x: &State) -> (Input, bool) {
        if now_s - self.last_valid_s > self.timeout_s + 1e-9 {
            (self.failsafe.input(x, &self.input_max), true)
        } else {
            (self.command, false)
        }
    }

    /// The health the watchdog's decision implies: failsafe, degraded while a second source
    /// is commanding, else ok.
    fn health_state(&self, failsafe: bool, now_s: f64) -> HealthState {
        if failsafe {
            HealthState::Failsafe
        } else if self.gate.contested(now_s) {
            HealthState::Degraded
        } else {
            HealthState::Ok
        }
    }

    /// The service's own figures in a heartbeat: latency and the gate's counts.
    fn fill(&self, h: &mut Health) {
        self.latency.fill(h);
        let c = self.gate.counts();
        h.command_sources = c.sources;
        h.refused = c.refused;
        h.clamped = c.clamped;
        h.foreign = c.foreign;
    }
}

/// The plant's command envelope: the scenario's input and rate limits (those the NMPC obeys).
pub fn envelope(scenario: &hexa_scenario::Scenario) -> CommandEnvelope {
    let nmpc = &scenario.spec.controller.nmpc;
    CommandEnvelope {
        input_max: nmpc.input_max,
        rate_max: nmpc.input_rate_max,
    }
}

/// Runs the plant until the scenario's end (or SIGINT/SIGTERM).
pub fn run(args: &Args) -> anyhow::Result<()> {
    hexa_bus::quiet_iceoryx_logs();
    args.common.validate()?;
    if let Some(endpoint) = &args.mavlink.mavlink {
        return mavlink_vehicle::run(args, endpoint);
    }
    let stop = StopFlag::install()?;
    let scenario = args.common.vehicle_scenario()?;
    let bus = Bus::open(
        &args.common.bus_config()?,
        hexa_service::ServiceName::PlantSim.as_str(),
    )?;
    let mut state_pub = bus.publisher(topics::STATE)?;
    let mut true_pub = bus.publisher(topics::TRUE_STATE)?;
    let mut commands = bus.subscriber(topics::COMMAND)?;
    let mut heartbeat = Heartbeat::new(&bus, ServiceKind::PlantSim)?;
    let mut plant = PlantRunner::new(&scenario)?;
    let period = scenario.spec.run.period_s;
    let h = scenario.spec.run.plant_substep_s;
    let substeps = plant.substeps_per_period();
    let ticks = scenario.ticks();
    let mut watchdog = Watchdog::new(args.command_timeout_s, args.failsafe, envelope(&scenario));
    let mut true_seq = 0u64;
    let mut publish_true = |s: TrueSample, p: &mut hexa_bus::Publisher<VehicleState>| {
        let m = VehicleState::new(s.t_s, true_seq, s.x.into(), StateSource::True);
        true_seq += 1;
        p.publish(&m)
    };
    println!(
        "ready: plant-sim, {ticks} ticks of {period} s, clock {:?}",
        args.common.clock
    );
    let mut pacer = Pacer::new(args.common.speed, args.max_lag_ms);
    for k in 0..ticks {
        if stop.is_set() {
            break;
        }
        let t = k as f64 * period;
        let measured = plant.measure();
        let state = VehicleState::new(t, k as u64, measured.into(), StateSource::Measured);
        state_pub.publish(&state)?;
        match args.common.clock {
            Clock::Lockstep => {
                let deadline = Instant::now() + Duration::from_secs_f64(args.lockstep_wait_s);
                loop {
                    let left = deadline.saturating_duration_since(Instant::now());
                    match commands.recv_timeout(left.min(Duration::from_millis(200)))? {
                        // The answer to this state from the source in control (another
                        // source's is refused and the wait goes on).
                        Some(c) if c.state_seq == k as u64 && watchdog.offer(&c, t) => break,
                        Some(_) => {} // an answer to an older state
                        None if Instant::now() >= deadline || stop.is_set() => break,
                        None => {}
                    }
                }
                let (u, failsafe) = watchdog.apply(t, &plant.true_sample().x);
                watchdog.observe(failsafe, t);
                let mut err = Ok(());
                plant.advance_period(&u, |s| {
                    if err.is_ok() {
                        err = publish_true(s, &mut true_pub);
                    }
                });
                err?;
                heartbeat.beat_with(
                    t,
                    watchdog.health_state(failsafe, t),
                    &[commands.stats()],
                    state_pub.published(),
                    |h| watchdog.fill(h),
                )?;
            }
            Clock::Realtime => {
                for i in 0..substeps {
                    let now_s = t + i as f64 * h;
                    let end_s = now_s + h;
                    pacer.keep_up(now_s);
                    let due = pacer.wall_at(end_s);
                    // Receive until the substep has passed; a command takes effect from its
                    // arrival (the substep is integrated in two pieces), as on a vehicle.
                    let before = watchdog.apply(now_s, &plant.true_sample().x).0;
                    let mut switch = 1.0;
                    while let Some(wait) = due.checked_duration_since(Instant::now()) {
                        match commands.recv_timeout(wait)? {
                            Some(c) => {
                                let arrived_s = pacer.sim_now();
                                if switch >= 1.0 {
                                    switch = ((arrived_s - now_s) / h).clamp(0.0, 1.0);
                                }
                                watchdog.offer(&c, arrived_s.clamp(now_s, end_s));
                            }
                            None => break,
                        }
                    }
                    while let Some(c) = commands.try_recv()? {
                        watchdog.offer(&c, end_s);
                    }
                    let (after, failsafe) = watchdog.apply(end_s, &plant.true_sample().x);
                    watchdog.observe(failsafe, end_s);
                    let (before, after, switch) = if plant.command_delay_s() > 0.0 {
                        // With dead time, commands take effect at substep resolution.
                        let u = plant.delayed(&after, now_s);
                        (u, u, 1.0)
                    } else {
                        (before, after, switch)
                    };
                    let mut err = Ok(());
                    plant.advance_switching(&before, &after, switch, |s| {
                        if err.is_ok() {
                            err = publish_true(s, &mut true_pub);
                        }
                    });
                    err?;
                    heartbeat.beat_with(
                        end_s,
                        watchdog.health_state(failsafe, end_s),
                        &[commands.stats()],
                        state_pub.published(),
                        |h| watchdog.fill(h),
                    )?;
                }
            }
        }
    }
    let last = plant.true_sample();
    publish_true(last, &mut true_pub)?;
    heartbeat.beat_with(
        last.t_s,
        HealthState::Stopping,
        &[commands.stats()],
        state_pub.published(),
        |h| watchdog.fill(h),
    )?;
    let gate = watchdog.gate.counts();
    let (episodes, failsafe_s) = watchdog.failsafe_totals(last.t_s);
    eprintln!(
        "plant-sim: done at t = {:.2} s; commands received {}, refused {}, clamped {}, foreign {} ({} sources), gaps {}; failsafe hover {failsafe_s:.2} s in {episodes} episodes",
        last.t_s,
        commands.stats().received,
        gate.refused,
        gate.clamped,
        gate.foreign,
        gate.sources,
        commands.stats().gaps
    );
    if pacer.slips > 0 {
        eprintln!(
            "plant-sim: fell behind the wall clock {} times (process descheduled); the clock slipped {:.1} ms in total, real-time factor {:.4}",
            pacer.slips,
            pacer.slipped.as_secs_f64() * 1e3,
            pacer.real_time_factor(last.t_s),
        );
    }
    if let Some(lat) = watchdog.latency.figures() {
        eprintln!(
            "plant-sim: control-loop latency (state published → command received, solve included): p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms  ({} commands)",
            lat.p50, lat.p99, lat.max, lat.commands
        );
    }
    linger(args, &stop);
    Ok(())
}

/// Stays `--linger-s` after the last message (or until a stop) so subscribers can drain.
fn linger(args: &Args, stop: &StopFlag) {
    let until = Instant::now() + Duration::from_secs_f64(args.linger_s.max(0.0));
    while Instant::now() < until && !stop.is_set() {
        std::thread::sleep(Duration::from_millis(20));
    }
}
