//! Rendering for rdsr: a BVH over each mesh, ray-cast front views (mask,
//! shading-normal map, depth), rasterised silhouettes, and the render
//! stage that writes one WebDataset shard per object.

pub mod bvh;
pub mod font;
pub mod manifest;
pub mod preview;
pub mod raster;
pub mod render;
pub mod samples;
