//! CDR framing of recorded messages: the 4-byte little-endian encapsulation header, then the
//! message in plain CDR, exactly as a ROS 2 publisher puts it on the wire and rosbag2 stores it.

use byteorder::LittleEndian;
use serde::de::DeserializeOwned;
use serde::Serialize;

use super::Error;

/// CDR little-endian encapsulation header of every ROS 2 message.
pub const HEADER: [u8; 4] = [0, 1, 0, 0];

/// Replace the contents of `buf` with the framed message (reuses its allocation).
pub fn encode_into<T: Serialize>(buf: &mut Vec<u8>, msg: &T) {
    buf.clear();
    buf.extend_from_slice(&HEADER);
    rustdds::cdr_encoding::to_writer::<T, LittleEndian, _>(buf, msg)
        .expect("plain message structs always serialize");
}

/// The framed bytes of a message.
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    let mut buf = Vec::with_capacity(64);
    encode_into(&mut buf, msg);
    buf
}

/// The message in framed bytes.
pub fn decode<T: DeserializeOwned>(data: &[u8]) -> Result<T, Error> {
    let body = data.strip_prefix(&HEADER).ok_or(Error::NoCdrHeader)?;
    Ok(rustdds::cdr_encoding::from_bytes::<T, LittleEndian>(body)?.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::Float64;

    #[test]
    fn a_message_round_trips_behind_the_encapsulation_header() {
        let bytes = encode(&Float64 { data: -0.5 });
        assert_eq!(bytes[..4], HEADER);
        assert_eq!(bytes.len(), 4 + 8);
        assert_eq!(decode::<Float64>(&bytes).unwrap().data, -0.5);
        assert!(matches!(
            decode::<Float64>(&bytes[4..]),
            Err(Error::NoCdrHeader)
        ));
        assert!(matches!(decode::<Float64>(&bytes[..8]), Err(Error::Cdr(_))));
    }
}
