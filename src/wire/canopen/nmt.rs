//! Network management (CiA 301): NMT commands (COB-ID 0x000) and the NMT states that
//! heartbeats carry.

use super::{COB_NMT, CanFrame, CanOpenError, NodeId};

/// NMT command specifiers (CiA 301).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtCommand {
    /// 0x01: enter Operational.
    Start,
    /// 0x02: enter Stopped.
    Stop,
    /// 0x80: enter Pre-operational.
    EnterPreOperational,
    /// 0x81: reset the application.
    ResetNode,
    /// 0x82: reset communication.
    ResetCommunication,
}

impl NmtCommand {
    /// The command specifier byte.
    pub fn code(self) -> u8 {
        match self {
            NmtCommand::Start => 0x01,
            NmtCommand::Stop => 0x02,
            NmtCommand::EnterPreOperational => 0x80,
            NmtCommand::ResetNode => 0x81,
            NmtCommand::ResetCommunication => 0x82,
        }
    }

    /// Parses a command specifier byte.
    ///
    /// # Errors
    /// [`CanOpenError::UnknownNmtCommand`] for any other byte.
    pub fn from_code(code: u8) -> Result<Self, CanOpenError> {
        Ok(match code {
            0x01 => NmtCommand::Start,
            0x02 => NmtCommand::Stop,
            0x80 => NmtCommand::EnterPreOperational,
            0x81 => NmtCommand::ResetNode,
            0x82 => NmtCommand::ResetCommunication,
            other => return Err(CanOpenError::UnknownNmtCommand(other)),
        })
    }
}

/// NMT states as carried by heartbeat messages (CiA 301).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtState {
    /// 0x00: boot-up message.
    BootUp,
    /// 0x04: Stopped.
    Stopped,
    /// 0x05: Operational.
    Operational,
    /// 0x7F: Pre-operational.
    PreOperational,
}

impl NmtState {
    /// The state byte.
    pub fn code(self) -> u8 {
        match self {
            NmtState::BootUp => 0x00,
            NmtState::Stopped => 0x04,
            NmtState::Operational => 0x05,
            NmtState::PreOperational => 0x7F,
        }
    }

    /// Parses a state byte.
    ///
    /// # Errors
    /// [`CanOpenError::UnknownNmtState`] for any other byte.
    pub fn from_code(code: u8) -> Result<Self, CanOpenError> {
        Ok(match code {
            0x00 => NmtState::BootUp,
            0x04 => NmtState::Stopped,
            0x05 => NmtState::Operational,
            0x7F => NmtState::PreOperational,
            other => return Err(CanOpenError::UnknownNmtState(other)),
        })
    }
}

/// NMT command frame (COB 0x000): `[command, node]`; `None` addresses all nodes (node 0).
pub fn encode_nmt(command: NmtCommand, target: Option<NodeId>) -> CanFrame {
    let node = target.map_or(0, NodeId::get);
    CanFrame::from_parts(COB_NMT, [command.code(), node, 0, 0, 0, 0, 0, 0], 2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::test_node as n;

    #[test]
    fn nmt_bytes() {
        let f = encode_nmt(NmtCommand::Start, Some(n(5)));
        assert_eq!((f.id(), f.data()), (0x000, &[0x01, 0x05][..]));
        let f = encode_nmt(NmtCommand::ResetNode, None);
        assert_eq!(f.data(), &[0x81, 0x00]);
        assert_eq!(encode_nmt(NmtCommand::Stop, None).data()[0], 0x02);
        assert_eq!(
            encode_nmt(NmtCommand::EnterPreOperational, None).data()[0],
            0x80
        );
    }
}
