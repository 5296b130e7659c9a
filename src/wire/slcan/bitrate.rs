//! The SLCAN bitrates: `S0`..`S8` and their bit rates.

use super::SlcanError;

/// The SLCAN bitrates (`S0`..`S8`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SlcanBitrate {
    /// `S0`: 10 kbit/s.
    K10,
    /// `S1`: 20 kbit/s.
    K20,
    /// `S2`: 50 kbit/s.
    K50,
    /// `S3`: 100 kbit/s.
    K100,
    /// `S4`: 125 kbit/s.
    K125,
    /// `S5`: 250 kbit/s.
    K250,
    /// `S6`: 500 kbit/s.
    K500,
    /// `S7`: 800 kbit/s.
    K800,
    /// `S8`: 1 Mbit/s.
    M1,
}

const BITRATES: [(SlcanBitrate, u32); 9] = [
    (SlcanBitrate::K10, 10_000),
    (SlcanBitrate::K20, 20_000),
    (SlcanBitrate::K50, 50_000),
    (SlcanBitrate::K100, 100_000),
    (SlcanBitrate::K125, 125_000),
    (SlcanBitrate::K250, 250_000),
    (SlcanBitrate::K500, 500_000),
    (SlcanBitrate::K800, 800_000),
    (SlcanBitrate::M1, 1_000_000),
];

impl SlcanBitrate {
    /// The bitrate for `bps` bit/s.
    ///
    /// # Errors
    /// [`SlcanError::UnsupportedBitrate`] naming `bps` if no `Sn` command sets it.
    pub fn from_bps(bps: u32) -> Result<Self, SlcanError> {
        BITRATES
            .iter()
            .find(|(_, b)| *b == bps)
            .map(|(r, _)| *r)
            .ok_or(SlcanError::UnsupportedBitrate(bps))
    }

    /// Bits per second.
    pub fn bps(self) -> u32 {
        BITRATES[self.code() as usize].1
    }

    /// The digit `n` of `Sn` (0..=8).
    pub fn code(self) -> u8 {
        BITRATES
            .iter()
            .position(|(r, _)| *r == self)
            .unwrap_or_default() as u8
    }

    /// The bitrate for the digit `n` of `Sn`, if 0..=8.
    pub fn from_code(code: u8) -> Option<Self> {
        BITRATES.get(code as usize).map(|(r, _)| *r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::slcan::SlcanCommand;

    #[test]
    fn bitrates() {
        let all = [
            10_000, 20_000, 50_000, 100_000, 125_000, 250_000, 500_000, 800_000, 1_000_000,
        ];
        for (i, bps) in all.into_iter().enumerate() {
            let r = SlcanBitrate::from_bps(bps).unwrap();
            assert_eq!(r.bps(), bps);
            assert_eq!(r.code() as usize, i);
            let line = SlcanCommand::SetBitrate(r).encode();
            assert_eq!(line.as_bytes(), format!("S{i}\r").as_bytes());
        }
        let e = SlcanBitrate::from_bps(83_333).unwrap_err();
        assert_eq!(e, SlcanError::UnsupportedBitrate(83_333));
        assert!(e.to_string().contains("83333"));
        assert_eq!(
            SlcanCommand::decode(b"S9"),
            Err(SlcanError::UnknownBitrateCode('9'))
        );
    }
}
