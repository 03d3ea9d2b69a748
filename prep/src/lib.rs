//! The prep stages of rdsr: list a collection and split it, normalise each
//! mesh, smooth it into two more levels with bilateral normal filtering,
//! and choose the 36 PCA-based front views (DESIGN.md sections 1-3).

pub mod bilateral;
pub mod cli;
pub mod collection;
pub mod config;
pub mod normalise;
pub mod object;
pub mod pca;
pub mod princeton;
pub mod split;
pub mod views;
