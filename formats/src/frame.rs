//! The frame a predicted mesh lives in (DESIGN.md section 6): the front
//! camera's, with x right, y up, z towards the viewer and the origin at the
//! look-at point. There the six silhouette cameras of every sample are one
//! fixed set, so a network never needs a sample's world cameras.

use crate::camera::Camera;
use crate::mesh::Mesh;
use crate::meta::View;
use glam::{DMat3, DMat4, DVec3};

/// The six views in the order of the shards' `sil0..sil5`.
pub const VIEW_NAMES: [&str; 6] = ["front", "back", "left", "right", "top", "bottom"];

/// The distance of the frame's cameras from the origin (DESIGN.md section 6):
/// the eye of the front camera is at (0, 0, 3).
pub const CAMERA_DISTANCE: f64 = 3.0;
/// Their vertical (and horizontal) field of view, in degrees.
pub const FOV_Y_DEG: f64 = 50.0;

/// The frame's six cameras ([`six_cameras`] at [`CAMERA_DISTANCE`] and
/// [`FOV_Y_DEG`]) at `size x size` pixels: what the training data's
/// silhouettes, refinement and the meshes' previews are rendered with.
pub fn frame_cameras(size: u32) -> [Camera; 6] {
    six_cameras(CAMERA_DISTANCE, FOV_Y_DEG, size, size)
}

/// The front camera of the frame (camera 0 of [`frame_cameras`]).
pub fn front_camera(size: u32) -> Camera {
    frame_cameras(size)[0]
}

/// The fixed six cameras in the front frame for a front camera at
/// `distance` from its target: front (0, 0, d) up +y, back (0, 0, -d) up +y,
/// left (-d, 0, 0) up +y, right (d, 0, 0) up +y, top (0, d, 0) up -z,
/// bottom (0, -d, 0) up +z; all looking at the origin.
pub fn six_cameras(distance: f64, fov_y_deg: f64, width: u32, height: u32) -> [Camera; 6] {
    let d = distance;
    let cam = |position: [f64; 3], up: [f64; 3]| Camera { position, target: [0.0; 3], up, fov_y_deg, width, height };
    [
        cam([0.0, 0.0, d], [0.0, 1.0, 0.0]),
        cam([0.0, 0.0, -d], [0.0, 1.0, 0.0]),
        cam([-d, 0.0, 0.0], [0.0, 1.0, 0.0]),
        cam([d, 0.0, 0.0], [0.0, 1.0, 0.0]),
        cam([0.0, d, 0.0], [0.0, 0.0, -1.0]),
        cam([0.0, -d, 0.0], [0.0, 0.0, 1.0]),
    ]
}

/// How a sample's level mesh (model coordinates) maps into its front frame:
/// `p_frame = R (model_to_world p)`, R the rotation of the front camera's
/// `world_to_camera` (its target is the world origin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontFrame {
    pub model_to_frame: DMat4,
    /// The front camera's distance to its target.
    pub distance: f64,
    pub fov_y_deg: f64,
    pub width: u32,
    pub height: u32,
}

impl FrontFrame {
    /// The frame of a view (a sample's metadata flattens one).
    pub fn of_view(view: &View) -> Self {
        let front = &view.front.camera;
        let rotation = DMat3::from_mat4(front.world_to_camera());
        let target = DVec3::from(front.target);
        // Camera space, shifted so the target is the origin; for the dataset's
        // cameras (target at the world origin) this is the rotation alone.
        let to_frame = DMat4::from_translation(rotation * (-target)) * DMat4::from_mat3(rotation);
        let m = view.model_to_world;
        let model_to_world = DMat4::from_cols_array_2d(&m).transpose();
        Self {
            model_to_frame: to_frame * model_to_world,
            distance: (DVec3::from(front.position) - target).length(),
            fov_y_deg: front.fov_y_deg,
            width: front.width,
            height: front.height,
        }
    }

    /// A model-space point in the frame.
    pub fn point(&self, p: DVec3) -> DVec3 {
        self.model_to_frame.transform_point3(p)
    }

    /// A model-space direction (a normal) in the frame, unit length.
    pub fn normal(&self, n: DVec3) -> DVec3 {
        // model_to_world is a uniform scale, so the linear part maps normals too.
        self.model_to_frame.transform_vector3(n).normalize_or_zero()
    }

    /// The level mesh in the frame.
    pub fn mesh(&self, mesh: &Mesh) -> Mesh {
        Mesh::new(mesh.positions.iter().map(|&p| self.point(p)).collect(), mesh.faces.clone())
    }

    /// The sample's six cameras in the frame.
    pub fn cameras(&self) -> [Camera; 6] {
        six_cameras(self.distance, self.fov_y_deg, self.width, self.height)
    }
}
