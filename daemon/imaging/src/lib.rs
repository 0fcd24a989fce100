//! Images for caricshop: decoding photos safely, resampling under affine maps,
//! and drawing overlays. Pixel coordinates are continuous, with pixel (i, j)
//! covering [i, i+1)×[j, j+1) and its centre at (i+0.5, j+0.5).

pub mod edge_samples;
pub mod fill_holes;
pub mod graphcut;
pub mod lab;
pub mod luma;
pub mod masked_blur;
pub mod overlay;
pub mod photo;
pub mod plane;
pub mod poisson;
pub mod poisson_coarse;
pub mod polygon_coverage;
pub mod polygon_mask;
pub mod rasterize;
pub mod resample;
pub mod sh_lighting;

pub use edge_samples::{EdgeSamples, edge_samples};
pub use fill_holes::fill_holes;
pub use image;
pub use image::RgbImage;
pub use luma::luma;
pub use masked_blur::masked_blur;
pub use photo::{PhotoError, PhotoLimits, decode_photo, photo_size, read_photo, without_metadata};
pub use plane::{Plane, Rect};
pub use polygon_coverage::polygon_coverage;
pub use polygon_mask::polygon_mask;
pub use resample::{Border, sample_bicubic, sample_bilinear, warp_affine};
