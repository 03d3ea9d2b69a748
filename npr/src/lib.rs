//! Rendering for rdsr: a BVH over each mesh, ray-cast front views (mask,
//! shading-normal map, depth), rasterised silhouettes, and the render
//! stage that writes one WebDataset shard per object; and line drawings:
//! curvature (Rusinkiewicz 2004), occluding and suggestive contours
//! (DeCarlo et al. 2003) with ray-cast visibility, and the sketch stage.

pub mod bvh;
pub mod chain;
pub mod config;
pub mod contours;
pub mod creases;
pub mod curvature;
pub mod draw;
pub mod font;
pub mod manifest;
pub mod perview;
pub mod preview;
pub mod raster;
pub mod render;
pub mod samples;
pub mod segment;
pub mod sketch;
pub mod sketches;
pub mod strokes;
pub mod suggestive;
pub mod svg;
pub mod visibility;
