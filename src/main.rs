//! The `precess` command line.
fn main() {}
