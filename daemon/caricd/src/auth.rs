//! Security for tablets on a network: the bearer token every call must
//! carry, TLS, and the rule that both are off only on loopback.

use std::net::SocketAddr;
use std::sync::Arc;

use tonic::service::Interceptor;
use tonic::transport::{Identity, ServerTlsConfig};
use tonic::{Request, Status};

use crate::config::Config;
use crate::error::CallError;

#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    #[error(
        "{addr} is not a loopback address, so caricd needs TLS (--tls-cert, --tls-key) and a bearer token (--token) there; \
         --insecure serves without them (a trusted network only)"
    )]
    Exposed { addr: SocketAddr },
    #[error("TLS {path}: {source}")]
    Read {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    #[error("an empty or non-ASCII --token: it travels in an HTTP header")]
    Token,
    #[error("--token-file {path}: {source}")]
    TokenFile {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
}

/// `config` with `--token-file`'s first line as its token.
pub fn read_token_file(mut config: Config) -> Result<Config, SecurityError> {
    if let Some(path) = config.token_file.take() {
        let text = std::fs::read_to_string(&path).map_err(|source| SecurityError::TokenFile { path, source })?;
        config.token = Some(text.lines().next().unwrap_or_default().trim().to_string());
    }
    Ok(config)
}

/// Checks `authorization: Bearer TOKEN` on every call when a token is set.
#[derive(Clone)]
pub struct Bearer(Option<Arc<[u8]>>);

impl Bearer {
    pub fn new(config: &Config) -> Result<Self, SecurityError> {
        match &config.token {
            None => Ok(Self(None)),
            Some(t) if t.is_empty() || !t.bytes().all(|b| b.is_ascii_graphic()) => Err(SecurityError::Token),
            Some(t) => Ok(Self(Some(t.as_bytes().into()))),
        }
    }
}

impl Bearer {
    /// Whether an `authorization` header's value (if any) carries the token;
    /// always when no token is set. The scheme is case-insensitive (RFC 7235).
    pub fn admits(&self, authorization: Option<&str>) -> bool {
        let Some(token) = &self.0 else { return true };
        let given = authorization
            .and_then(|v| v.split_once(' '))
            .filter(|(scheme, _)| scheme.eq_ignore_ascii_case("bearer"));
        given.is_some_and(|(_, given)| same(given.trim_start_matches(' ').as_bytes(), token))
    }
}

impl Interceptor for Bearer {
    fn call(&mut self, request: Request<()>) -> Result<Request<()>, Status> {
        let given = request.metadata().get("authorization").and_then(|v| v.to_str().ok());
        if self.admits(given) {
            Ok(request)
        } else {
            Err(CallError::Unauthenticated.into())
        }
    }
}

/// Equal, in time that depends neither on where they differ nor on their
/// lengths: their SHA-256 digests compared in constant time.
fn same(a: &[u8], b: &[u8]) -> bool {
    use sha2::{Digest, Sha256};
    use subtle::ConstantTimeEq;
    Sha256::digest(a).ct_eq(&Sha256::digest(b)).into()
}

/// The TLS configuration, if any; refuses to serve off loopback without
/// TLS and a token unless `--insecure`.
pub fn tls(config: &Config, addr: SocketAddr) -> Result<Option<ServerTlsConfig>, SecurityError> {
    let tls = match (&config.tls_cert, &config.tls_key) {
        (Some(cert), Some(key)) => {
            let read = |path: &std::path::PathBuf| {
                std::fs::read(path).map_err(|source| SecurityError::Read {
                    path: path.clone(),
                    source,
                })
            };
            let timeout = std::time::Duration::from_secs(config.tls_handshake_timeout_s);
            Some(
                ServerTlsConfig::new()
                    .identity(Identity::from_pem(read(cert)?, read(key)?))
                    .timeout(timeout),
            )
        }
        _ => None,
    };
    if !addr.ip().is_loopback() && !config.insecure && (tls.is_none() || config.token.is_none()) {
        return Err(SecurityError::Exposed { addr });
    }
    Ok(tls)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bearer(token: Option<&str>) -> Bearer {
        Bearer::new(&Config {
            token: token.map(str::to_string),
            ..Config::default()
        })
        .unwrap()
    }

    #[test]
    fn a_token_file_gives_its_first_line_and_a_missing_one_is_an_error() {
        let dir = std::env::temp_dir().join(format!("caricd-token-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("token");
        std::fs::write(&path, "s3cret\nignored\n").unwrap();
        let config = read_token_file(Config {
            token_file: Some(path.clone()),
            ..Config::default()
        })
        .unwrap();
        assert_eq!(config.token.as_deref(), Some("s3cret"));
        assert!(Bearer::new(&config).unwrap().admits(Some("Bearer s3cret")));
        std::fs::write(&path, "\n").unwrap();
        let empty = read_token_file(Config {
            token_file: Some(path.clone()),
            ..Config::default()
        })
        .unwrap();
        assert!(
            matches!(Bearer::new(&empty), Err(SecurityError::Token)),
            "an empty file is refused as an empty token"
        );
        let missing = read_token_file(Config {
            token_file: Some(dir.join("none")),
            ..Config::default()
        });
        assert!(matches!(missing, Err(SecurityError::TokenFile { .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_scheme_is_case_insensitive_and_the_token_exact() {
        let b = bearer(Some("s3cret"));
        for ok in ["Bearer s3cret", "bearer s3cret", "BEARER s3cret", "Bearer  s3cret"] {
            assert!(b.admits(Some(ok)), "{ok}");
        }
        for bad in [
            "Bearer s3cre",
            "Bearer s3cret2",
            "Basic s3cret",
            "s3cret",
            "Bearers3cret",
            "",
        ] {
            assert!(!b.admits(Some(bad)), "{bad}");
        }
        assert!(!b.admits(None));
        assert!(bearer(None).admits(None), "no token set: everything is admitted");
    }
}
