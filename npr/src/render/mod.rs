//! The renderers: the hard one of the render stage (a BVH over each mesh
//! (`bvh`), front views ray cast through the pixel centres (`raycast`),
//! rasterised silhouettes (`raster`)) and the differentiable one's kernels
//! (silhouettes with their gradient: the antialiased hard outline
//! (`antialias`) and SoftRas' soft union (`soft`), the visibility buffer
//! with barycentric gradients (`zbuffer`), and their benchmark workloads).

pub mod antialias;
pub mod bvh;
pub mod camera;
pub mod raster;
pub mod raycast;
pub mod soft;
pub mod soft_workload;
pub mod zbuffer;
