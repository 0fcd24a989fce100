//! `caric-tui [--addr URL] [--ca PEM] [--token T] [--interval-ms N]`: the
//! operator console of a caricd (see tui/README.md).

use std::process::ExitCode;

use caric_tui::monitor::{Backoff, Watch};
use caric_wire::connect::Target;
use clap::Parser;

#[derive(Parser)]
#[command(
    name = "caric-tui",
    version,
    about = "caricshop's operator console: a caricd's sessions and stage timings."
)]
struct Cli {
    #[command(flatten)]
    target: Target,
    /// Time between the daemon's snapshots, ms (0: the daemon's default, 1 s).
    #[arg(long, default_value_t = 1000)]
    interval_ms: u32,
}

#[tokio::main]
async fn main() -> ExitCode {
    let cli = Cli::parse();
    // A bad address, CA file or token is the operator's to fix, not a
    // daemon to wait for.
    if let Err(e) = cli.target.connect_lazy() {
        eprintln!("caric-tui: {e}");
        return ExitCode::from(2);
    }
    let watch = Watch {
        target: cli.target,
        interval_ms: cli.interval_ms,
        backoff: Backoff::default(),
    };
    match caric_tui::console::run(watch).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("caric-tui: {e}");
            ExitCode::FAILURE
        }
    }
}
