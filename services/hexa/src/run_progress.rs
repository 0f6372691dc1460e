//! `hexa run`'s progress line: simulated time, the controller's last tick (solve time and
//! command mode) and, from the plant's heartbeat, the control-loop latency so far and how the
//! plant is (`HOVER` while its watchdog holds, `SILENT` when its heartbeats stop).

use hexa_msgs::{CommandMode, ControllerTelemetry, Health, HealthState, ServiceKind};
use std::time::{Duration, Instant};

/// A plant heartbeat older than this (it beats every second) no longer says how the plant is.
const PLANT_SILENT: Duration = Duration::from_secs(3);

/// What the launcher has seen of the run so far.
#[derive(Debug, Default)]
pub struct Progress {
    tick: Option<ControllerTelemetry>,
    plant: Option<(Health, Instant)>,
}

impl Progress {
    /// The controller's newest telemetry.
    pub fn tick(&mut self, t: ControllerTelemetry) {
        self.tick = Some(t);
    }

    /// A heartbeat that arrived at `at`; only the plant's are kept.
    pub fn health(&mut self, h: Health, at: Instant) {
        if h.service() == Ok(ServiceKind::PlantSim) {
            self.plant = Some((h, at));
        }
    }

    /// The line at `now`, of fixed width while the figures fit (a `\r` redraw leaves nothing
    /// of a longer predecessor), once the controller has ticked.
    pub fn line(&self, duration_s: f64, now: Instant) -> Option<String> {
        let t = self.tick.as_ref()?;
        let mode = CommandMode::from_code(t.mode).map_or("?".into(), |m| format!("{m:?}"));
        let mut line = format!(
            "t = {:6.1}/{duration_s:.0} s  solve {:5.2} ms  {mode:<9}",
            t.stamp_s,
            t.solve_time_s * 1e3
        );
        if let Some((p, at)) = &self.plant {
            if p.loop_latency_samples > 0 {
                line += &format!("  loop p99 {:5.2} ms", p.loop_latency_p99_ms);
            }
            let state = if now.saturating_duration_since(*at) > PLANT_SILENT {
                "SILENT".to_string()
            } else {
                match p.state() {
                    Ok(HealthState::Failsafe) => "HOVER".to_string(),
                    Ok(s) => format!("{s:?}"),
                    Err(_) => "?".to_string(),
                }
            };
            line += &format!("  plant {state:<8}");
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
            "margin_m": 0.05, "sides_tried": 0, "side_switched": 0, "dead_time_samples": 0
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
        p.health(plant(HealthState::Ok, 3), Instant::now());
        assert_eq!(p.line(100.0, Instant::now()), None);
    }

    #[test]
    fn the_line_shows_the_plants_latency_and_its_hover() {
        let mut p = Progress::default();
        let now = Instant::now();
        p.tick(telemetry(12.3));
        let line = p.line(100.0, now).expect("line");
        assert!(
            line.starts_with("t =   12.3/100 s  solve  0.40 ms  "),
            "{line}"
        );
        assert!(!line.contains("loop"), "no heartbeat yet: {line}");
        p.health(plant(HealthState::Ok, 3), now);
        let ok = p.line(100.0, now).expect("line");
        assert!(ok.contains("loop p99  1.50 ms"), "{ok}");
        assert!(ok.contains("plant Ok"), "{ok}");
        p.health(plant(HealthState::Failsafe, 3), now);
        let hover = p.line(100.0, now).expect("line");
        assert!(hover.contains("plant HOVER"), "{hover}");
        assert_eq!(hover.len(), ok.len(), "a redraw covers the line before");
        assert!(ok.len() <= 80, "fits a terminal: {} columns", ok.len());
        let later = now + Duration::from_secs(5);
        assert!(p.line(100.0, later).expect("line").contains("plant SILENT"));
    }

    #[test]
    fn other_services_heartbeats_are_not_the_plants() {
        let mut p = Progress::default();
        p.tick(telemetry(1.0));
        let mut h = plant(HealthState::Failsafe, 3);
        h.service = ServiceKind::Controller.code();
        p.health(h, Instant::now());
        assert!(
            !p.line(100.0, Instant::now())
                .expect("line")
                .contains("plant")
        );
    }
}
