//! What each service said of itself: the last heartbeat of every service process in a log,
//! with its counters (received, malformed, gaps, published, and the command gate's refused,
//! clamped, foreign and sources), for the report's services table.

use hexa_msgs::{Health, HealthState, ServiceKind};
use std::fmt::Write as _;

/// The last heartbeat of each `(service, pid)`, in order of first appearance. Heartbeats carry
/// counters so far, so the last one of a process holds its whole run, up to its last second
/// even when it was killed.
pub fn last_heartbeats(health: &[Health]) -> Vec<Health> {
    let mut out: Vec<Health> = Vec::new();
    for h in health {
        match out
            .iter_mut()
            .find(|l| l.service == h.service && l.pid == h.pid)
        {
            Some(l) => *l = *h,
            None => out.push(*h),
        }
    }
    out
}

/// The services table (Markdown) of `health`.
pub fn services_table(health: &[Health]) -> String {
    let mut md = String::from(
        "| service | pid | last state | received | malformed | gaps | published | refused | clamped | foreign | command sources | readers given up |\n\
         |---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for h in last_heartbeats(health) {
        let service = ServiceKind::from_code(h.service).map_or("?".into(), |s| format!("{s:?}"));
        let state = HealthState::from_code(h.state).map_or("?".into(), |s| format!("{s:?}"));
        let _ = writeln!(
            md,
            "| {service} | {} | {state} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            h.pid,
            h.received,
            h.malformed,
            h.gaps,
            h.published,
            h.refused,
            h.clamped,
            h.foreign,
            h.command_sources,
            h.readers_given_up
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_beat_of_each_process_wins() {
        let beat = |service, pid, refused| Health {
            refused,
            ..Health::new(service, HealthState::Ok, pid, 0.0)
        };
        let beats = [
            beat(ServiceKind::PlantSim, 1, 0),
            beat(ServiceKind::Bridge, 2, 5),
            beat(ServiceKind::PlantSim, 1, 3),
            beat(ServiceKind::PlantSim, 9, 1),
        ];
        let last = last_heartbeats(&beats);
        assert_eq!(
            last.iter().map(|h| (h.pid, h.refused)).collect::<Vec<_>>(),
            [(1, 3), (2, 5), (9, 1)]
        );
        assert!(services_table(&beats).contains("| Bridge | 2 | Ok | 0 | 0 | 0 | 0 | 5 |"));
    }
}
