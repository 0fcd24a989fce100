//! carictl's client of caricd, shared by `carictl replay` and the load
//! bench: a recorded session as timed wire events ([`plan`]), one drawing
//! stream driven by them with every answer accounted for ([`drive`]), and a
//! synthesis fetched in chunks ([`synthesize`]). The daemon is reached only
//! through `caric-wire`.

pub mod drive;
pub mod plan;
pub mod synthesize;

use std::str::FromStr;

use caric_wire::connect::ConnectError;
use caric_wire::v1::{RefusalCode, Size};

/// Why talking to the daemon failed (a refused edit is not an error: it is
/// an answer, counted in [`drive::Ledger`]).
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    #[error(transparent)]
    Connect(#[from] ConnectError),
    #[error("the call failed: {:?}: {}", .0.code(), .0.message())]
    Call(#[from] tonic::Status),
    #[error("the Open was refused: {}: {message}", code.as_str_name())]
    OpenRefused { code: RefusalCode, message: String },
    #[error("the daemon ended the stream with {pending} answer(s) outstanding")]
    Ended { pending: usize },
    #[error("no answer to event {index} within {seconds} s")]
    NoAnswer { index: u64, seconds: u64 },
    #[error("the daemon's answer makes no sense: {0}")]
    Unexpected(String),
}

/// A preview size as given on a command line: `WIDTHxHEIGHT`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewSize(pub Size);

impl FromStr for PreviewSize {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("{s:?} is not WIDTHxHEIGHT, e.g. 455x568");
        let (w, h) = s.split_once(['x', '×']).ok_or_else(bad)?;
        let (width, height) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
        Ok(Self(Size { width, height }))
    }
}

/// The `q`-quantile (0 to 1, nearest rank) of `sorted`, ascending; NaN
/// when it is empty.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preview_sizes_parse_as_width_x_height() {
        assert_eq!(
            "455x568".parse::<PreviewSize>().unwrap().0,
            Size {
                width: 455,
                height: 568
            }
        );
        for bad in ["455", "x568", "455x", "-1x2", "455x568x3"] {
            assert!(
                bad.parse::<PreviewSize>().unwrap_err().contains("WIDTHxHEIGHT"),
                "{bad}"
            );
        }
    }

    #[test]
    fn quantiles_are_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(
            (
                quantile(&v, 0.5),
                quantile(&v, 0.9),
                quantile(&v, 0.99),
                quantile(&v, 1.0)
            ),
            (50.0, 90.0, 99.0, 100.0)
        );
        assert_eq!(quantile(&[7.0], 0.5), 7.0);
        assert_eq!(quantile(&[1.0, 2.0], 0.0), 1.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
