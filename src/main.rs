//! The `webtraction` binary: parse the command line, run, map errors to exit codes
//! (documented in `error.rs`).

use clap::Parser;

fn main() {
    let cli = webtraction::cli::Cli::parse();
    if let Err(e) = webtraction::app::run(cli) {
        eprintln!("webtraction: {e}");
        std::process::exit(e.exit_code());
    }
}
