//! Every wire protocol as a pure state machine (SPEC §2, §6): fed bytes, frames and times,
//! returning frames, replies and events. Nothing here does I/O, spawns, sleeps or reads a
//! clock; time comes in as an argument (nanoseconds of any monotonic clock).
//!
//! The controller's link drivers ([`crate::backend`]) and `hil-sim` (the far end) use the same
//! codecs; the fuzz targets exercise them directly.
//!
//! - [`calibration`]: high voltage ↔ amplifier input ↔ DAC code, per channel;
//! - [`canopen`]: the CiA 301 / CiA 401 subset, one file per service;
//! - [`peer`]: the far end's state machines (CANopen module, SLCAN adapter, serial bridge);
//! - [`readback`]: echoed output codes compared with the recent history of sent ones;
//! - [`serial_frame`]: the binary protocol of the serial D/A bridge (`docs/serial-protocol.md`);
//! - [`slcan`]: the Lawicel ASCII protocol of serial-line CAN adapters, both directions.

pub mod calibration;
pub mod canopen;
pub mod peer;
pub mod readback;
pub mod serial_frame;
pub mod slcan;
