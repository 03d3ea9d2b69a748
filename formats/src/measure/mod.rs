//! Measuring a predicted mesh against the truth (DESIGN.md section 7): the
//! paper's metrics ([`metrics`]: depth map error, normal distance,
//! Chamfer-L2, F-score, mask IoU) over closest-point queries ([`closest`]),
//! the ground-truth level meshes in a sample's frame ([`truth`]) and the
//! masks' median extent that sketches are scaled to ([`mask_extent`]). Shared
//! by `rdsr-eval` and the trainer's validation, so both report the same
//! figures.

pub mod closest;
pub mod mask_extent;
pub mod metrics;
pub mod truth;
