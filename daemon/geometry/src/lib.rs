//! Triangle-mesh geometry for caricshop, in the style of libigl: one operation
//! per module, named by its noun; shapes are stated in the doc comments
//! (`vtx2xyz: #V×3`, `tri2vtx: #F×3`). Nothing here knows about photos,
//! networks, async runtimes or servers.

pub mod boundary_loops;
pub mod edge_topology;
pub mod euler_characteristic;
pub mod orientation;
pub mod sparse_rows;
pub mod subdivision;

pub use boundary_loops::boundary_loops;
pub use edge_topology::{EdgeTopology, TopologyError};
pub use euler_characteristic::euler_characteristic;
pub use orientation::is_consistently_oriented;
pub use sparse_rows::SparseRows;
pub use subdivision::Subdivision;
