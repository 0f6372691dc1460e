//! The MCAP log of a `hexa sim` run: the same topics, message types and channels the logger
//! service records in `hexa run`, plus the scenario as metadata, so one report and one
//! metrics function serve both kinds of run, and the Foxglove-native view beside them
//! ([`hexa_scene`]).
//!
//! Every time in the file is simulated time (log and publish times are `t · 10⁹` ns), so a
//! seed gives the same file byte for byte.

use anyhow::Context;
use hexa_bus::topics;
use hexa_convert as convert;
use hexa_log::{Channel, Recorder};
use hexa_msgs::{ObstacleSet, StateSource, VehicleState};
use hexa_scenario::Scenario;
use hexa_scene::{SceneRecorder, SceneSettings};
use hexa_sim::SimResult;
use std::path::Path;
use std::time::Duration;

/// The command source id of a lockstep simulation's log (one commander, always the same).
const SIM_COMMAND_SOURCE: u32 = 1;

fn sim_ns(t_s: f64) -> u64 {
    (t_s * 1e9).round().max(0.0) as u64
}

/// Writes `result` of flying `scenario` to the MCAP file `path`.
pub fn write(path: &Path, scenario: &Scenario, result: &SimResult) -> anyhow::Result<()> {
    let vehicle = hexa_bus::BusConfig::default().vehicle;
    let (state_t, true_t) = (
        Channel::new(&vehicle, topics::STATE),
        Channel::new(&vehicle, topics::TRUE_STATE),
    );
    let (command_t, obstacles_t) = (
        Channel::new(&vehicle, topics::COMMAND),
        Channel::new(&vehicle, topics::OBSTACLES),
    );
    let telemetry_t = Channel::new(&vehicle, topics::TELEMETRY);
    let plan_t = Channel::new(&vehicle, topics::PLAN);
    let (sample_time_s, radius_m) = (
        scenario.spec.controller.nmpc.sample_time_s,
        scenario.spec.plant.radius_m,
    );

    // No timed flushes: the file is written in one go and finished.
    let mut rec = Recorder::create(path, Duration::from_secs(3600))?;
    let mut view = SceneRecorder::new(SceneSettings::from_scenario(scenario, &vehicle));
    let text = std::fs::read_to_string(&scenario.path)
        .with_context(|| format!("reading {}", scenario.path.display()))?;
    rec.record_scenario(&scenario.path, &text)?;
    rec.record_clock(&hexa_service::Clock::Lockstep.flag_value(), 1.0)?;
    let mut samples = result.trajectory.iter().peekable();
    let mut true_seq = 0u64;
    let mut record_true =
        |rec: &mut Recorder, view: &mut SceneRecorder, s: &hexa_sim::TrueSample| {
            let mut m = VehicleState::new(s.t_s, true_seq, s.x.into(), StateSource::True);
            m.wall_ns = sim_ns(s.t_s);
            true_seq += 1;
            view.record(rec, &true_t, &m, m.wall_ns)
        };
    let mut estimates = Vec::new();
    let mut obstacles = Vec::new();
    let mut plan_seq = 0u64;
    for (k, tick) in result.ticks.iter().enumerate() {
        while let Some(s) = samples.next_if(|s| s.t_s <= tick.t_s) {
            record_true(&mut rec, &mut view, s)?;
        }
        let ns = sim_ns(tick.t_s);
        let seq = k as u64;
        let mut state =
            VehicleState::new(tick.t_s, seq, tick.measured.into(), StateSource::Measured);
        state.wall_ns = ns;
        view.record(&mut rec, &state_t, &state, ns)?;

        hexa_sim::obstacles_at(scenario, tick.t_s, &mut estimates);
        obstacles.clear();
        obstacles.extend(estimates.iter().map(convert::obstacle));
        let mut set = ObstacleSet::from_slice(tick.t_s, seq, &obstacles)?;
        set.wall_ns = ns;
        view.record(&mut rec, &obstacles_t, &set, ns)?;

        let mode = tick
            .telemetry
            .map_or(hexa_nmpc::CommandMode::Hover, |t| t.mode);
        let command = convert::command(
            tick.command.into(),
            convert::mode(mode),
            seq,
            tick.t_s,
            seq,
            ns,
            SIM_COMMAND_SOURCE,
        );
        let command = hexa_msgs::VelocityCommand {
            wall_ns: ns,
            ..command
        };
        rec.record(&command_t, &command, ns)?;

        let meta = convert::TickMeta {
            stamp_s: tick.t_s,
            seq,
            state_seq: seq,
            obstacle_age_s: 0.0,
            degraded: false,
        };
        let telemetry = match &tick.telemetry {
            Some(t) => convert::telemetry(t, &meta),
            None => convert::refused_telemetry(&meta),
        };
        let telemetry = hexa_msgs::ControllerTelemetry {
            wall_ns: ns,
            ..telemetry
        };
        rec.record(&telemetry_t, &telemetry, ns)?;
        let plan_meta = convert::TickMeta {
            seq: plan_seq,
            ..meta
        };
        if let Some(mut plan) = tick
            .plan
            .as_ref()
            .and_then(|p| convert::plan(p, &plan_meta, sample_time_s, radius_m))
        {
            plan.wall_ns = ns;
            view.record(&mut rec, &plan_t, &plan, ns)?;
            plan_seq += 1;
        }
    }
    for s in samples {
        record_true(&mut rec, &mut view, s)?;
    }
    rec.finish()?;
    Ok(())
}
