//! The topics and keys, as [`hexa_msgs::topic`] defines them (re-exported so transport users
//! need one import): `hexa/<vehicle>/<topic>` for data, `hexa/<vehicle>/alive/<node>` for
//! liveliness, the same strings on both transports.

pub use hexa_msgs::topic::{
    COMMAND, HEALTH, InvalidName, OBSTACLES, PLAN, STATE, TELEMETRY, TRUE_STATE, Topic, TopicName,
    TopicVisitor, VehicleId, check_name, liveliness_key, liveliness_pattern,
    node_of_liveliness_key,
};
