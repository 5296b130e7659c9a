//! The controller's watch on the module: its heartbeat (configured by 0x1017 at start-up),
//! its boot-up message and its EMCYs. Pure: fed decoded messages and times, it says when the
//! module may no longer be doing what the controller believes.

use super::{CanOpenMessage, Emcy, NmtState, NodeId};

/// Why the module is no longer trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModuleTrip {
    /// A boot-up message: the module reset and lost its start-up configuration (and its
    /// outputs went to their power-on value).
    BootUp,
    /// A heartbeat with a state other than operational (e.g. pre-operational after its
    /// consumer heartbeat timed out, with 0x1029 = 0).
    State(NmtState),
    /// No heartbeat for longer than the consumer timeout.
    HeartbeatLost {
        /// Time since the last heartbeat (or since the watch was armed), ms.
        since_ms: u64,
    },
    /// An emergency message other than "error reset".
    Emcy(Emcy),
}

/// The consumer of the module's heartbeat, boot-up and EMCY.
///
/// Disarmed (during the start-up, when the module is still pre-operational) it only records
/// what it sees; [`arm`](Self::arm)ed, the first violation is returned once, then the watch
/// stays quiet until it is armed again (after a recovery).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModuleWatch {
    node: NodeId,
    timeout_ns: u64,
    armed: bool,
    tripped: bool,
    last_hb_ns: Option<u64>,
    last_state: Option<NmtState>,
    armed_at_ns: u64,
}

impl ModuleWatch {
    /// A disarmed watch of `node` whose heartbeat may be missing for `timeout_ms`.
    pub fn new(node: NodeId, timeout_ms: u32) -> Self {
        Self {
            node,
            timeout_ns: u64::from(timeout_ms) * 1_000_000,
            armed: false,
            tripped: false,
            last_hb_ns: None,
            last_state: None,
            armed_at_ns: 0,
        }
    }

    /// Starts watching at `now_ns` (the module has been started and is operational).
    pub fn arm(&mut self, now_ns: u64) {
        self.armed = true;
        self.tripped = false;
        self.armed_at_ns = now_ns;
    }

    /// Stops watching (start-up, recovery).
    pub fn disarm(&mut self) {
        self.armed = false;
    }

    /// Whether the watch is armed.
    pub fn is_armed(&self) -> bool {
        self.armed
    }

    /// The state of the module's last heartbeat, if one was seen.
    pub fn last_state(&self) -> Option<NmtState> {
        self.last_state
    }

    /// The consumer timeout, ms.
    pub fn timeout_ms(&self) -> u64 {
        self.timeout_ns / 1_000_000
    }

    fn trip(&mut self, t: ModuleTrip) -> Option<ModuleTrip> {
        if self.armed && !self.tripped {
            self.tripped = true;
            Some(t)
        } else {
            None
        }
    }

    /// A message received at `now_ns`; messages of other nodes and other services are
    /// ignored.
    pub fn on_message(&mut self, msg: &CanOpenMessage, now_ns: u64) -> Option<ModuleTrip> {
        match *msg {
            CanOpenMessage::Heartbeat { node, state } if node == self.node => {
                self.last_hb_ns = Some(now_ns);
                self.last_state = Some(state);
                match state {
                    NmtState::Operational => None,
                    NmtState::BootUp => self.trip(ModuleTrip::BootUp),
                    other => self.trip(ModuleTrip::State(other)),
                }
            }
            CanOpenMessage::Emcy { node, emcy } if node == self.node && emcy.is_error() => {
                self.trip(ModuleTrip::Emcy(emcy))
            }
            _ => None,
        }
    }

    /// Checks the heartbeat's age at `now_ns`.
    pub fn poll(&mut self, now_ns: u64) -> Option<ModuleTrip> {
        if !self.armed || self.tripped {
            return None;
        }
        let last = self
            .last_hb_ns
            .map_or(self.armed_at_ns, |t| t.max(self.armed_at_ns));
        let since = now_ns.saturating_sub(last);
        if since > self.timeout_ns {
            return self.trip(ModuleTrip::HeartbeatLost {
                since_ms: since / 1_000_000,
            });
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::canopen::test_node as n;

    const MS: u64 = 1_000_000;

    fn hb(node: u8, state: NmtState) -> CanOpenMessage {
        CanOpenMessage::Heartbeat {
            node: n(node),
            state,
        }
    }

    #[test]
    fn disarmed_watch_only_records() {
        let mut w = ModuleWatch::new(n(1), 300);
        assert_eq!(w.on_message(&hb(1, NmtState::PreOperational), 0), None);
        assert_eq!(w.last_state(), Some(NmtState::PreOperational));
        assert_eq!(w.poll(10_000 * MS), None);
    }

    #[test]
    fn armed_watch_trips_once_per_arming() {
        let mut w = ModuleWatch::new(n(1), 300);
        w.arm(0);
        assert_eq!(w.on_message(&hb(1, NmtState::Operational), 100 * MS), None);
        assert_eq!(w.poll(399 * MS), None);
        assert_eq!(
            w.poll(401 * MS),
            Some(ModuleTrip::HeartbeatLost { since_ms: 301 })
        );
        assert_eq!(w.poll(900 * MS), None, "reported once");
        w.arm(1000 * MS);
        // Another node's heartbeat does not count.
        assert_eq!(w.on_message(&hb(2, NmtState::BootUp), 1001 * MS), None);
        assert_eq!(
            w.on_message(&hb(1, NmtState::BootUp), 1002 * MS),
            Some(ModuleTrip::BootUp)
        );
        w.arm(2000 * MS);
        assert_eq!(
            w.on_message(&hb(1, NmtState::PreOperational), 2001 * MS),
            Some(ModuleTrip::State(NmtState::PreOperational))
        );
        w.arm(3000 * MS);
        let reset = Emcy::new(0, 0);
        let emcy = CanOpenMessage::Emcy {
            node: n(1),
            emcy: reset,
        };
        assert_eq!(w.on_message(&emcy, 3001 * MS), None, "error reset");
        let err = Emcy::new(0x8130, 0x11);
        let emcy = CanOpenMessage::Emcy {
            node: n(1),
            emcy: err,
        };
        assert_eq!(w.on_message(&emcy, 3002 * MS), Some(ModuleTrip::Emcy(err)));
    }

    #[test]
    fn arming_restarts_the_heartbeat_clock() {
        let mut w = ModuleWatch::new(n(1), 300);
        w.on_message(&hb(1, NmtState::Operational), 0);
        // Armed long after the last heartbeat: the timeout counts from the arming.
        w.arm(5000 * MS);
        assert_eq!(w.poll(5200 * MS), None);
        assert!(w.poll(5301 * MS).is_some());
    }
}
