//! JSON schemas of the logged messages (what Foxglove shows as field types).

use hexa_msgs::{Message, Topic, TopicName, TopicVisitor};

fn num() -> serde_json::Value {
    serde_json::json!({ "type": "number" })
}
fn int() -> serde_json::Value {
    serde_json::json!({ "type": "integer" })
}
fn array(n: usize) -> serde_json::Value {
    serde_json::json!({ "type": "array", "items": { "type": "number" }, "minItems": n, "maxItems": n })
}

/// The schema name (`hexa.<message>`, after the topic's message type) and JSON schema of a
/// topic's messages.
pub fn for_topic(topic: TopicName) -> (String, serde_json::Value) {
    struct MessageName;
    impl TopicVisitor for MessageName {
        type Output = &'static str;
        fn visit<T: Message>(self, _: Topic<T>) -> &'static str {
            T::NAME
        }
    }
    let name = topic.visit(MessageName);
    let props = match topic {
        TopicName::State | TopicName::TrueState => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(),
            "x": array(8), "source": int(), "reserved": int()
        }),
        TopicName::Command => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(), "state_seq": int(),
            "state_wall_ns": int(), "u": array(4), "mode": int(), "source": int()
        }),
        TopicName::Obstacles => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(),
            "obstacles": { "type": "array", "items": { "type": "object", "properties": {
                "id": int(), "reserved": int(), "position": array(3), "velocity": array(3), "radius": num()
            } } }
        }),
        TopicName::Telemetry => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(), "state_seq": int(),
            "solve_time_s": num(), "cost": num(), "max_slack": num(),
            "constraint_violation": num(), "min_predicted_clearance": num(),
            "primal_residual": num(), "dual_residual": num(), "obstacle_age_s": num(),
            "outcome": int(), "mode": int(), "sqp_iterations": int(), "qp_iterations": int(),
            "qp_failures": int(), "obstacles_considered": int(), "degraded": int(),
            "margin_m": num(), "sides_tried": int(), "side_switched": int(), "dead_time_samples": int()
        }),
        TopicName::Health => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(), "received": int(),
            "malformed": int(), "gaps": int(), "published": int(),
            "loop_latency_samples": int(), "loop_latency_p50_ms": num(),
            "loop_latency_p99_ms": num(), "loop_latency_max_ms": num(),
            "loop_latency_mean_ms": num(), "service": int(),
            "state": int(), "pid": int(), "vehicle_mode": int(), "vehicle_armed": int(),
            "command_sources": int(), "refused": int(), "clamped": int(), "foreign": int(),
            "readers_given_up": int()
        }),
        TopicName::Plan => serde_json::json!({
            "stamp_s": num(), "wall_ns": int(), "seq": int(), "state_seq": int(),
            "dt_s": num(), "radius_m": num(),
            "positions": { "type": "array", "items": array(3) }
        }),
    };
    (
        format!("hexa.{name}"),
        serde_json::json!({ "type": "object", "title": format!("hexa.{name}"), "properties": props }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexa_msgs::{
        CommandMode, ControllerTelemetry, Health, HealthState, ObstacleSet, Plan, ServiceKind,
        StateSource, VehicleState, VelocityCommand,
    };
    use std::collections::BTreeSet;

    fn keys(v: &serde_json::Value) -> BTreeSet<String> {
        v.as_object().expect("an object").keys().cloned().collect()
    }

    /// A message of each topic, as the log holds it.
    fn sample(topic: TopicName) -> serde_json::Value {
        let state = VehicleState::new(0.0, 0, [0.0; 8], StateSource::Measured);
        let value = match topic {
            TopicName::State | TopicName::TrueState => serde_json::to_value(state),
            TopicName::Command => serde_json::to_value(VelocityCommand {
                stamp_s: 0.0,
                wall_ns: 0,
                seq: 0,
                state_seq: 0,
                state_wall_ns: 0,
                u: [0.0; 4],
                mode: CommandMode::Tracking.code(),
                source: 0,
            }),
            TopicName::Obstacles => serde_json::to_value(ObstacleSet::empty(0.0, 0)),
            TopicName::Telemetry => serde_json::to_value(ControllerTelemetry {
                stamp_s: 0.0,
                wall_ns: 0,
                seq: 0,
                state_seq: 0,
                solve_time_s: 0.0,
                cost: 0.0,
                max_slack: 0.0,
                constraint_violation: 0.0,
                min_predicted_clearance: 0.0,
                primal_residual: 0.0,
                dual_residual: 0.0,
                obstacle_age_s: 0.0,
                outcome: 0,
                mode: 0,
                sqp_iterations: 0,
                qp_iterations: 0,
                qp_failures: 0,
                obstacles_considered: 0,
                degraded: 0,
                margin_m: 0.0,
                sides_tried: 0,
                side_switched: 0,
                dead_time_samples: 0,
            }),
            TopicName::Health => {
                serde_json::to_value(Health::new(ServiceKind::PlantSim, HealthState::Ok, 1, 0.0))
            }
            TopicName::Plan => serde_json::to_value(
                Plan::new(0.0, 0, 0, 0.1, 0.2, &[[0.0; 3]]).expect("one point"),
            ),
        };
        value.expect("json")
    }

    #[test]
    fn the_schemas_name_every_field_of_every_topic() {
        for topic in TopicName::ALL {
            let (name, schema) = for_topic(topic);
            assert_eq!(keys(&schema["properties"]), keys(&sample(topic)), "{topic}");
            assert_eq!(schema["title"], name.as_str(), "{topic}");
        }
        assert_eq!(for_topic(TopicName::TrueState).0, "hexa.state");
    }
}
