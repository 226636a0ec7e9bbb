//! The bytes of one RTPS message that disposes a participant: an SPDP `DATA(p[UD])` whose inline
//! QoS carries the participant's key hash, which the dispose rustdds 0.15.1 sends lacks (so Fast
//! DDS ignores it: docs/upstream-rustdds-dispose.md). Pure: no I/O.
//!
//! Layout (DDSI-RTPS 2.5), little-endian throughout (the E flag), 76 bytes:
//!
//! | offset | bytes | field | spec |
//! |---|---|---|---|
//! | 0 | 4 | `'RTPS'` | 8.3.3.1, 9.4.4 |
//! | 4 | 2 | protocol version 2.4 (what rustdds announces) | 8.3.3.1 |
//! | 6 | 2 | vendor id `01 12` (Atostek, rustdds) | 9.3.1.3 |
//! | 8 | 12 | GUID prefix of the participant | 8.3.3.1 |
//! | 20 | 1 | submessage id `DATA` (0x15) | 9.4.5.1.1 |
//! | 21 | 1 | flags: E (0x01) and Q (0x02, inline QoS); no D, no K: no payload | 9.4.5.3 |
//! | 22 | 2 | octetsToNextHeader: 52, the rest of the message | 9.4.5.1.3 |
//! | 24 | 2 | extraFlags 0 | 9.4.5.3 |
//! | 26 | 2 | octetsToInlineQos 16: the ids and the sequence number before it | 9.4.5.3 |
//! | 28 | 4 | readerId `ENTITYID_SPDP_BUILTIN_PARTICIPANT_READER` `00 01 00 c7` | 9.3.1.4 |
//! | 32 | 4 | writerId `ENTITYID_SPDP_BUILTIN_PARTICIPANT_WRITER` `00 01 00 c2` | 9.3.1.4 |
//! | 36 | 8 | writerSN: high `i32`, then low `u32` | 9.4.2.6 |
//! | 44 | 20 | `PID_KEY_HASH` (0x0070), length 16: the participant's GUID (prefix + `00 00 01 c1`) | 9.6.4.8 |
//! | 64 | 8 | `PID_STATUS_INFO` (0x0071), length 4: `00 00 00 03`, disposed \| unregistered | 9.6.4.9 |
//! | 72 | 4 | `PID_SENTINEL` (0x0001), length 0 | 9.4.2.11 |
//!
//! The built-in topics' key is a GUID, which is its own key hash (9.6.4.8: a key of at most 16
//! bytes is the hash itself, zero-padded). A DATA with neither D nor K carries no serialized
//! payload (8.3.7.2); the key hash identifies the instance. rustdds' own dispose puts the key in
//! a 28-byte PL_CDR_LE payload instead, which Fast DDS ignores as too large for a key-only
//! sample; this message leaves it out, as the dispose-by-key-hash that was tried
//! (docs/upstream-rustdds-dispose.md, "The fix, tried").
//!
//! The sequence number is 2^32: a best-effort reader drops a DATA whose number is not above the
//! last it saw from that writer, and rustdds numbers its SPDP announcements from 1, one per
//! 10 s period (2^32 of them would take over a thousand years).

/// Length of [`participant_dispose`]'s message.
pub const MESSAGE_LEN: usize = 76;
/// The writer sequence number of the dispose (see the module docs).
pub const SEQUENCE_NUMBER: i64 = 1 << 32;

const PROTOCOL_VERSION: [u8; 2] = [2, 4];
const VENDOR_ID_RUSTDDS: [u8; 2] = [0x01, 0x12];
const SUBMESSAGE_DATA: u8 = 0x15;
const FLAG_LITTLE_ENDIAN: u8 = 0x01;
const FLAG_INLINE_QOS: u8 = 0x02;
const SPDP_READER: [u8; 4] = [0x00, 0x01, 0x00, 0xc7];
const SPDP_WRITER: [u8; 4] = [0x00, 0x01, 0x00, 0xc2];
const ENTITYID_PARTICIPANT: [u8; 4] = [0x00, 0x00, 0x01, 0xc1];
const PID_SENTINEL: u16 = 0x0001;
const PID_KEY_HASH: u16 = 0x0070;
const PID_STATUS_INFO: u16 = 0x0071;
const STATUS_DISPOSED: u8 = 0x01;
const STATUS_UNREGISTERED: u8 = 0x02;
/// extraFlags, octetsToInlineQos, readerId, writerId, writerSN.
const OCTETS_TO_INLINE_QOS: u16 = 16;
/// Where the DATA submessage's body starts: the RTPS header (20) and the submessage header (4).
const SUBMESSAGE_BODY: usize = 24;

/// The SPDP dispose of the participant with GUID prefix `prefix`.
pub fn participant_dispose(prefix: [u8; 12]) -> Vec<u8> {
    let u16le = |v: u16| v.to_le_bytes();
    let parts: [&[u8]; 21] = [
        b"RTPS",
        &PROTOCOL_VERSION,
        &VENDOR_ID_RUSTDDS,
        &prefix,
        &[SUBMESSAGE_DATA, FLAG_LITTLE_ENDIAN | FLAG_INLINE_QOS],
        &u16le((MESSAGE_LEN - SUBMESSAGE_BODY) as u16),
        &u16le(0),
        &u16le(OCTETS_TO_INLINE_QOS),
        &SPDP_READER,
        &SPDP_WRITER,
        &((SEQUENCE_NUMBER >> 32) as i32).to_le_bytes(),
        &(SEQUENCE_NUMBER as u32).to_le_bytes(),
        &u16le(PID_KEY_HASH),
        &u16le(16),
        &prefix,
        &ENTITYID_PARTICIPANT,
        &u16le(PID_STATUS_INFO),
        &u16le(4),
        &[0, 0, 0, STATUS_DISPOSED | STATUS_UNREGISTERED],
        &u16le(PID_SENTINEL),
        &u16le(0),
    ];
    parts.concat()
}

/// The SPDP well-known ports (9.6.1.1): port base PB 7400, domain gain DG 250, participant gain
/// PG 2, offsets d0 0 (multicast) and d1 10 (unicast). With a domain id of at most 232 (what the
/// node accepts) and `participant` below [`PARTICIPANT_SLOTS`] they fit in a `u16`.
pub fn spdp_multicast_port(domain: u16) -> u16 {
    7400 + 250 * domain
}

/// The metatraffic unicast port of participant `participant` in `domain` (see
/// [`spdp_multicast_port`]).
pub fn spdp_unicast_port(domain: u16, participant: u16) -> u16 {
    spdp_multicast_port(domain) + 10 + 2 * participant
}

/// How many participant ids of one host get the dispose by unicast: ids are handed out from 0,
/// one per participant, so this covers 32 DDS participants on the host (rustdds itself sends its
/// SPDP announcements to 12 of them).
pub const PARTICIPANT_SLOTS: u16 = 32;

/// The SPDP multicast group (9.6.1.4.1).
pub const SPDP_MULTICAST_GROUP: std::net::Ipv4Addr = std::net::Ipv4Addr::new(239, 255, 0, 1);

#[cfg(test)]
mod tests {
    use super::*;

    const PREFIX: [u8; 12] = [
        0x01, 0x12, 0xf8, 0xc3, 0x20, 0x1a, 0x91, 0x00, 0xe1, 0x7f, 0xd4, 0xff,
    ];

    fn le16(m: &[u8], at: usize) -> u16 {
        u16::from_le_bytes([m[at], m[at + 1]])
    }

    #[test]
    fn header_is_rtps_2_4_from_rustdds_with_the_participant_prefix() {
        let m = participant_dispose(PREFIX);
        assert_eq!(m.len(), MESSAGE_LEN);
        assert_eq!(&m[0..4], b"RTPS");
        assert_eq!(&m[4..6], &[2, 4]);
        assert_eq!(&m[6..8], &[0x01, 0x12]);
        assert_eq!(&m[8..20], &PREFIX);
    }

    #[test]
    fn data_submessage_header_little_endian_inline_qos_no_payload() {
        let m = participant_dispose(PREFIX);
        assert_eq!(m[20], 0x15, "DATA");
        // E | Q, and neither D (0x04) nor K (0x08).
        assert_eq!(m[21], 0x03);
        // octetsToNextHeader reaches exactly the end of the message.
        assert_eq!(24 + le16(&m, 22) as usize, m.len());
        assert_eq!(le16(&m, 24), 0, "extraFlags");
        // octetsToInlineQos counts from the end of that field (offset 28) to the inline QoS (44).
        assert_eq!(28 + le16(&m, 26) as usize, 44);
        assert_eq!(&m[28..32], &[0x00, 0x01, 0x00, 0xc7], "SPDP reader");
        assert_eq!(&m[32..36], &[0x00, 0x01, 0x00, 0xc2], "SPDP writer");
        let high = i32::from_le_bytes(m[36..40].try_into().unwrap());
        let low = u32::from_le_bytes(m[40..44].try_into().unwrap());
        assert_eq!((high, low), (1, 0));
        assert_eq!(((high as i64) << 32) | low as i64, SEQUENCE_NUMBER);
    }

    #[test]
    fn inline_qos_is_key_hash_status_info_sentinel() {
        let m = participant_dispose(PREFIX);
        assert_eq!((le16(&m, 44), le16(&m, 46)), (0x0070, 16), "PID_KEY_HASH");
        assert_eq!(&m[48..60], &PREFIX);
        assert_eq!(
            &m[60..64],
            &[0x00, 0x00, 0x01, 0xc1],
            "ENTITYID_PARTICIPANT"
        );
        assert_eq!((le16(&m, 64), le16(&m, 66)), (0x0071, 4), "PID_STATUS_INFO");
        assert_eq!(&m[68..72], &[0, 0, 0, 0x03], "disposed | unregistered");
        assert_eq!((le16(&m, 72), le16(&m, 74)), (0x0001, 0), "PID_SENTINEL");
        assert_eq!(m.len(), 76);
    }

    #[test]
    fn only_the_prefix_depends_on_the_participant() {
        let (a, b) = (participant_dispose(PREFIX), participant_dispose([7; 12]));
        let differ: Vec<usize> = (0..MESSAGE_LEN).filter(|&i| a[i] != b[i]).collect();
        let prefixes: Vec<usize> = (8..20).chain(48..60).collect();
        assert!(differ.iter().all(|i| prefixes.contains(i)), "{differ:?}");
    }

    #[test]
    fn well_known_ports_of_the_spec() {
        assert_eq!(spdp_multicast_port(0), 7400);
        assert_eq!(spdp_unicast_port(0, 0), 7410);
        assert_eq!(spdp_unicast_port(0, 3), 7416);
        assert_eq!(spdp_multicast_port(1), 7650);
        // The largest: domain 232 (the node's limit), the last participant slot.
        assert_eq!(spdp_unicast_port(232, PARTICIPANT_SLOTS - 1), 65472);
    }
}
