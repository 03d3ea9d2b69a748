//! Line drawing: curvature, occluding and suggestive contours, visibility and strokes,
//! tied together by [`sketch::Sketcher`]; its config (`configs/npr.toml`) and `rdsr-npr draw`.

pub mod chain;
pub mod config;
pub mod contours;
pub mod creases;
pub mod curvature;
pub mod draw;
pub mod perview;
pub mod segment;
pub mod sketch;
pub mod strokes;
pub mod suggestive;
pub mod svg;
pub mod visibility;
