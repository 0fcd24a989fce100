//! `Caric.Synthesize`: the caricature photo (and mesh) of an open session,
//! its chunks assembled and checked against the totals they announce.

use caric_wire::connect::Connection;
use caric_wire::v1::caric_client::CaricClient;
use caric_wire::v1::synthesis_progress::Progress;
use caric_wire::v1::{Chunk, ImageFormat, Opened, Size, StageTiming, SynthesizeRequest};

use crate::ClientError;

/// A finished synthesis.
#[derive(Debug, Clone, PartialEq)]
pub struct Synthesis {
    /// The encoded picture, in `format`.
    pub picture: Vec<u8>,
    pub picture_size: Size,
    pub format: ImageFormat,
    /// M_c as OBJ text, when asked for.
    pub mesh: Option<Vec<u8>>,
    /// The daemon's time for the whole synthesis, ms.
    pub total_ms: f64,
}

/// Synthesizes the session `opened` names as PNG, with its mesh if
/// `include_mesh`; `on_stage` sees each stage as it finishes.
pub async fn synthesize(
    connection: Connection,
    opened: &Opened,
    include_mesh: bool,
    mut on_stage: impl FnMut(&StageTiming),
) -> Result<Synthesis, ClientError> {
    let request = SynthesizeRequest {
        session_id: opened.session_id.clone(),
        token: opened.token.clone(),
        format: ImageFormat::Png.into(),
        include_mesh,
    };
    let mut progress = CaricClient::new(connection).synthesize(request).await?.into_inner();
    let (mut picture, mut mesh) = (Assembly::default(), Assembly::default());
    while let Some(message) = progress.message().await? {
        match message.progress {
            Some(Progress::StageDone(stage)) => on_stage(&stage),
            Some(Progress::Picture(chunk)) => picture.add(chunk, "picture")?,
            Some(Progress::Mesh(chunk)) => mesh.add(chunk, "mesh")?,
            Some(Progress::Done(done)) => {
                let format = done.format();
                let mesh = match (include_mesh, mesh.finish("mesh")?) {
                    (true, None) => {
                        return Err(ClientError::Unexpected("the mesh was asked for but never came".into()));
                    }
                    (_, mesh) => mesh,
                };
                let picture = picture
                    .finish("picture")?
                    .ok_or_else(|| ClientError::Unexpected("Done before any picture".into()))?;
                let picture_size = done.picture_size.unwrap_or_default();
                return Ok(Synthesis {
                    picture,
                    picture_size,
                    format,
                    mesh,
                    total_ms: done.total_ms,
                });
            }
            None => return Err(ClientError::Unexpected("an empty SynthesisProgress".into())),
        }
    }
    Err(ClientError::Unexpected("the synthesis ended without Done".into()))
}

/// A whole put together from its chunks, which come in order.
#[derive(Debug, Default)]
struct Assembly {
    /// The whole's size, as the first chunk announced it.
    total: Option<u64>,
    bytes: Vec<u8>,
}

impl Assembly {
    fn add(&mut self, chunk: Chunk, what: &str) -> Result<(), ClientError> {
        let bad = |why: String| ClientError::Unexpected(format!("{what} chunk at {}: {why}", chunk.offset));
        let total = *self.total.get_or_insert(chunk.total_bytes);
        if chunk.total_bytes != total {
            return Err(bad(format!(
                "says the whole is {} bytes, an earlier one {total}",
                chunk.total_bytes
            )));
        }
        if chunk.offset != self.bytes.len() as u64 {
            return Err(bad(format!("expected the chunk at {}", self.bytes.len())));
        }
        if chunk.offset + chunk.data.len() as u64 > total {
            return Err(bad(format!("{} bytes run past the whole's {total}", chunk.data.len())));
        }
        self.bytes.extend_from_slice(&chunk.data);
        Ok(())
    }

    /// The whole, if any chunk came; an error if it is short.
    fn finish(&mut self, what: &str) -> Result<Option<Vec<u8>>, ClientError> {
        match self.total {
            None => Ok(None),
            Some(total) if total == self.bytes.len() as u64 => Ok(Some(std::mem::take(&mut self.bytes))),
            Some(total) => Err(ClientError::Unexpected(format!(
                "{what}: {} of {total} bytes came",
                self.bytes.len()
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk(offset: u64, total_bytes: u64, data: &[u8]) -> Chunk {
        Chunk {
            offset,
            total_bytes,
            data: data.to_vec(),
        }
    }

    #[test]
    fn chunks_assemble_in_order_to_their_announced_total() {
        let mut a = Assembly::default();
        a.add(chunk(0, 5, b"ab"), "picture").unwrap();
        a.add(chunk(2, 5, b"cde"), "picture").unwrap();
        assert_eq!(a.finish("picture").unwrap().as_deref(), Some(&b"abcde"[..]));
        assert_eq!(Assembly::default().finish("mesh").unwrap(), None);
    }

    #[test]
    fn gaps_overlaps_overruns_changed_totals_and_short_wholes_are_refused() {
        let mut a = Assembly::default();
        a.add(chunk(0, 5, b"ab"), "picture").unwrap();
        for (bad, says) in [
            (chunk(3, 5, b"d"), "expected the chunk at 2"),
            (chunk(1, 5, b"bc"), "expected the chunk at 2"),
            (chunk(2, 6, b"c"), "an earlier one 5"),
            (chunk(2, 5, b"cdef"), "run past"),
        ] {
            let e = a.add(bad, "picture").unwrap_err().to_string();
            assert!(e.contains(says), "{e}");
        }
        assert!(a.finish("picture").unwrap_err().to_string().contains("2 of 5 bytes"));
    }
}
