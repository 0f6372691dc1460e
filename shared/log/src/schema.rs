//! JSON schemas of the logged messages (what Foxglove shows as field types).

fn num() -> serde_json::Value {
    serde_json::json!({ "type": "number" })
}
fn int() -> serde_json::Value {
    serde_json::json!({ "type": "integer" })
}
fn array(n: usize) -> serde_json::Value {
    serde_json::json!({ "type": "array", "items": { "type": "number" }, "minItems": n, "maxItems": n })
}

/// The schema name and JSON schema for a message name (`hexa_msgs::Message::NAME`).
pub fn for_message(name: &str) -> (String, serde_json::Value) {
    let props = match name {
        "state" => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(),
            "x": array(8), "source": int(), "reserved": int()
        }),
        "command" => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(), "state_seq": int(),
            "state_wall_ns": int(), "u": array(4), "mode": int(), "reserved": int()
        }),
        "obstacles" => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(),
            "obstacles": { "type": "array", "items": { "type": "object", "properties": {
                "id": int(), "reserved": int(), "position": array(3), "velocity": array(3), "radius": num()
            } } }
        }),
        "telemetry" => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(), "state_seq": int(),
            "solve_time_s": num(), "cost": num(), "max_slack": num(),
            "constraint_violation": num(), "min_predicted_clearance": num(),
            "primal_residual": num(), "dual_residual": num(), "obstacle_age_s": num(),
            "outcome": int(), "mode": int(), "sqp_iterations": int(), "qp_iterations": int(),
            "qp_failures": int(), "obstacles_considered": int(), "degraded": int(), "reserved": int()
        }),
        "health" => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(), "received": int(),
            "malformed": int(), "gaps": int(), "published": int(),
            "loop_latency_samples": int(), "loop_latency_p50_ms": num(),
            "loop_latency_p99_ms": num(), "loop_latency_max_ms": num(),
            "loop_latency_mean_ms": num(), "service": int(),
            "state": int(), "pid": int(), "reserved": int()
        }),
        _ => serde_json::json!({}),
    };
    (
        format!("hexa.{name}"),
        serde_json::json!({ "type": "object", "title": format!("hexa.{name}"), "properties": props }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexa_msgs::{Health, HealthState, ServiceKind, StateSource, VehicleState};
    use std::collections::BTreeSet;

    fn keys(v: &serde_json::Value) -> BTreeSet<String> {
        v.as_object().expect("an object").keys().cloned().collect()
    }

    #[test]
    fn the_schemas_name_every_field_of_the_messages() {
        let health = Health::new(ServiceKind::PlantSim, HealthState::Ok, 1, 0.0);
        let state = VehicleState::new(0.0, 0, [0.0; 8], StateSource::Measured);
        for (name, msg) in [
            ("health", serde_json::to_value(health).expect("json")),
            ("state", serde_json::to_value(state).expect("json")),
        ] {
            let (_, schema) = for_message(name);
            assert_eq!(keys(&schema["properties"]), keys(&msg), "{name}");
        }
    }
}
