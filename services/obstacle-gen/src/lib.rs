//! The obstacle service: for every measured state it publishes the obstacles at that state's
//! time stamp — the scenario's (static, constant velocity, sinusoidal velocity) plus an optional
//! seeded random field for stress — so the controller's view is the same on either clock.

#![warn(missing_docs)]

use anyhow::bail;
use hexa_bus::{Bus, topics};
use hexa_msgs::{HealthState, OBSTACLE_CAPACITY, ObstacleSet, ServiceKind};
use hexa_scenario::{ObstacleSpec, Scenario};
use hexa_service::{Heartbeat, ServiceArgs, StopFlag};
use std::time::Duration;

/// obstacle-gen — publishes the scenario's obstacles.
#[derive(Debug, clap::Parser)]
#[command(name = hexa_service::ServiceName::ObstacleGen.as_str(), version, about)]
pub struct Args {
    /// Common service flags.
    #[command(flatten)]
    pub common: ServiceArgs,
    /// Extra random static obstacles near the reference path (stress).
    #[arg(long, default_value_t = 0)]
    pub random: usize,
    /// Seed of the random field.
    #[arg(long, default_value_t = 42)]
    pub random_seed: u64,
}

/// The obstacles a run publishes: the scenario's, then the random field; refused beyond the
/// message capacity.
pub fn obstacle_list(
    scenario: &Scenario,
    random: usize,
    seed: u64,
) -> anyhow::Result<Vec<ObstacleSpec>> {
    let total = scenario.spec.obstacles.len() + random;
    if total > OBSTACLE_CAPACITY {
        bail!(
            "{total} obstacles ({} in the scenario + --random {random}) exceed the message capacity of {OBSTACLE_CAPACITY}",
            scenario.spec.obstacles.len()
        );
    }
    let mut list = scenario.spec.obstacles.clone();
    list.extend(hexa_scenario::random_field(
        &scenario.spec.reference,
        random,
        seed,
        1000,
    ));
    Ok(list)
}

/// Runs until SIGINT/SIGTERM.
pub fn run(args: &Args) -> anyhow::Result<()> {
    hexa_bus::quiet_iceoryx_logs();
    args.common.validate()?;
    let stop = StopFlag::install()?;
    let scenario = hexa_scenario::Scenario::load(&args.common.scenario)?;
    let list = obstacle_list(&scenario, args.random, args.random_seed)?;
    let bus = Bus::open(
        &args.common.bus_config()?,
        hexa_service::ServiceName::ObstacleGen.as_str(),
    )?;
    let mut states = bus.subscriber(topics::STATE)?;
    let mut publisher = bus.publisher(topics::OBSTACLES)?;
    let mut heartbeat = Heartbeat::new(&bus, ServiceKind::ObstacleGen)?;
    let mut seq = 0u64;
    let mut buf = Vec::with_capacity(list.len());
    println!("ready: obstacle-gen, {} obstacles", list.len());
    let mut t_last = 0.0;
    while !stop.is_set() {
        if let Some(state) = states.recv_timeout(Duration::from_millis(100))? {
            if !state.stamp_s.is_finite() {
                continue;
            }
            t_last = state.stamp_s;
            buf.clear();
            buf.extend(
                list.iter()
                    .map(|o| hexa_convert::obstacle(&o.estimate_at(state.stamp_s))),
            );
            let set = ObstacleSet::from_slice(state.stamp_s, seq, &buf)?;
            publisher.publish(&set)?;
            seq += 1;
        }
        heartbeat.beat(
            t_last,
            HealthState::Ok,
            &[states.stats()],
            publisher.published(),
        )?;
    }
    Ok(())
}
