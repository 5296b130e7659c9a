//! `hil-sim`: the simulated amplifier and shell for hardware-in-the-loop runs.
fn main() {
    eprintln!("hil-sim: not built yet");
    std::process::exit(1);
}
