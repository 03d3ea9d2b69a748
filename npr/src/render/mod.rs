//! The renderers: the hard one of the render stage (a BVH over each mesh
//! (`bvh`), front views ray cast through the pixel centres (`raycast`),
//! rasterised silhouettes (`raster`)) and the differentiable one's kernels
//! (silhouettes with their gradient: the antialiased hard outline
//! (`antialias`) or SoftRas' soft union, `silhouette`, over the shared
//! types of `kernel` and the coarse pass of `binning`), the visibility
//! buffer with barycentric gradients (`zbuffer`), and their benchmark
//! workloads (`silhouette_workload`).

pub mod antialias;
pub(crate) mod binning;
pub mod bvh;
pub mod camera;
pub mod kernel;
pub mod raster;
pub mod raycast;
pub mod silhouette;
pub mod silhouette_workload;
pub mod zbuffer;
