//! The view's messages into a hexa log, beside hexa's own channels.

use crate::builder::{SceneBuilder, SceneSettings};
use crate::channels::{ChannelSpec, SceneChannel, SceneMessage};
use hexa_log::{Channel, EncodedChannel, Recorder, RecorderError};
use hexa_msgs::Message;

/// Records hexa's messages and, beside them, the view they make ([`SceneBuilder`]).
pub struct SceneRecorder {
    builder: SceneBuilder,
    specs: Vec<(SceneChannel, ChannelSpec)>,
}

impl SceneRecorder {
    /// The recorder of the view `settings` describe.
    pub fn new(settings: SceneSettings) -> Self {
        let specs = SceneChannel::ALL
            .map(|c| (c, c.spec(&settings.vehicle)))
            .into();
        Self {
            builder: SceneBuilder::new(settings),
            specs,
        }
    }

    /// Records `msg` on `channel` as [`Recorder::record`] does, then the view's messages it
    /// makes, all logged at `log_time_ns`.
    pub fn record<T: Message>(
        &mut self,
        rec: &mut Recorder,
        channel: &Channel<T>,
        msg: &T,
        log_time_ns: u64,
    ) -> Result<(), RecorderError> {
        rec.record(channel, msg, log_time_ns)?;
        let view = self.builder.feed(channel.topic().name(), msg);
        self.record_view(rec, &view, log_time_ns)
    }

    /// Records the view's `messages`, logged at `log_time_ns` and published at their stamps.
    pub fn record_view(
        &self,
        rec: &mut Recorder,
        messages: &[SceneMessage],
        log_time_ns: u64,
    ) -> Result<(), RecorderError> {
        for m in messages {
            let Some((_, spec)) = self.specs.iter().find(|(c, _)| *c == m.channel) else {
                continue;
            };
            let channel = EncodedChannel {
                topic: &spec.topic,
                schema_name: &spec.schema_name,
                schema_encoding: &spec.schema_encoding,
                schema: &spec.schema,
                message_encoding: &spec.message_encoding,
            };
            rec.record_encoded(&channel, &m.data, log_time_ns, m.stamp_ns)?;
        }
        Ok(())
    }
}
