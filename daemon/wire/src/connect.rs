//! Reaching a caricd: plain HTTP/2 for `http://` addresses, TLS for
//! `https://` ones (the given CA, or the public web roots), and the bearer
//! token on every call.

use std::path::PathBuf;

use tonic::metadata::{Ascii, MetadataValue};
use tonic::service::Interceptor;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::{Certificate, Channel, ClientTlsConfig, Endpoint};
use tonic::{Request, Status};

/// A channel to a caricd whose calls carry the bearer token; give it to
/// `CaricClient::new` or `MonitorClient::new`.
pub type Connection = InterceptedService<Channel, Bearer>;

#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    #[error("address {addr}: {source}")]
    Address {
        addr: String,
        source: tonic::transport::Error,
    },
    #[error("CA certificate {path}: {source}")]
    Ca { path: PathBuf, source: std::io::Error },
    #[error("the token is not valid in an HTTP header (printable ASCII only)")]
    Token,
    #[error("TLS: {0}")]
    Tls(tonic::transport::Error),
    #[error("connecting to {addr}: {source}")]
    Connect {
        addr: String,
        source: tonic::transport::Error,
    },
}

/// Where a daemon is and how to reach it: the flags every client takes.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct Target {
    /// The daemon: `http://HOST:PORT`, or `https://HOST:PORT` for TLS.
    #[cfg_attr(
        feature = "clap",
        arg(long, env = "CARICD_ADDR", default_value = "http://127.0.0.1:50051")
    )]
    pub addr: String,
    /// PEM file of the CA that signed the daemon's certificate (for a
    /// self-signed one); without it, the public web roots.
    #[cfg_attr(feature = "clap", arg(long, env = "CARICD_CA"))]
    pub ca: Option<PathBuf>,
    /// The daemon's bearer token.
    #[cfg_attr(feature = "clap", arg(long, env = "CARICD_TOKEN", hide_env_values = true))]
    pub token: Option<String>,
}

impl Target {
    /// The daemon at `addr`, with no CA file and no token.
    pub fn new(addr: impl Into<String>) -> Self {
        Self {
            addr: addr.into(),
            ca: None,
            token: None,
        }
    }

    /// Connects now (an error if the daemon is not there).
    pub async fn connect(&self) -> Result<Connection, ConnectError> {
        let endpoint = self.endpoint()?;
        let channel = endpoint.connect().await.map_err(|source| ConnectError::Connect {
            addr: self.addr.clone(),
            source,
        })?;
        Ok(InterceptedService::new(channel, self.bearer()?))
    }

    /// A channel that connects at its first call and reconnects after a
    /// failure (for long-lived clients such as the console).
    pub fn connect_lazy(&self) -> Result<Connection, ConnectError> {
        Ok(InterceptedService::new(self.endpoint()?.connect_lazy(), self.bearer()?))
    }

    fn endpoint(&self) -> Result<Endpoint, ConnectError> {
        let address = |source| ConnectError::Address {
            addr: self.addr.clone(),
            source,
        };
        let mut endpoint = Endpoint::from_shared(self.addr.clone())
            .map_err(address)?
            .tcp_nodelay(true);
        if self.addr.starts_with("https://") {
            let tls = match &self.ca {
                Some(path) => {
                    let pem = std::fs::read(path).map_err(|source| ConnectError::Ca {
                        path: path.clone(),
                        source,
                    })?;
                    ClientTlsConfig::new().ca_certificate(Certificate::from_pem(pem))
                }
                None => ClientTlsConfig::new().with_webpki_roots(),
            };
            endpoint = endpoint.tls_config(tls).map_err(ConnectError::Tls)?;
        }
        Ok(endpoint)
    }

    fn bearer(&self) -> Result<Bearer, ConnectError> {
        let value = match &self.token {
            None => None,
            Some(token) => Some(format!("Bearer {token}").parse().map_err(|_| ConnectError::Token)?),
        };
        Ok(Bearer(value))
    }
}

/// Adds `authorization: Bearer TOKEN` to every call (nothing without a
/// token).
#[derive(Debug, Clone)]
pub struct Bearer(Option<MetadataValue<Ascii>>);

impl Interceptor for Bearer {
    fn call(&mut self, mut request: Request<()>) -> Result<Request<()>, Status> {
        if let Some(value) = &self.0 {
            request.metadata_mut().insert("authorization", value.clone());
        }
        Ok(request)
    }
}
