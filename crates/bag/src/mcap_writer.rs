//! Writing ROS 2 messages into one MCAP file, as rosbag2's MCAP storage plugin does.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions};
use wgail_msgs::{cdr, definitions, RosMessage};

use crate::BagError;

/// A channel (one topic of one type) in the file being written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelId(u16);

/// The two times rosbag2 stores with each message, in nanoseconds since the epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamps {
    /// When the recorder received the message.
    pub log_time: u64,
    /// When the publisher sent it (the DDS source timestamp), or the log time when unknown.
    pub publish_time: u64,
}

/// Writes ROS 2 messages into an MCAP file with the `ros2` profile.
pub struct Ros2McapWriter<W: Write + Seek> {
    writer: mcap::Writer<W>,
    sequence: u32,
}

impl<W: Write + Seek> Ros2McapWriter<W> {
    /// Chunks of this many bytes before compression, as rosbag2's default MCAP preset.
    pub const CHUNK_SIZE: u64 = 768 * 1024;

    pub fn new(output: W) -> Result<Self, BagError> {
        Self::with_chunk_size(output, Self::CHUNK_SIZE)
    }

    /// Chunks of at most `chunk_size` bytes before compression.
    pub fn with_chunk_size(output: W, chunk_size: u64) -> Result<Self, BagError> {
        let options = WriteOptions::new()
            .profile("ros2")
            .library(concat!("wgail-bag ", env!("CARGO_PKG_VERSION")))
            .compression(Some(Compression::Zstd))
            .chunk_size(Some(chunk_size));
        Ok(Ros2McapWriter { writer: options.create(output)?, sequence: 0 })
    }

    /// Adds `topic` for message type `T`, with its schema. `metadata` is the channel metadata
    /// rosbag2 writes (`offered_qos_profiles`, and for newer rosbag2 `topic_type_hash`).
    pub fn add_channel<T: RosMessage>(
        &mut self,
        topic: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<ChannelId, BagError> {
        let type_name = T::type_name();
        let schema = definitions::schema_text(&type_name)?;
        self.add_channel_raw(topic, &type_name, &schema, metadata)
    }

    /// Adds `topic` of the type named `type_name` (`pkg/msg/Name`) with its ros2msg schema text.
    pub fn add_channel_raw(
        &mut self,
        topic: &str,
        type_name: &str,
        schema_text: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<ChannelId, BagError> {
        let schema_id = self.writer.add_schema(type_name, "ros2msg", schema_text.as_bytes())?;
        Ok(ChannelId(self.writer.add_channel(schema_id, topic, "cdr", metadata)?))
    }

    /// Ends the open chunk and writes it out, so a crash loses nothing written before.
    pub fn flush(&mut self) -> Result<(), BagError> {
        Ok(self.writer.flush()?)
    }

    /// Writes an already serialized CDR payload, as it came off the wire.
    pub fn write_serialized(&mut self, channel: ChannelId, stamps: Stamps, payload: &[u8]) -> Result<(), BagError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id: channel.0,
            sequence: self.sequence,
            log_time: stamps.log_time,
            publish_time: stamps.publish_time,
        };
        Ok(self.writer.write_to_known_channel(&header, payload)?)
    }

    /// Serializes `message` as CDR and writes it.
    pub fn write<T: RosMessage>(&mut self, channel: ChannelId, stamps: Stamps, message: &T) -> Result<(), BagError> {
        self.write_serialized(channel, stamps, &cdr::encode(message)?)
    }

    /// Writes the summary and the footer, and returns the output.
    pub fn finish(mut self) -> Result<W, BagError> {
        self.writer.finish()?;
        Ok(self.writer.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;
    use wgail_msgs::{std_msgs::Header, DemoWeights};

    #[test]
    fn writes_a_ros2_profile_file_that_reads_back() {
        let mut writer = Ros2McapWriter::new(Cursor::new(Vec::new())).unwrap();
        let channel = writer.add_channel::<DemoWeights>("/wgail/demo_weights", &BTreeMap::new()).unwrap();
        let message = DemoWeights {
            header: Header { frame_id: "a".into(), ..Default::default() },
            iteration: 9,
            ..Default::default()
        };
        writer.write(channel, Stamps { log_time: 20, publish_time: 10 }, &message).unwrap();
        let bytes = writer.finish().unwrap().into_inner();

        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let channel = summary.channels.values().next().unwrap();
        assert_eq!(channel.topic, "/wgail/demo_weights");
        assert_eq!(channel.message_encoding, "cdr");
        let schema = channel.schema.as_ref().unwrap();
        assert_eq!((schema.name.as_str(), schema.encoding.as_str()), ("wgail_msgs/msg/DemoWeights", "ros2msg"));
        assert!(summary.chunk_indexes.iter().all(|c| c.compression == "zstd"));

        let read: Vec<_> = mcap::MessageStream::new(&bytes).unwrap().collect::<Result<_, _>>().unwrap();
        assert_eq!(read.len(), 1);
        assert_eq!((read[0].log_time, read[0].publish_time), (20, 10));
        assert_eq!(cdr::decode::<DemoWeights>(&read[0].data).unwrap(), message);
    }
}
