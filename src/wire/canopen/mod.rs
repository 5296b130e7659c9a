//! CANopen codec (CiA 301 / CiA 401 subset) for the analog-output module behind the `can` and
//! `slcan` backends, and for `hil-sim`, which plays that module: one codec, both ends.
//!
//! Pure: no I/O, no allocation. Encoders return [`CanFrame`] values (a fixed 8-byte array);
//! [`decode`] classifies any frame and never panics. One file per service: `frame` (frames,
//! node ids, COB-IDs), `nmt`, `sdo`, `pdo` (RPDO2, SYNC, TPDO1 feedback), `heartbeat`,
//! `startup` (the start-up SDO list) and `message` (every frame classified).
//!
//! # Frames used
//!
//! | COB-ID          | what                          | data                                   |
//! |-----------------|-------------------------------|----------------------------------------|
//! | `0x000`         | NMT command                   | `[command, node]` (node 0 = all nodes) |
//! | `0x080`         | SYNC                          | empty (or a 1-byte counter)            |
//! | `0x080 + node`  | EMCY                          | code u16, register u8, 5 bytes (see [`Emcy`]) |
//! | `0x180 + node`  | TPDO1: measured state (hil-sim) | θ u16, φ i16, w_A i16, LE (see [`FeedbackCodes`]) |
//! | `0x280 + node`  | TPDO2: readback of 0x6411 sub 1..3 as applied | three INTEGER16 |
//! | `0x300 + node`  | RPDO2: object 0x6411 sub 1..3 | three INTEGER16, little-endian         |
//! | `0x580 + node`  | SDO server → client           | 8 bytes                                |
//! | `0x600 + node`  | SDO client → server           | 8 bytes                                |
//! | `0x700 + node`  | heartbeat                     | `[state]`                              |
//!
//! # Module mapping caveat
//!
//! RPDO2 here is 6 bytes: the module's RPDO2 mapping (object 0x1601) must hold exactly the
//! three entries 0x6411 sub 1..3. CiA 401 devices whose default mapping has four entries
//! expect 8 bytes and may reject a 6-byte PDO; such a module needs remapping (not done by
//! [`startup_sdos`]).
//!
//! # Start-up SDOs
//!
//! [`startup_sdos`] produces the expedited downloads that make the module fail safe by
//! itself: 0x6444 sub 1..3 (analog output error value, INTEGER32 = the DAC code for 0 V),
//! then 0x6443 sub 1..3 (analog output error mode, UNSIGNED8 = 1: apply the error value),
//! 0x1029 sub 1 = 0 (a communication error puts it in pre-operational, where it ignores
//! RPDOs until NMT start), optionally the TPDO2 readback mapping of 0x6411 sub 1..3, 0x1017
//! (its own heartbeat, which the controller consumes), then 0x1016 sub 1 (consumer
//! heartbeat time: the module watches the controller's heartbeat and enters its error state
//! when it stops).
//!
//! # Supervision
//!
//! [`ModuleWatch`] is the controller's side of the module's heartbeat, boot-up and EMCY;
//! [`crate::wire::readback`] compares TPDO2 with what was sent.

mod emcy;
mod error;
mod frame;
mod heartbeat;
mod message;
mod nmt;
mod pdo;
mod sdo;
mod startup;
mod supervision;

pub use emcy::{
    COB_EMCY, EMCY_BUS_OFF_RECOVERED, EMCY_GENERIC, EMCY_HEARTBEAT, EMCY_NO_ERROR, Emcy,
    emcy_code_description, encode_emcy,
};
pub use error::{CanOpenError, ProtocolViolation};
pub use frame::{
    COB_HEARTBEAT, COB_NMT, COB_RPDO2, COB_SDO_RX, COB_SDO_TX, COB_SYNC, COB_TPDO1, COB_TPDO2,
    CanFrame, MAX_STANDARD_ID, NodeId,
};
pub use heartbeat::encode_heartbeat;
pub use message::{CanOpenMessage, decode};
pub use nmt::{NmtCommand, NmtState, encode_nmt};
pub use pdo::{
    Feedback, FeedbackCodes, OBJ_ANALOG_OUTPUT_16, PHI_RAD_PER_LSB, QuantisedFeedback,
    THETA_RAD_PER_LSB, W_A_M_PER_LSB, encode_rpdo2, encode_sync, encode_tpdo1_feedback,
    encode_tpdo2_readback,
};
pub use sdo::{
    SDO_ABORT, SDO_ABORT_CODES, SDO_DOWNLOAD_RESPONSE, SdoData, SdoDownload, SdoRequest,
    SdoResponse, abort_code_description, decode_sdo_response,
};
pub use startup::{
    COMM_ERROR_NO_CHANGE, COMM_ERROR_PRE_OPERATIONAL, COMM_ERROR_STOPPED,
    OBJ_ANALOG_OUTPUT_ERROR_MODE, OBJ_ANALOG_OUTPUT_ERROR_VALUE, OBJ_CONSUMER_HEARTBEAT_TIME,
    OBJ_ERROR_BEHAVIOUR, OBJ_PRODUCER_HEARTBEAT_TIME, OBJ_TPDO2_COMMUNICATION, OBJ_TPDO2_MAPPING,
    PDO_COB_ID_INVALID, READBACK_SDO_COUNT, STARTUP_SDO_COUNT, StartupConfig,
    TRANSMISSION_EVENT_DRIVEN, mapping_entry, startup_sdos,
};
pub use supervision::{ModuleTrip, ModuleWatch};

/// Node `id` (tests: a valid id).
#[cfg(test)]
fn test_node(id: u8) -> NodeId {
    NodeId::new(id).unwrap()
}
