//! Triangle-mesh geometry for caricshop, in the style of libigl: one operation
//! per module, named by its noun; shapes are stated in the doc comments
//! (`vtx2xyz: #V×3`, `tri2vtx: #F×3`). Nothing here knows about photos,
//! networks, async runtimes or servers.

pub mod arap;
pub mod bilaplacian;
pub mod boundary_loops;
pub mod bounded_distortion;
pub mod cotmatrix;
pub mod deformation_transfer;
pub mod edge_topology;
pub mod euler_characteristic;
pub mod grid;
pub mod grid_spline;
pub mod harmonic;
pub mod massmatrix;
pub mod min_quad_with_fixed;
pub mod min_quad_with_pairs;
pub mod obj;
pub mod orientation;
pub mod per_vertex_normals;
pub mod polyline2;
pub mod sparse_rows;
pub mod subdivision;
pub mod uv_raster;

pub use arap::{Arap, ArapConstraint, ArapError};
pub use bilaplacian::bilaplacian;
pub use boundary_loops::boundary_loops;
pub use bounded_distortion::{BoundedDistortion, DistortionLimits, DistortionReport, deformation_gradient};
pub use cotmatrix::{cotmatrix, laplacian_coordinates};
pub use deformation_transfer::{DeformationTransfer, Gradients};
pub use edge_topology::{EdgeTopology, TopologyError};
pub use euler_characteristic::euler_characteristic;
pub use grid::grid_tri2vtx;
pub use grid_spline::grid_spline;
pub use harmonic::{Harmonic, harmonic};
pub use massmatrix::massmatrix_barycentric;
pub use min_quad_with_fixed::{Cholesky, MinQuadWithFixed, SolveError};
pub use min_quad_with_pairs::MinQuadWithPairs;
pub use obj::obj;
pub use orientation::is_consistently_oriented;
pub use per_vertex_normals::per_vertex_normals;
pub use sparse_rows::SparseRows;
pub use subdivision::Subdivision;
pub use uv_raster::UvRaster;
