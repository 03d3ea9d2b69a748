//! Rendering for rdsr: a BVH over each mesh, ray-cast front views (mask,
//! shading-normal map, depth), rasterised silhouettes, and the render
//! stage that writes one WebDataset shard per object.

pub mod bvh;
pub mod raster;
pub mod manifest;
pub mod render;
pub mod samples;
pub mod preview;
pub mod font;
