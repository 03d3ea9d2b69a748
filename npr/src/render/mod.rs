//! The hard renderer: a BVH over each mesh (`bvh`), front views ray cast
//! through the pixel centres (`raycast`) and rasterised silhouettes (`raster`).

pub mod bvh;
pub mod raster;
pub mod raycast;
