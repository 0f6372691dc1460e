//! The metrics of a logged run, computed as `hexa sim` computes them.

use hexa_log::Log;
use hexa_scenario::ScenarioFile;
use hexa_sim::{Metrics, MetricsAccumulator};
use nalgebra::Vector3;

/// The metrics of `log`, a run of `spec`: on the logged true states, with the obstacles' true
/// positions from the scenario, and the controller's telemetry (a refused state counts as
/// such). Equal to `hexa sim`'s for the log `hexa sim --out` writes.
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
        match hexa_service::convert::from_telemetry(t) {
            Some(tel) => acc.add_tick(&tel),
            None => acc.add_rejected_state(),
        }
    }
    acc.finish(&spec.name)
}
