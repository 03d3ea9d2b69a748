//! The built-in example collection of rdsr: a small zoo of closed, genus-0
//! meshes with bumps, ridges, valleys and limbs, generated deterministically
//! by mapping the vertices of a subdivided icosahedron onto smooth surfaces
//! that are graphs over the sphere (star-shaped or of revolution).

pub mod check;
pub mod icosphere;
pub mod profile;
pub mod radial;
pub mod revolution;
pub mod shape;
pub mod zoo;

pub use shape::{Object, Pose, Shape};
pub use zoo::{write_zoo, zoo};
