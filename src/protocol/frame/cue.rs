//! The host → device CUE message: what a guided calibration asks of the subject.
//!
//! Owns its wire encoding only (payload u8: 0 = none, 1 = T-pose, 2 = N-pose, 3 = rotate the
//! sensors in all directions, 4 = move the upper arm, 5 = move the forearm, 6 = lean the
//! torso, 7 = move the left upper arm, 8 = move the left forearm; with both arms tracked 4 and
//! 5 are the right arm's). The simulated subject follows it; the armcap firmware ignores it
//! (it may show it on an LED). What a cue means is [`crate::calibration::Cue`]'s.

use super::{cobs_decode, crc16_ccitt_false, encode_frame, msg};
use crate::calibration::Cue;

/// Decoded length of a CUE frame: header 4 + payload 1 + CRC 2.
const CUE_FRAME_LEN: usize = 7;
/// Offset of the payload byte in a decoded frame.
const PAYLOAD_AT: usize = 4;

/// Encode a CUE frame (wire bytes, delimiter included).
pub fn encode_cue(cue: Option<Cue>, out: &mut Vec<u8>) {
    let code = match cue {
        None => 0,
        Some(Cue::TPose) => 1,
        Some(Cue::NPose) => 2,
        Some(Cue::Rotate) => 3,
        Some(Cue::MoveUpperArm) => 4,
        Some(Cue::MoveForearm) => 5,
        Some(Cue::LeanTorso) => 6,
        Some(Cue::MoveLeftUpperArm) => 7,
        Some(Cue::MoveLeftForearm) => 8,
    };
    encode_frame(msg::CUE, 0, &[code], out);
}

/// Decode the CUE frames in `bytes` (other frames and damaged bytes are ignored).
pub fn decode_cues(bytes: &[u8]) -> Vec<Option<Cue>> {
    let mut dec = Vec::new();
    bytes
        .split(|b| *b == 0)
        .filter_map(|enc| {
            cobs_decode(enc, &mut dec)?;
            let n = dec.len();
            let ok = n == CUE_FRAME_LEN
                && dec[1] == msg::CUE
                && crc16_ccitt_false(&dec[..n - 2]) == u16::from_le_bytes([dec[n - 2], dec[n - 1]]);
            ok.then(|| match dec[PAYLOAD_AT] {
                1 => Some(Cue::TPose),
                2 => Some(Cue::NPose),
                3 => Some(Cue::Rotate),
                4 => Some(Cue::MoveUpperArm),
                5 => Some(Cue::MoveForearm),
                6 => Some(Cue::LeanTorso),
                7 => Some(Cue::MoveLeftUpperArm),
                8 => Some(Cue::MoveLeftForearm),
                _ => None,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cue_frames_round_trip_and_damage_is_ignored() {
        let mut bytes = Vec::new();
        encode_cue(Some(Cue::TPose), &mut bytes);
        encode_cue(Some(Cue::NPose), &mut bytes);
        encode_cue(None, &mut bytes);
        let moves = [
            Cue::Rotate,
            Cue::MoveUpperArm,
            Cue::MoveForearm,
            Cue::LeanTorso,
            Cue::MoveLeftUpperArm,
            Cue::MoveLeftForearm,
        ];
        for c in moves {
            encode_cue(Some(c), &mut bytes);
        }
        let mut want = vec![Some(Cue::TPose), Some(Cue::NPose), None];
        want.extend(moves.map(Some));
        assert_eq!(decode_cues(&bytes), want);
        bytes[3] ^= 0x40;
        assert_eq!(decode_cues(&bytes).len(), 8, "the damaged frame is dropped");
    }
}
