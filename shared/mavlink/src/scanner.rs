//! The frame scan: bytes in, MAVLink 2 messages out, and every rejected byte or frame counted
//! by why.
//!
//! A frame starts at `0xFD` (MAVLink 2) or `0xFE` (MAVLink 1). MAVLink 2 frames are checked in
//! this order: known incompatibility flags, complete, known message id (its `CRC_EXTRA`), CRC,
//! signature (when signing is on), payload decodes; MAVLink 1 frames are counted and skipped
//! whole (hexa speaks MAVLink 2 only: signing needs it). Bytes before a start marker are
//! counted as garbage. On a datagram transport a frame cut off at the end of its datagram is
//! counted as truncated; on a stream it waits for the rest.

use crate::dialect::MavMessage;
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message, SigningData, consts};

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;

/// What the scan has seen, by outcome. Every count is cumulative.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScanCounts {
    /// MAVLink 2 frames decoded.
    pub frames: u64,
    /// Frames whose CRC did not match.
    pub bad_crc: u64,
    /// MAVLink 1 frames (refused: MAVLink 2 only).
    pub mavlink1: u64,
    /// Frames cut off by the end of their datagram.
    pub truncated: u64,
    /// Frames of a message id the dialect does not know.
    pub unknown_message: u64,
    /// Frames with incompatibility flags this implementation does not know.
    pub bad_flags: u64,
    /// With signing on: frames unsigned, wrongly signed or replayed.
    pub bad_signature: u64,
    /// Frames whose payload did not decode (an enum value out of range, …).
    pub undecodable: u64,
    /// Bytes outside any frame.
    pub garbage_bytes: u64,
}

impl ScanCounts {
    /// Frames refused for any reason (garbage bytes not included).
    pub fn rejected(&self) -> u64 {
        self.bad_crc
            + self.mavlink1
            + self.truncated
            + self.unknown_message
            + self.bad_flags
            + self.bad_signature
            + self.undecodable
    }
}

/// A decoded frame.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Sender ids and sequence.
    pub header: MavHeader,
    /// The message.
    pub message: MavMessage,
    /// True when the frame was signed (and, with signing on, its signature checked).
    pub signed: bool,
}

/// Scans bytes for frames.
#[derive(Default)]
pub struct FrameScanner {
    buffer: Vec<u8>,
    counts: ScanCounts,
}

/// What one look at the front of the buffer found.
enum Front {
    /// A decoded frame of this many bytes.
    Frame(Box<Frame>, usize),
    /// A rejected frame or marker of this many bytes (already counted).
    Skip(usize),
    /// A frame that needs more bytes.
    Incomplete,
}

impl FrameScanner {
    /// An empty scanner.
    pub fn new() -> Self {
        Self::default()
    }

    /// The counts so far.
    pub fn counts(&self) -> ScanCounts {
        self.counts
    }

    /// Feeds a datagram (a frame cut off at its end is counted as truncated) or a piece of a
    /// stream (`datagram = false`: an incomplete frame waits for more bytes), and returns the
    /// frames it completes. `signing`: frames must carry a valid signature.
    pub fn feed(
        &mut self,
        bytes: &[u8],
        datagram: bool,
        signing: Option<&SigningData>,
    ) -> Vec<Frame> {
        self.buffer.extend_from_slice(bytes);
        let mut out = Vec::new();
        let mut start = 0;
        loop {
            let rest = &self.buffer[start..];
            let Some(marker) = rest.iter().position(|&b| b == STX_V1 || b == STX_V2) else {
                self.counts.garbage_bytes += rest.len() as u64;
                start = self.buffer.len();
                break;
            };
            self.counts.garbage_bytes += marker as u64;
            start += marker;
            match self.front(start, signing) {
                Front::Frame(f, len) => {
                    out.push(*f);
                    start += len;
                }
                Front::Skip(len) => start += len,
                Front::Incomplete if datagram => {
                    self.counts.truncated += 1;
                    start = self.buffer.len();
                    break;
                }
                Front::Incomplete => break,
            }
        }
        self.buffer.drain(..start);
        out
    }

    fn front(&mut self, start: usize, signing: Option<&SigningData>) -> Front {
        let b = &self.buffer[start..];
        if b.len() < 3 {
            return Front::Incomplete;
        }
        let payload_len = usize::from(b[consts::PAYLOAD_LEN_OFFSET]);
        if b[0] == STX_V1 {
            let len =
                consts::STX_SIZE + consts::v1::HEADER_SIZE + payload_len + consts::CHECKSUM_SIZE;
            if b.len() < len {
                return Front::Incomplete;
            }
            self.counts.mavlink1 += 1;
            return Front::Skip(len);
        }
        let flags = b[consts::v2::INCOMPAT_FLAGS_OFFSET];
        if flags & !consts::v2::SUPPORTED_IFLAGS != 0 {
            self.counts.bad_flags += 1;
            return Front::Skip(1);
        }
        let header_len = if flags & consts::v2::IFLAG_SYSID32 != 0 {
            consts::v2::MAX_HEADER_SIZE
        } else {
            consts::v2::MIN_HEADER_SIZE
        };
        let signed = flags & consts::v2::IFLAG_SIGNED != 0;
        let len = consts::STX_SIZE
            + header_len
            + payload_len
            + consts::CHECKSUM_SIZE
            + if signed {
                consts::v2::SIGNATURE_SIZE
            } else {
                0
            };
        if b.len() < len {
            return Front::Incomplete;
        }
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.as_mut_slice()[..len].copy_from_slice(&b[..len]);
        let id = raw.message_id();
        if MavMessage::default_message_from_id(id).is_none() {
            // Unknown to the dialect: its CRC cannot be checked, so the marker may not even
            // start a frame. Skip the marker only and rescan.
            self.counts.unknown_message += 1;
            return Front::Skip(1);
        }
        if !raw.has_valid_crc::<MavMessage>() {
            self.counts.bad_crc += 1;
            return Front::Skip(1);
        }
        if let Some(s) = signing
            && !s.verify_signature(&raw)
        {
            self.counts.bad_signature += 1;
            return Front::Skip(len);
        }
        match MavMessage::parse(MavlinkVersion::V2, id, raw.payload()) {
            Ok(message) => {
                self.counts.frames += 1;
                Front::Frame(
                    Box::new(Frame {
                        header: MavHeader {
                            system_id: raw.system_id(),
                            component_id: raw.component_id(),
                            sequence: raw.sequence(),
                        },
                        message,
                        signed,
                    }),
                    len,
                )
            }
            Err(_) => {
                self.counts.undecodable += 1;
                Front::Skip(len)
            }
        }
    }
}

/// Serialises `message` as a MAVLink 2 frame from `header`, signed when `signing` is given.
pub fn encode(header: MavHeader, message: &MavMessage, signing: Option<&SigningData>) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    // Writing into a Vec cannot fail.
    let _ = mavlink::write_v2_msg_signed(&mut out, header, message, signing);
    out
}

/// Serialises `message` as a MAVLink 1 frame (for checking that peers refuse it).
pub fn encode_v1(out: &mut Vec<u8>, message: &MavMessage) {
    let header = MavHeader::default();
    // Writing into a Vec cannot fail.
    let _ = mavlink::write_v1_msg(out, header, message);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dialect::{HEARTBEAT_DATA, MavMessage};

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
    }

    fn header() -> MavHeader {
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 7,
        }
    }

    #[test]
    fn good_frames_decode_from_datagrams_and_split_streams() {
        let f = encode(header(), &heartbeat(), None);
        let mut s = FrameScanner::new();
        let two = [f.clone(), f.clone()].concat();
        assert_eq!(s.feed(&two, true, None).len(), 2);
        // A stream delivered one byte at a time.
        let mut got = 0;
        for b in &two {
            got += s.feed(std::slice::from_ref(b), false, None).len();
        }
        assert_eq!(got, 2);
        assert_eq!(s.counts().frames, 4);
        assert_eq!(s.counts().rejected(), 0);
    }

    #[test]
    fn every_kind_of_bad_frame_is_counted_and_the_next_good_one_still_decodes() {
        let good = encode(header(), &heartbeat(), None);
        let mut s = FrameScanner::new();
        // Bad CRC.
        let mut bad = good.clone();
        let n = bad.len();
        bad[n - 1] ^= 0xff;
        assert!(s.feed(&[bad, good.clone()].concat(), true, None).len() == 1);
        assert_eq!(s.counts().bad_crc, 1);
        // MAVLink 1.
        let mut v1 = Vec::new();
        mavlink::write_v1_msg(&mut v1, header(), &heartbeat()).expect("vec");
        assert_eq!(s.feed(&v1, true, None).len(), 0);
        assert_eq!(s.counts().mavlink1, 1);
        // Truncated.
        assert_eq!(s.feed(&good[..good.len() - 3], true, None).len(), 0);
        assert_eq!(s.counts().truncated, 1);
        // Garbage (the rest of the bad-CRC frame above was counted as garbage too).
        let before = s.counts().garbage_bytes;
        assert_eq!(s.feed(&[1, 2, 3], true, None).len(), 0);
        assert_eq!(s.counts().garbage_bytes - before, 3);
        // And still decodes.
        assert_eq!(s.feed(&good, true, None).len(), 1);
    }

    #[test]
    fn with_signing_only_frames_signed_with_the_key_pass() {
        let key = [7u8; 32];
        let sign =
            |k: [u8; 32]| SigningData::from_config(mavlink::SigningConfig::new(k, 0, true, false));
        let tx = sign(key);
        let rx = sign(key);
        let mut s = FrameScanner::new();
        let signed = encode(header(), &heartbeat(), Some(&tx));
        let frames = s.feed(&signed, true, Some(&rx));
        assert_eq!(frames.len(), 1);
        assert!(frames[0].signed);
        // Replayed: the same timestamp again.
        assert_eq!(s.feed(&signed, true, Some(&rx)).len(), 0);
        // Unsigned.
        let unsigned = encode(header(), &heartbeat(), None);
        assert_eq!(s.feed(&unsigned, true, Some(&rx)).len(), 0);
        // Another key.
        let other = encode(header(), &heartbeat(), Some(&sign([8u8; 32])));
        assert_eq!(s.feed(&other, true, Some(&rx)).len(), 0);
        assert_eq!(s.counts().bad_signature, 3);
    }

    #[test]
    fn arbitrary_bytes_never_panic() {
        let mut s = FrameScanner::new();
        let mut x: u32 = 12345;
        for _ in 0..2000 {
            let mut v = Vec::new();
            for _ in 0..(x % 300) {
                x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
                v.push((x >> 16) as u8);
            }
            // Markers often, so frames are attempted.
            if let Some(b) = v.get_mut(0) {
                *b = STX_V2;
            }
            s.feed(&v, x.is_multiple_of(2), None);
        }
    }
}
