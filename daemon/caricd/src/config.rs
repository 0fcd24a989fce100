//! caricd's configuration: flags, each also read from a `CARICD_*`
//! environment variable.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use caric_stages::caric_infer::caricnet;

#[derive(Debug, Clone, clap::Args)]
pub struct Config {
    /// Address to serve gRPC on.
    #[arg(long, env = "CARICD_LISTEN", default_value = "127.0.0.1:50051")]
    pub listen: SocketAddr,
    /// Largest gRPC message accepted or sent, in bytes (an Open carries the
    /// whole photo): 32 MiB.
    #[arg(long, env = "CARICD_MAX_MESSAGE_BYTES", default_value_t = 32 << 20)]
    pub max_message_bytes: usize,
    /// Most pixels (width × height) a photo may have: 50 megapixels.
    #[arg(long, env = "CARICD_MAX_PHOTO_PIXELS", default_value_t = 50_000_000)]
    pub max_photo_pixels: u64,
    /// Largest photo Upload takes, in bytes: 64 MiB.
    #[arg(long, env = "CARICD_MAX_UPLOAD_BYTES", default_value_t = 64 << 20)]
    pub max_upload_bytes: u64,
    /// Most client connections open at once: 256; one over it is closed
    /// as soon as it is accepted.
    #[arg(long, env = "CARICD_MAX_CONNECTIONS", default_value_t = 256)]
    pub max_connections: usize,
    /// Most HTTP/2 streams (calls) open at once on one connection: 16 (a
    /// tablet needs two or three).
    #[arg(long, env = "CARICD_MAX_STREAMS_PER_CONNECTION", default_value_t = 16)]
    pub max_streams_per_connection: u32,
    /// A TLS handshake not done in this many seconds is dropped: 10.
    #[arg(long, env = "CARICD_TLS_HANDSHAKE_TIMEOUT_S", default_value_t = 10)]
    pub tls_handshake_timeout_s: u64,
    /// Most syntheses waiting or running at once over all sessions: 8 (one
    /// a session); one over it is refused, to be asked again.
    #[arg(long, env = "CARICD_MAX_SYNTHESES", default_value_t = 8)]
    pub max_syntheses: usize,
    /// The memory the sessions may hold in all, MiB: 12,288. Each is
    /// charged what a session on its photo's size holds at its peak (160
    /// MiB + 96 bytes a pixel: 1.23 GiB at 12 MP); an Open over it is
    /// refused.
    #[arg(long, env = "CARICD_MEMORY_BUDGET_MIB", default_value_t = 12 << 10)]
    pub memory_budget_mib: u64,
    /// Most uploads being received at once: 4.
    #[arg(long, env = "CARICD_MAX_CONCURRENT_UPLOADS", default_value_t = 4)]
    pub max_concurrent_uploads: usize,
    /// An upload that sends no chunk for this many seconds is ended: 30.
    #[arg(long, env = "CARICD_UPLOAD_CHUNK_TIMEOUT_S", default_value_t = 30)]
    pub upload_chunk_timeout_s: u64,
    /// Most MiB of uploaded photos kept in all: 1,024.
    #[arg(long, env = "CARICD_MAX_STORED_PHOTOS_MIB", default_value_t = 1 << 10)]
    pub max_stored_photos_mib: u64,
    /// Most drawing sessions open at once, those being opened included.
    #[arg(long, env = "CARICD_MAX_SESSIONS", default_value_t = 64)]
    pub max_sessions: usize,
    /// Most client events one drawing stream may send (each pen-sample
    /// batch counts): a million, hours of drawing at 120 samples a second.
    #[arg(long, env = "CARICD_MAX_EVENTS_PER_STREAM", default_value_t = 1_000_000)]
    pub max_events_per_stream: u64,
    /// Most accepted edits a session holds, over all its streams and the
    /// daemon's restarts: 20,000 (its journal's length, and what a restart
    /// replays).
    #[arg(long, env = "CARICD_MAX_EDITS_PER_SESSION", default_value_t = 20_000)]
    pub max_edits_per_session: u64,
    /// Most MiB of edits a session's journal holds: 64.
    #[arg(long, env = "CARICD_MAX_JOURNAL_MIB", default_value_t = 64)]
    pub max_journal_mib: u64,
    /// Most pen samples in one stroke: 10,000 (over a minute at 120 a
    /// second).
    #[arg(long, env = "CARICD_MAX_STROKE_SAMPLES", default_value_t = 10_000)]
    pub max_stroke_samples: usize,
    /// A drawing stream with no event for this many seconds is closed
    /// (DEADLINE_EXCEEDED); a session with no stream for as long is ended
    /// and its journal deleted, an uploaded photo unused as long forgotten:
    /// 15 minutes.
    #[arg(long, env = "CARICD_IDLE_TIMEOUT_S", default_value_t = 900)]
    pub idle_timeout_s: u64,
    /// A tablet page's session (Attach) whose stream stopped without End —
    /// its tab closed — is ended after this many seconds unless resumed
    /// (a reload): 60.
    #[arg(long, env = "CARICD_DETACH_GRACE_S", default_value_t = 60)]
    pub detach_grace_s: u64,
    /// A session set aside (its journal did not read or replay, or its work
    /// panicked) keeps its directory this many days for an operator to look
    /// at, then it is deleted: 7.
    #[arg(long, env = "CARICD_SET_ASIDE_RETENTION_DAYS", default_value_t = 7, value_parser = clap::value_parser!(u64).range(1..))]
    pub set_aside_retention_days: u64,
    /// The caricNet model that infers λ; `--naive` uses naiveDeform (λ = 1)
    /// instead.
    #[arg(long, env = "CARICD_CARICNET", default_value_os_t = caricnet::default_path())]
    pub caricnet: PathBuf,
    /// caricInfer by naiveDeform (handle deformation alone), no caricNet.
    #[arg(long, env = "CARICD_NAIVE")]
    pub naive: bool,
    /// The photo the tablet page opens when its user picks none.
    #[arg(long, env = "CARICD_PHOTO")]
    pub photo: Option<PathBuf>,
    /// Where each session's photo and accepted edits are journalled, to be
    /// restored when the daemon starts again.
    #[arg(long, env = "CARICD_JOURNAL", default_value = "caricd-journal")]
    pub journal: PathBuf,
    /// TLS certificate chain (PEM); with `--tls-key`, caricd speaks TLS.
    #[arg(long, env = "CARICD_TLS_CERT", requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    /// TLS private key (PEM) of `--tls-cert`.
    #[arg(long, env = "CARICD_TLS_KEY", requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// The bearer token every call must carry (`authorization: Bearer
    /// TOKEN`).
    #[arg(long, env = "CARICD_TOKEN", hide_env_values = true, conflicts_with = "token_file")]
    pub token: Option<String>,
    /// The same read from a file (its first line), so that the token shows
    /// in no process list.
    #[arg(long, env = "CARICD_TOKEN_FILE")]
    pub token_file: Option<PathBuf>,
    /// Serves an address off loopback without TLS or without a token (a
    /// trusted network only); otherwise both are required there.
    #[arg(long, env = "CARICD_INSECURE")]
    pub insecure: bool,
}

impl Config {
    pub fn idle_timeout(&self) -> Duration {
        Duration::from_secs(self.idle_timeout_s)
    }

    pub fn detach_grace(&self) -> Duration {
        Duration::from_secs(self.detach_grace_s)
    }

    pub fn set_aside_retention(&self) -> Duration {
        Duration::from_secs(self.set_aside_retention_days * 24 * 3600)
    }
}

impl Default for Config {
    /// The configuration with no flags given (`CARICD_*` variables still
    /// apply).
    fn default() -> Self {
        use clap::{Args, FromArgMatches};
        let command = Config::augment_args(clap::Command::new("caricd").no_binary_name(true));
        let matches = command
            .try_get_matches_from(std::iter::empty::<&str>())
            .expect("the flags' defaults parse");
        Config::from_arg_matches(&matches).expect("the flags' defaults parse")
    }
}
