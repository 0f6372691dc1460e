//! The metrics of a logged run, computed as `hexa sim` computes them.

use hexa_log::Log;
use hexa_msgs::{Health, ServiceKind};
use hexa_scenario::ScenarioFile;
use hexa_sim::{ControlLoopLatency, Metrics, MetricsAccumulator};
use nalgebra::Vector3;

/// The metrics of `log`, a run of `spec`: on the logged true states, with the obstacles' true
/// positions from the scenario, and the controller's telemetry (a refused state counts as
/// such). Equal to `hexa sim`'s for the log `hexa sim --out` writes; a log of separate
/// processes adds the plant's control-loop latency (its heartbeats carry it).
pub fn metrics_from_log(spec: &ScenarioFile, log: &Log) -> Metrics {
    let mut acc = MetricsAccumulator::new(
        spec.run.metrics_from_s,
        spec.controller.nmpc.safety_radius_m,
    );
    let mut obstacles = Vec::with_capacity(spec.obstacles.len());
    for s in &log.true_state {
        obstacles.clear();
        obstacles.extend(spec.obstacles.iter().map(|o| o.estimate_at(s.stamp_s)));
        let r = spec.reference.pose_at(s.stamp_s);
        acc.add_state(
            s.stamp_s,
            Vector3::new(s.x[0], s.x[1], s.x[2]),
            Vector3::new(r[0], r[1], r[2]),
            &obstacles,
        );
    }
    for t in &log.telemetry {
        match hexa_convert::from_telemetry(t) {
            Some(tel) => acc.add_tick(&tel),
            None => acc.add_rejected_state(),
        }
    }
    let mut metrics = acc.finish(&spec.name);
    metrics.control_loop_latency_ms = control_loop_latency(&log.health);
    metrics
}

/// The plant's control-loop latency from its heartbeats: each carries the figures of its
/// process so far, so the latest of each plant process holds that process's whole run; of
/// several (a restarted plant), the one that measured the most commands.
pub fn control_loop_latency(health: &[Health]) -> Option<ControlLoopLatency> {
    let mut latest: Vec<&Health> = Vec::new();
    for h in health.iter().filter(|h| {
        h.service() == Ok(ServiceKind::PlantSim)
            && h.loop_latency_samples > 0
            && [
                h.loop_latency_p50_ms,
                h.loop_latency_p99_ms,
                h.loop_latency_max_ms,
                h.loop_latency_mean_ms,
            ]
            .iter()
            .all(|v| v.is_finite())
    }) {
        match latest.iter_mut().find(|l| l.pid == h.pid) {
            Some(l) if l.loop_latency_samples <= h.loop_latency_samples => *l = h,
            Some(_) => {}
            None => latest.push(h),
        }
    }
    latest
        .into_iter()
        .max_by_key(|h| h.loop_latency_samples)
        .map(|h| ControlLoopLatency {
            commands: h.loop_latency_samples,
            p50: h.loop_latency_p50_ms,
            p99: h.loop_latency_p99_ms,
            max: h.loop_latency_max_ms,
            mean: h.loop_latency_mean_ms,
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexa_msgs::HealthState;

    fn beat(service: ServiceKind, pid: u32, samples: u64, p99: f64) -> Health {
        Health {
            loop_latency_samples: samples,
            loop_latency_p50_ms: p99 / 2.0,
            loop_latency_p99_ms: p99,
            loop_latency_max_ms: 2.0 * p99,
            loop_latency_mean_ms: p99 / 2.0,
            ..Health::new(service, HealthState::Ok, pid, 0.0)
        }
    }

    #[test]
    fn no_plant_heartbeat_with_figures_no_latency() {
        assert_eq!(control_loop_latency(&[]), None);
        let beats = [
            beat(ServiceKind::PlantSim, 1, 0, 0.0),
            beat(ServiceKind::Controller, 2, 50, 1.0),
        ];
        assert_eq!(control_loop_latency(&beats), None);
    }

    #[test]
    fn the_latest_beat_of_the_plant_that_measured_most() {
        let beats = [
            beat(ServiceKind::PlantSim, 1, 10, 1.0),
            beat(ServiceKind::PlantSim, 1, 600, 1.5),
            // A restarted plant, with fewer commands behind it.
            beat(ServiceKind::PlantSim, 7, 300, 9.0),
            // A foreign or broken beat is not a figure.
            beat(ServiceKind::PlantSim, 9, 5000, f64::NAN),
            beat(ServiceKind::Logger, 3, 9000, 4.0),
        ];
        let l = control_loop_latency(&beats).expect("latency");
        assert_eq!(l.commands, 600);
        assert_eq!(l.p99, 1.5);
        assert_eq!(l.max, 3.0);
        // A restarted plant that has flown longer since wins.
        let mut later = beats.to_vec();
        later.push(beat(ServiceKind::PlantSim, 7, 900, 2.5));
        assert_eq!(control_loop_latency(&later).expect("latency").commands, 900);
    }
}
