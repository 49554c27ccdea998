//! MAVLink 2 message signing (<https://mavlink.io/en/guide/message_signing.html>) at the link
//! edge, on both sides (the service's links and the emulated vehicles): outgoing frames are
//! signed with the shared 32-byte key; incoming frames must carry a valid signature with a
//! timestamp newer than the last one of their stream (link id, sysid, compid), or they are
//! dropped and counted. The signing arithmetic (SHA-256, timestamps) is the `mavlink`
//! crate's; its timestamp is the wall clock, as the protocol specifies.

use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion, SigningConfig, SigningData};

/// Why a frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// Not signed (or MAVLink 1).
    Unsigned,
    /// Signed, but not with our key, or replayed (timestamp not newer).
    BadSignature,
}

/// The frames of a datagram whose signatures hold, and what was refused of the rest (why,
/// how many).
pub type Checked = (Vec<(MavHeader, MavMessage)>, Option<(Refused, usize)>);

/// One link's signing: its key, link id and replay-protection state.
pub struct Signer {
    data: SigningData,
    key: [u8; 32],
}

impl std::fmt::Debug for Signer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Signer { .. }")
    }
}

impl Signer {
    /// Signs with `key` as link `link_id`; unsigned frames are refused.
    pub fn new(key: [u8; 32], link_id: u8) -> Self {
        Self { data: SigningData::from_config(SigningConfig::new(key, link_id, true, false)), key }
    }

    /// Signs again a frame [`Self::frame`] made whose payload was then changed (its CRC made
    /// anew): the signature over header, payload, CRC, link id and timestamp.
    pub fn reseal(&self, frame: &mut [u8]) {
        if let Some(sig) = self.signature(frame) {
            let n = frame.len();
            frame[n - 6..].copy_from_slice(&sig);
        }
    }

    /// Whether a signed frame's signature holds under our key (its timestamp not checked
    /// against replays: for frames only answered, never acted on).
    pub fn signature_holds(&self, frame: &[u8]) -> bool {
        self.signature(frame).is_some_and(|sig| frame[frame.len() - 6..] == sig)
    }

    fn signature(&self, frame: &[u8]) -> Option<[u8; 6]> {
        if frame.len() < 10 + 2 + 13 || frame[0] != 0xfd || frame[2] & 1 == 0 {
            return None;
        }
        let mut raw = mavlink::MAVLinkV2MessageRaw::new();
        raw.as_mut_slice().get_mut(..frame.len())?.copy_from_slice(frame);
        let mut sig = [0u8; 6];
        raw.calculate_signature(&self.key, &mut sig);
        Some(sig)
    }

    /// `msg` as one signed MAVLink 2 frame.
    pub fn frame(&self, header: MavHeader, msg: &MavMessage) -> Vec<u8> {
        let mut out = Vec::with_capacity(80);
        // Writing into a Vec cannot fail.
        let _ = mavlink::write_versioned_msg_signed(&mut out, MavlinkVersion::V2, header, msg, Some(&self.data));
        out
    }

    /// The frames of one datagram whose signatures hold, and what was refused of the rest.
    pub fn read(&self, datagram: &[u8]) -> Checked {
        let parsed = {
            let mut r = MavlinkReader::new(datagram);
            std::iter::from_fn(|| r.read_message::<MavMessage>(MavlinkVersion::V2).ok()).count()
        };
        let mut r = MavlinkReader::new(datagram);
        let good: Vec<_> =
            std::iter::from_fn(|| r.read_message_signed::<MavMessage>(MavlinkVersion::V2, Some(&self.data)).ok())
                .collect();
        let refused = parsed.saturating_sub(good.len());
        let why = if datagram.first() == Some(&0xfd) && datagram.get(2).is_some_and(|f| f & 1 == 1) {
            Refused::BadSignature
        } else {
            Refused::Unsigned
        };
        (good, (refused > 0).then_some((why, refused)))
    }
}

/// A signing key from its 64 hexadecimal digits (as in the configuration).
pub fn parse_key(hex: &str) -> Result<[u8; 32], String> {
    let hex = hex.trim();
    if hex.len() != 64 {
        return Err(format!("{} characters: a key is 64 hexadecimal digits (32 bytes)", hex.len()));
    }
    let mut key = [0u8; 32];
    for (k, byte) in key.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&hex[2 * k..2 * k + 2], 16)
            .map_err(|_| format!("{:?} at {}: not a hexadecimal byte", &hex[2 * k..2 * k + 2], 2 * k))?;
    }
    Ok(key)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::HEARTBEAT_DATA;

    fn header(seq: u8) -> MavHeader {
        MavHeader { system_id: 1, component_id: 1, sequence: seq }
    }

    #[test]
    fn signed_frames_pass_unsigned_foreign_and_replayed_ones_do_not() {
        let key = [7u8; 32];
        let (tx, rx) = (Signer::new(key, 0), Signer::new(key, 1));
        let msg = MavMessage::HEARTBEAT(HEARTBEAT_DATA::default());
        let signed = tx.frame(header(0), &msg);
        assert_eq!(signed[2] & 1, 1, "the incompatibility flag says signed");
        let (good, refused) = rx.read(&signed);
        assert_eq!((good.len(), refused), (1, None));
        assert_eq!(rx.read(&signed), (vec![], Some((Refused::BadSignature, 1))), "a replay is refused");
        let unsigned = crate::link::codec::to_frame(header(1), &msg);
        assert_eq!(rx.read(&unsigned), (vec![], Some((Refused::Unsigned, 1))));
        let stranger = Signer::new([8u8; 32], 0).frame(header(2), &msg);
        assert_eq!(rx.read(&stranger), (vec![], Some((Refused::BadSignature, 1))));
        let next = tx.frame(header(3), &msg);
        assert_eq!(rx.read(&next).0.len(), 1, "the stream goes on");
        // A changed frame re-signed holds; the change alone does not.
        let mut changed = tx.frame(header(4), &msg);
        assert!(rx.signature_holds(&changed));
        changed[10] ^= 1;
        assert!(!rx.signature_holds(&changed));
        tx.reseal(&mut changed);
        assert!(rx.signature_holds(&changed) && !Signer::new([8u8; 32], 0).signature_holds(&changed));
    }

    #[test]
    fn keys_parse_from_hex_and_bad_ones_say_why() {
        let k = parse_key(&"0f".repeat(32)).unwrap();
        assert_eq!(k, [15u8; 32]);
        assert!(parse_key("abc").unwrap_err().contains("3 characters"));
        let e = parse_key(&format!("zz{}", "00".repeat(31))).unwrap_err();
        assert!(e.contains("\"zz\" at 0"), "{e}");
    }
}
