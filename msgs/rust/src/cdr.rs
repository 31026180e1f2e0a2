//! The CDR payload of a ROS 2 message, as DDS carries it and bags store it: a 4-byte
//! encapsulation header, then the body in CDR, aligned from the start of the body.

use byteorder::{BigEndian, LittleEndian};
use serde::{de::DeserializeOwned, Serialize};

/// The encapsulation header of little-endian plain CDR (XCDR1), what ROS 2 sends.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
const CDR_BE_HEADER_KIND: [u8; 2] = [0x00, 0x00];

#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error("CDR payload of {len} bytes is shorter than its 4-byte encapsulation header")]
    TooShort { len: usize },
    #[error("unsupported CDR encapsulation {kind:02x?} (only plain CDR, big or little endian)")]
    UnsupportedEncapsulation { kind: [u8; 2] },
    #[error("CDR payload does not decode as {type_name}: {message}")]
    Decode { type_name: &'static str, message: String },
    #[error("could not encode as CDR: {0}")]
    Encode(String),
}

/// Encodes a message as little-endian CDR with its encapsulation header.
pub fn encode<T: Serialize>(message: &T) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(message).map_err(|e| CdrError::Encode(e.to_string()))?;
    let mut payload = Vec::with_capacity(CDR_LE_HEADER.len() + body.len());
    payload.extend_from_slice(&CDR_LE_HEADER);
    payload.extend_from_slice(&body);
    Ok(payload)
}

/// Decodes a CDR payload (either byte order) into a message.
pub fn decode<T: DeserializeOwned>(payload: &[u8]) -> Result<T, CdrError> {
    if payload.len() < 4 {
        return Err(CdrError::TooShort { len: payload.len() });
    }
    let (header, body) = payload.split_at(4);
    let kind = [header[0], header[1]];
    let decoded = if kind == [CDR_LE_HEADER[0], CDR_LE_HEADER[1]] {
        cdr_encoding::from_bytes::<T, LittleEndian>(body)
    } else if kind == CDR_BE_HEADER_KIND {
        cdr_encoding::from_bytes::<T, BigEndian>(body)
    } else {
        return Err(CdrError::UnsupportedEncapsulation { kind });
    };
    decoded
        .map(|(message, _consumed)| message)
        .map_err(|e| CdrError::Decode { type_name: std::any::type_name::<T>(), message: e.to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{builtin_interfaces::Time, std_msgs::Header, DemoWeight, DemoWeights};

    #[test]
    fn encodes_the_layout_ros2_sends() {
        let header = Header { stamp: Time { sec: 1, nanosec: 2 }, frame_id: "ab".into() };
        let bytes = encode(&header).unwrap();
        #[rustfmt::skip]
        let expected = [
            0, 1, 0, 0,             // encapsulation: CDR little endian
            1, 0, 0, 0,             // stamp.sec
            2, 0, 0, 0,             // stamp.nanosec
            3, 0, 0, 0, b'a', b'b', 0, // frame_id: length with NUL, bytes, NUL
        ];
        assert_eq!(bytes, expected);
    }

    #[test]
    fn round_trips_and_aligns_from_the_body() {
        let weights = DemoWeights {
            header: Header { stamp: Time { sec: 3, nanosec: 4 }, frame_id: "x".into() },
            iteration: 5,
            env_steps: 6,
            beta: 1.0,
            demos: vec![DemoWeight { demo_id: "a-00000001".into(), steps: 7, mean_weight: 0.5, ..Default::default() }],
        };
        let bytes = encode(&weights).unwrap();
        // Header body: 4 + 4 + (4 + 2) = 14 bytes, so `iteration` (u64) is padded to offset 16.
        assert_eq!(&bytes[4 + 16..4 + 24], &5u64.to_le_bytes());
        assert_eq!(decode::<DemoWeights>(&bytes).unwrap(), weights);
    }

    #[test]
    fn bad_payloads_say_what_is_wrong() {
        assert_eq!(
            decode::<Header>(&[0, 1]).unwrap_err().to_string(),
            "CDR payload of 2 bytes is shorter than its 4-byte encapsulation header"
        );
        let err = decode::<Header>(&[0, 7, 0, 0, 1]).unwrap_err();
        assert!(matches!(err, CdrError::UnsupportedEncapsulation { kind: [0, 7] }), "{err}");
        let err = decode::<Header>(&[0, 1, 0, 0, 1, 0]).unwrap_err();
        assert!(err.to_string().contains("does not decode as wgail_msgs::standard::std_msgs::Header"), "{err}");
    }
}
