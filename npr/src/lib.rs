//! Rendering and line drawing for rdsr, in three folders:
//!
//! * [`render`]: the hard renderer: a BVH over each mesh, ray-cast front
//!   views (mask, shading-normal map, depth) and rasterised silhouettes.
//! * [`lines`]: line drawings: curvature (Rusinkiewicz 2004), occluding and
//!   suggestive contours (DeCarlo et al. 2003) with ray-cast visibility,
//!   strokes and SVG, their configuration (`configs/npr.toml`) and
//!   `rdsr-npr draw` on user files.
//! * [`stage`]: the stages built on them: the sketch stage (`rdsr-npr run`,
//!   `OUT/sketches/`), the render stage (`rdsr-render run`, one WebDataset
//!   shard per object), the manifest and the contact sheets (`rdsr-preview`).

pub mod lines;
pub mod render;
pub mod stage;
