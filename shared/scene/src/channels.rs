//! The view's channels: topics, schemas and encodings, named once.

use foxglove::Encode;
use foxglove::messages::{FrameTransform, PoseInFrame, SceneUpdate};
use hexa_msgs::VehicleId;
use std::borrow::Cow;

/// One of the view's channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SceneChannel {
    /// `foxglove.FrameTransform` `world → <vehicle>`.
    Transform,
    /// `foxglove.PoseInFrame` of the vehicle in `world`.
    Pose,
    /// `foxglove.SceneUpdate`: vehicle, reference, flown path, plan, obstacles.
    Scene,
    /// JSON `hexa.view_metrics`: tracking error and clearance.
    Metrics,
}

/// A channel's topic, schema and message encoding, as MCAP and the Foxglove WebSocket
/// protocol declare them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSpec {
    /// The topic (`/hexa/<vehicle>/foxglove/<name>`).
    pub topic: String,
    /// The schema's name (`foxglove.SceneUpdate`, …).
    pub schema_name: String,
    /// The schema's encoding (`protobuf` or `jsonschema`).
    pub schema_encoding: String,
    /// The schema (a protobuf `FileDescriptorSet`, or a JSON schema).
    pub schema: Cow<'static, [u8]>,
    /// The messages' encoding (`protobuf` or `json`).
    pub message_encoding: String,
}

/// A message of one of the view's channels.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneMessage {
    /// Its channel.
    pub channel: SceneChannel,
    /// Its time \[ns\] (the source message's `wall_ns`).
    pub stamp_ns: u64,
    /// The encoded message.
    pub data: Vec<u8>,
}

/// The JSON schema of [`SceneChannel::Metrics`].
fn metrics_schema() -> Vec<u8> {
    let num = serde_json::json!({ "type": "number" });
    serde_json::json!({
        "type": "object",
        "title": "hexa.view_metrics",
        "properties": {
            "stamp_s": num,
            "tracking_error_m": num,
            "clearance_m": num,
            "nearest_obstacle": { "type": "integer" },
        }
    })
    .to_string()
    .into_bytes()
}

fn spec_of<T: Encode>(topic: String) -> ChannelSpec {
    // The SDK's well-known types always carry their schema.
    let schema = T::get_schema().unwrap_or_else(|| foxglove::Schema::new("", "", Vec::new()));
    ChannelSpec {
        topic,
        schema_name: schema.name,
        schema_encoding: schema.encoding,
        schema: schema.data,
        message_encoding: T::get_message_encoding(),
    }
}

impl SceneChannel {
    /// Every channel, in the order logs list them.
    pub const ALL: [SceneChannel; 4] = [
        SceneChannel::Transform,
        SceneChannel::Pose,
        SceneChannel::Scene,
        SceneChannel::Metrics,
    ];

    /// The last segment of the channel's topic.
    pub const fn name(self) -> &'static str {
        match self {
            SceneChannel::Transform => "tf",
            SceneChannel::Pose => "pose",
            SceneChannel::Scene => "scene",
            SceneChannel::Metrics => "metrics",
        }
    }

    /// `/hexa/<vehicle>/foxglove/<name>`.
    pub fn topic(self, vehicle: &VehicleId) -> String {
        format!("/hexa/{vehicle}/foxglove/{}", self.name())
    }

    /// The channel's declaration for `vehicle`.
    pub fn spec(self, vehicle: &VehicleId) -> ChannelSpec {
        let topic = self.topic(vehicle);
        match self {
            SceneChannel::Transform => spec_of::<FrameTransform>(topic),
            SceneChannel::Pose => spec_of::<PoseInFrame>(topic),
            SceneChannel::Scene => spec_of::<SceneUpdate>(topic),
            SceneChannel::Metrics => ChannelSpec {
                topic,
                schema_name: "hexa.view_metrics".to_string(),
                schema_encoding: "jsonschema".to_string(),
                schema: Cow::Owned(metrics_schema()),
                message_encoding: "json".to_string(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_channels_declare_foxglove_schemas() {
        let v = VehicleId::default();
        let scene = SceneChannel::Scene.spec(&v);
        assert_eq!(scene.topic, "/hexa/hexa1/foxglove/scene");
        assert_eq!(scene.schema_name, "foxglove.SceneUpdate");
        assert_eq!(
            (
                scene.schema_encoding.as_str(),
                scene.message_encoding.as_str()
            ),
            ("protobuf", "protobuf")
        );
        assert!(!scene.schema.is_empty());
        assert_eq!(
            SceneChannel::Transform.spec(&v).schema_name,
            "foxglove.FrameTransform"
        );
        assert_eq!(
            SceneChannel::Pose.spec(&v).schema_name,
            "foxglove.PoseInFrame"
        );
        let metrics = SceneChannel::Metrics.spec(&v);
        let schema: serde_json::Value =
            serde_json::from_slice(&metrics.schema).expect("a JSON schema");
        assert_eq!(schema["title"], "hexa.view_metrics");
        // Channel names never collide with hexa's own topics (the log reader keys on them).
        for c in SceneChannel::ALL {
            assert!(hexa_msgs::TopicName::parse(c.name()).is_none(), "{c:?}");
        }
    }
}
