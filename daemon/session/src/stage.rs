//! The pipeline's stages as a session's timings name them: one enum, so
//! that no timing is dropped for a name nobody knows. On the wire they are
//! the protocol's own strings ([`Stage::name`]), converted at the edge.

/// A timed step of a session, named after the paper's Table 1 where it has
/// a row there (render is the first half of its detailEnhance row), and
/// the daemon's own steps beside them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    ShapeRec,
    Sketch,
    CaricInfer,
    CaricRecon,
    /// caricRecon's expression (§4.3): the sketch's read and its transfer
    /// onto the exaggerated neutral face.
    Expression,
    /// The interactive preview: the photo warped by M_c, at the client's size.
    Preview,
    /// Syncing an edit to the daemon's journal.
    Journal,
    /// An edit's last event received to its answer sent.
    RoundTrip,
    Render,
    DetailEnhance,
    Warping3d,
    BgFusing,
    ReShading,
    /// The mouth and ear edits of §6.2, on the synthesized photo.
    Refinement,
    /// The synthesized photo encoded.
    Encode,
}

impl Stage {
    pub const ALL: [Stage; 15] = [
        Stage::ShapeRec,
        Stage::Sketch,
        Stage::CaricInfer,
        Stage::CaricRecon,
        Stage::Expression,
        Stage::Preview,
        Stage::Journal,
        Stage::RoundTrip,
        Stage::Render,
        Stage::DetailEnhance,
        Stage::Warping3d,
        Stage::BgFusing,
        Stage::ReShading,
        Stage::Refinement,
        Stage::Encode,
    ];

    /// The name in Table 1's spelling, as the protocol and the console show it.
    pub fn name(self) -> &'static str {
        match self {
            Stage::ShapeRec => "shapeRec",
            Stage::Sketch => "sketch",
            Stage::CaricInfer => "caricInfer",
            Stage::CaricRecon => "caricRecon",
            Stage::Expression => "expression",
            Stage::Preview => "preview",
            Stage::Journal => "journal",
            Stage::RoundTrip => "roundTrip",
            Stage::Render => "render",
            Stage::DetailEnhance => "detailEnhance",
            Stage::Warping3d => "3dWarping",
            Stage::BgFusing => "bgFusing",
            Stage::ReShading => "reShading",
            Stage::Refinement => "refinement",
            Stage::Encode => "encode",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stage_is_listed_once_with_a_name_of_its_own() {
        let names: std::collections::HashSet<&str> = Stage::ALL.iter().map(|s| s.name()).collect();
        assert_eq!(names.len(), Stage::ALL.len());
        // `ALL` is exhaustive: a new variant fails to compile here until listed.
        for s in Stage::ALL {
            match s {
                Stage::ShapeRec
                | Stage::Sketch
                | Stage::CaricInfer
                | Stage::CaricRecon
                | Stage::Expression
                | Stage::Preview
                | Stage::Journal
                | Stage::RoundTrip
                | Stage::Render
                | Stage::DetailEnhance
                | Stage::Warping3d
                | Stage::BgFusing
                | Stage::ReShading
                | Stage::Refinement
                | Stage::Encode => {}
            }
        }
    }
}
