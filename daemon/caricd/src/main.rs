//! `caricd [--listen ADDR] [limits…]`: serves caricshop.v1 until Ctrl-C.
//! Logs go to stderr, filtered by `RUST_LOG` (default `info`).

use std::process::ExitCode;

use clap::Parser;
use tracing_subscriber::EnvFilter;

#[derive(Parser)]
#[command(name = "caricd", version, about = "The caricshop daemon: drawing sessions over gRPC.")]
struct Cli {
    #[command(flatten)]
    config: caricd::Config,
}

#[tokio::main]
async fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")))
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let listener = match tokio::net::TcpListener::bind(cli.config.listen).await {
        Ok(l) => l,
        Err(e) => {
            tracing::error!("cannot listen on {}: {e}", cli.config.listen);
            return ExitCode::FAILURE;
        }
    };
    tokio::select! {
        served = caricd::serve(listener, cli.config) => match served {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                tracing::error!("{e}");
                ExitCode::FAILURE
            }
        },
        _ = tokio::signal::ctrl_c() => {
            tracing::info!("interrupted");
            ExitCode::SUCCESS
        }
    }
}
