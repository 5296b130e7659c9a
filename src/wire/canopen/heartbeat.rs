//! Heartbeat producer (COB-ID 0x700 + node): one NMT state byte. The module watches the
//! controller's heartbeat as a consumer (object 0x1016, set up by the start-up sequence).

use super::{COB_HEARTBEAT, CanFrame, NmtState, NodeId};

/// Heartbeat producer frame (COB 0x700 + node, one state byte).
pub fn encode_heartbeat(node: NodeId, state: NmtState) -> CanFrame {
    CanFrame::from_parts(
        node.cob(COB_HEARTBEAT),
        [state.code(), 0, 0, 0, 0, 0, 0, 0],
        1,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::test_node as n;

    #[test]
    fn heartbeat_bytes() {
        let h = encode_heartbeat(n(3), NmtState::Operational);
        assert_eq!((h.id(), h.data()), (0x703, &[0x05][..]));
        assert_eq!(
            encode_heartbeat(n(3), NmtState::PreOperational).data(),
            &[0x7F]
        );
        assert_eq!(encode_heartbeat(n(3), NmtState::Stopped).data(), &[0x04]);
    }
}
