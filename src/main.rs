//! The `precess` command line (SPEC §9). Exit codes: 0 success, 2 bad input, 1 runtime failure.

mod cli;

fn main() {
    std::process::exit(cli::main());
}
