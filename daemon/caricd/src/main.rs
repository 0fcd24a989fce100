//! `caricd [--listen ADDR] [--photo PATH] [limits…]`: serves caricshop.v1
//! and the tablet page until Ctrl-C, printing the page's address. Logs go
//! to stderr, filtered by `RUST_LOG` (default `info`).

use std::process::ExitCode;

use clap::Parser;
use tracing_subscriber::EnvFilter;

#[derive(Parser)]
#[command(
    name = "caricd",
    version,
    about = "The caricshop daemon: drawing sessions over gRPC."
)]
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
    let scheme = if cli.config.tls_cert.is_some() { "https" } else { "http" };
    let addr = listener
        .local_addr()
        .map_or_else(|_| cli.config.listen.to_string(), |a| a.to_string());
    let token = if cli.config.token.is_some() {
        "#token=YOUR_TOKEN"
    } else {
        ""
    };
    println!("caricd: the tablet page is at {scheme}://{addr}/{token} once the models are loaded (a few seconds)");
    println!("caricd: the console: cargo run --release -p caric-tui -- --addr {scheme}://{addr}");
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
