//! The hardware link drivers: the tick side every hardware backend shares ([`HwBackend`],
//! in [`io_thread`]) and one I/O thread per protocol: the serial bridge ([`serial`]), the
//! CANopen master over SocketCAN ([`can`]) and through an SLCAN adapter ([`slcan`]); the I/O
//! thread's watch on its own heartbeat ([`beat`]) and the pacing of its code sets by the
//! slew limit ([`pacing`]).

pub mod beat;
pub mod can;
pub mod io_thread;
pub mod pacing;
pub mod serial;
pub mod slcan;

pub use io_thread::HwBackend;
