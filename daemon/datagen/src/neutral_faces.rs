//! The neutral faces of the photos at hand: every face shapeRec fits, its
//! expression taken off through the rig (§4.3's M⁰, as a session finds it),
//! which the average face and caricNet's training faces are made of — an
//! average of smiles would make every neutral face's difference from it
//! (Brennan's caricature, "auto") a frown.

use std::path::{Path, PathBuf};

use caric_imaging::{PhotoLimits, RgbImage, read_photo};
use caric_stages::{FaceFit, ShapeRec};

use caric_stages::expression::{BlendshapeNet, RigWeights, blendshapes, neutral_of_fit};
use caric_stages::shape_rec::FaceFrame;
use sha2::{Digest, Sha256};

/// One photo's faces, largest first (shapeRec's order).
pub struct PhotoFaces {
    /// The photo's file name.
    pub file: String,
    pub sha256: String,
    /// Width and height, px.
    pub size: [u32; 2],
    pub faces: Vec<NeutralFit>,
}

/// A fitted face without its expression.
pub struct NeutralFit {
    /// M⁰'s base vertices, `#468×3` photo px.
    pub vtx2xyz: Vec<[f32; 3]>,
    /// The frame shapeRec fits to them.
    pub frame: FaceFrame,
    /// The rig weights that took the photo's expression off (each ≤ 0).
    pub take_off: RigWeights,
}

/// The photo at `path` (its file name, pixels) and the faces shapeRec fits
/// in it, largest first.
pub fn fitted_photo(sr: &mut ShapeRec, path: &Path) -> Result<(String, RgbImage, Vec<FaceFit>), String> {
    let photo = read_photo(path, PhotoLimits::default()).map_err(|e| format!("{}: {e}", path.display()))?;
    let fits = sr.run(&photo).map_err(|e| format!("{}: {e}", path.display()))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok((name, photo, fits))
}

/// Fits every photo and takes each face's expression off with the bundled
/// blendshape model.
pub fn neutral_faces(sr: &mut ShapeRec, photos: &[PathBuf]) -> Result<Vec<PhotoFaces>, String> {
    let net = BlendshapeNet::load(&blendshapes::default_path()).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    for path in photos {
        let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let (file, photo, fits) = fitted_photo(sr, path)?;
        let mut faces = Vec::new();
        for (k, fit) in fits.iter().enumerate() {
            let (m0, vtx2xyz) =
                neutral_of_fit(sr.topology(), fit, &net).map_err(|e| format!("{file} face {k}: {e}"))?;
            let frame = sr
                .frame(&vtx2xyz)
                .ok_or_else(|| format!("{file} face {k}: the neutral face is degenerate"))?;
            faces.push(NeutralFit {
                vtx2xyz,
                frame,
                take_off: m0.weights,
            });
        }
        eprintln!("{file}: {} face(s)", faces.len());
        out.push(PhotoFaces {
            file,
            sha256: format!("{:x}", Sha256::digest(&bytes)),
            size: [photo.width(), photo.height()],
            faces,
        });
    }
    Ok(out)
}
