//! The `hagg` binary: parse, run, map errors to one line on stderr and a non-zero exit code.

use clap::Parser;

fn main() {
    let cli = hagg::cli::args::Cli::parse();
    if let Err(e) = hagg::cli::run(cli) {
        // A closed pipe (`hagg info x | head`) is not a failure.
        if e.chain().any(|c| {
            c.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
        }) {
            return;
        }
        eprintln!("hagg: error: {e:#}");
        std::process::exit(1);
    }
}
