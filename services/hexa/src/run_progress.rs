//! `hexa run`'s progress line: simulated time, the controller's last tick (solve time and
//! command mode) and, from the plant's heartbeat, the control-loop latency so far and whether
//! the plant is hovering on its watchdog.

use hexa_msgs::{CommandMode, ControllerTelemetry, Health, HealthState, ServiceKind};

/// What the launcher has seen of the run so far.
#[derive(Debug, Default)]
pub struct Progress {
    tick: Option<ControllerTelemetry>,
    plant: Option<Health>,
}

impl Progress {
    /// The controller's newest telemetry.
    pub fn tick(&mut self, t: ControllerTelemetry) {
        self.tick = Some(t);
    }

    /// A heartbeat; only the plant's are kept.
    pub fn health(&mut self, h: Health) {
        if h.service() == Ok(ServiceKind::PlantSim) {
            self.plant = Some(h);
        }
    }

    /// The line, once the controller has ticked.
    pub fn line(&self, duration_s: f64) -> Option<String> {
        let t = self.tick.as_ref()?;
        let mode = CommandMode::from_code(t.mode).map_or("?".into(), |m| format!("{m:?}"));
        let mut line = format!(
            "  t = {:6.1} / {duration_s:.0} s   solve {:6.2} ms   mode {mode:<9}",
            t.stamp_s,
            t.solve_time_s * 1e3
        );
        if let Some(p) = &self.plant {
            if p.loop_latency_samples > 0 {
                line += &format!(
                    "   loop p50 {:5.2} / p99 {:5.2} ms",
                    p.loop_latency_p50_ms, p.loop_latency_p99_ms
                );
            }
            let state = p.state().map_or("?".into(), |s| format!("{s:?}"));
            if p.state() == Ok(HealthState::Failsafe) {
                line += "   plant HOVERING (no valid command)";
            } else {
                line += &format!("   plant {state:<8}");
            }
        }
        Some(line)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn telemetry(t: f64) -> ControllerTelemetry {
        serde_json::from_value(serde_json::json!({
            "stamp_s": t, "wall_ns": 0, "seq": 0, "state_seq": 0, "solve_time_s": 0.0004,
            "cost": 0.0, "max_slack": 0.0, "constraint_violation": 0.0,
            "min_predicted_clearance": 1.0, "primal_residual": 0.0, "dual_residual": 0.0,
            "obstacle_age_s": 0.0, "outcome": 0, "mode": 0, "sqp_iterations": 1,
            "qp_iterations": 9, "qp_failures": 0, "obstacles_considered": 3, "degraded": 0,
            "reserved": 0
        }))
        .expect("telemetry")
    }

    fn plant(state: HealthState, samples: u64) -> Health {
        Health {
            loop_latency_samples: samples,
            loop_latency_p50_ms: 0.75,
            loop_latency_p99_ms: 1.5,
            loop_latency_max_ms: 3.0,
            loop_latency_mean_ms: 0.8,
            ..Health::new(ServiceKind::PlantSim, state, 1, 1.0)
        }
    }

    #[test]
    fn nothing_to_show_before_the_first_tick() {
        let mut p = Progress::default();
        p.health(plant(HealthState::Ok, 3));
        assert_eq!(p.line(100.0), None);
    }

    #[test]
    fn the_line_shows_the_plants_latency_and_its_hover() {
        let mut p = Progress::default();
        p.tick(telemetry(12.3));
        let line = p.line(100.0).expect("line");
        assert!(line.contains("t =   12.3 / 100 s"), "{line}");
        assert!(!line.contains("loop"), "no heartbeat yet: {line}");
        p.health(plant(HealthState::Ok, 3));
        let line = p.line(100.0).expect("line");
        assert!(line.contains("loop p50  0.75 / p99  1.50 ms"), "{line}");
        assert!(line.contains("plant Ok"), "{line}");
        p.health(plant(HealthState::Failsafe, 3));
        assert!(p.line(100.0).expect("line").contains("HOVERING"));
    }

    #[test]
    fn other_services_heartbeats_are_not_the_plants() {
        let mut p = Progress::default();
        p.tick(telemetry(1.0));
        let mut h = plant(HealthState::Failsafe, 3);
        h.service = ServiceKind::Controller.code();
        p.health(h);
        assert!(!p.line(100.0).expect("line").contains("plant"));
    }
}
