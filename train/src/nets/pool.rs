//! Vertex-align pooling (Pixel2Mesh, Wang et al. 2018): each vertex takes
//! the feature under its projection in the front camera, by bilinear
//! sampling of a feature map that covers the image. The projection is the
//! renderer's ([`rdsr_formats::camera::Pinhole`], pixel centres at
//! integers), written in tensor ops so that positions that move (DM-Net
//! samples its displacement map at the deformed mesh) get gradients.

use anyhow::{bail, Result};
use burn::tensor::ops::{GridSampleOptions, GridSamplePaddingMode, InterpolateMode};
use burn::tensor::Tensor;
use glam::DVec3;
use rdsr_formats::camera::Pinhole;
use rdsr_formats::Camera;

/// The front camera of the frame (at `(0, 0, d)`, looking at the origin,
/// up +y) as a projection to `grid_sample` coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontProjection {
    distance: f64,
    pub width: f64,
    pub height: f64,
    pinhole: Pinhole,
}

impl FrontProjection {
    /// Refuses a camera that is not the frame's front camera.
    pub fn new(cam: &Camera) -> Result<Self> {
        let f = cam.frame();
        let d = DVec3::from(cam.position);
        if d.x.abs() > 1e-12
            || d.y.abs() > 1e-12
            || d.z <= 0.0
            || DVec3::from(cam.target).length() > 1e-12
            || (f.up - DVec3::Y).length() > 1e-9
        {
            bail!("vertex-align pooling needs the frame's front camera (on +z, looking at the origin, up +y)");
        }
        Ok(Self { distance: d.z, width: cam.width as f64, height: cam.height as f64, pinhole: cam.pinhole() })
    }

    /// Pixel position `(u, v)` (pixel centres at integers) of a frame point, on the host.
    pub fn pixel(&self, p: DVec3) -> (f64, f64) {
        let uv = self.pinhole.project(p - DVec3::new(0.0, 0.0, self.distance));
        (uv.x, uv.y)
    }

    /// `grid_sample` coordinates `[B, 1, V, 2]` of vertices `[B, V, 3]`:
    /// `x = (2 u + 1) / W - 1`, `y = (2 v + 1) / H - 1`, so -1 and 1 are the
    /// image's outer edges (`align_corners = false`), whatever the size of the
    /// feature map sampled.
    pub fn grid(&self, verts: Tensor<3>) -> Tensor<4> {
        let [b, v, _] = verts.dims();
        let x = verts.clone().slice([0..b, 0..v, 0..1]);
        let y = verts.clone().slice([0..b, 0..v, 1..2]);
        let z = verts.slice([0..b, 0..v, 2..3]);
        let inv_depth = z.neg().add_scalar(self.distance).recip();
        let k = &self.pinhole;
        let u = (x * inv_depth.clone()).mul_scalar(k.fx()).add_scalar(k.cx());
        let vv = (y * inv_depth).mul_scalar(-k.fy()).add_scalar(k.cy());
        let gx = u.mul_scalar(2.0 / self.width).add_scalar(1.0 / self.width - 1.0);
        let gy = vv.mul_scalar(2.0 / self.height).add_scalar(1.0 / self.height - 1.0);
        Tensor::cat(vec![gx, gy], 2).reshape([b, 1, v, 2])
    }
}

/// Bilinear samples `[B, V, C]` of `features` `[B, C, h, w]` at `grid`
/// `[B, 1, V, 2]` (zeros outside the image, as Pixel2Mesh).
pub fn sample(features: Tensor<4>, grid: Tensor<4>) -> Tensor<3> {
    let [b, c, _, _] = features.dims();
    let v = grid.dims()[2];
    let opts = GridSampleOptions::new(InterpolateMode::Bilinear)
        .with_padding_mode(GridSamplePaddingMode::Zeros)
        .with_align_corners(false);
    features.grid_sample_2d(grid, opts).reshape([b, c, v]).swap_dims(1, 2)
}

/// Vertex-align pooling of fixed points (the template's vertices): the
/// bilinear taps are computed on the host, and pooling is a product with
/// the matrix of the taps, the same values as [`sample`] (zeros outside)
/// at a fraction of its cost on the CPU backend (grid sampling
/// 8 x 256 x 4 x 4 at 2562 points took 350 ms there).
#[derive(Debug, Clone)]
pub struct VertexAlign {
    /// Pixel position (pixel centres at integers) of each point.
    pixels: Vec<(f64, f64)>,
    width: f64,
    height: f64,
    /// The xyz appended to the features, `[1, V, 3]`.
    xyz: Tensor<3>,
}

impl VertexAlign {
    pub fn new(points: &[[f32; 3]], proj: &FrontProjection, device: &burn::tensor::Device) -> Self {
        let pixels = points.iter().map(|p| proj.pixel(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))).collect();
        let flat: Vec<f32> = points.iter().flatten().copied().collect();
        let xyz = Tensor::from_data(burn::tensor::TensorData::new(flat, [1, points.len(), 3]), device);
        Self { pixels, width: proj.width, height: proj.height, xyz }
    }

    /// The features `[B, C, h, w]` under each point, then its xyz: `[B, V, C + 3]`
    /// (Pixel2Mesh's perceptual feature pooling).
    pub fn pool(&self, features: Tensor<4>) -> Tensor<3> {
        self.pool_all(vec![features])
    }

    /// The features of every map (each `[B, C_i, h_i, w_i]`, any resolution)
    /// under each point, side by side, then its xyz: `[B, V, sum C_i + 3]`.
    pub fn pool_all(&self, maps: Vec<Tensor<4>>) -> Tensor<3> {
        let b = maps[0].dims()[0];
        let v = self.pixels.len();
        let mut parts: Vec<Tensor<3>> = maps.into_iter().map(|m| self.sample(m)).collect();
        parts.push(self.xyz.clone().expand([b, v, 3]));
        Tensor::cat(parts, 2)
    }

    /// The features `[B, C, h, w]` under each point: `[B, V, C]`, as one
    /// matrix product with the `[V, h w]` matrix of the bilinear taps (its
    /// backward is a product too: the four row gathers it replaces had a
    /// single-threaded scatter-add backward on the CPU backend that took
    /// most of a step once every ResNet stage was pooled).
    fn sample(&self, features: Tensor<4>) -> Tensor<3> {
        let [b, c, fh, fw] = features.dims();
        let device = features.device();
        let (v, hw) = (self.pixels.len(), fh * fw);
        // Feature-map coordinates of the pixel positions (align_corners = false).
        let (sx, sy) = (fw as f64 / self.width, fh as f64 / self.height);
        let mut taps = vec![0f32; v * hw];
        for (k, &(u, vv)) in self.pixels.iter().enumerate() {
            let (x, y) = ((u + 0.5) * sx - 0.5, (vv + 0.5) * sy - 0.5);
            let (x0, y0) = (x.floor(), y.floor());
            let (ax, ay) = (x - x0, y - y0);
            for (dx, dy, w) in
                [(0, 0, (1.0 - ax) * (1.0 - ay)), (1, 0, ax * (1.0 - ay)), (0, 1, (1.0 - ax) * ay), (1, 1, ax * ay)]
            {
                let (xi, yi) = (x0 as i64 + dx, y0 as i64 + dy);
                if xi >= 0 && yi >= 0 && xi < fw as i64 && yi < fh as i64 {
                    taps[k * hw + (yi * fw as i64 + xi) as usize] += w as f32;
                }
            }
        }
        let taps = Tensor::<2>::from_data(burn::tensor::TensorData::new(taps, [v, hw]), &device);
        // [B, C, h w] -> [h w, C B], the product [V, C B] -> [B, V, C].
        let cols = features.reshape([b, c, hw]).swap_dims(0, 2).reshape([hw, c * b]);
        taps.matmul(cols).reshape([v, c, b]).swap_dims(0, 2).swap_dims(1, 2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};
    use rdsr_formats::frame::six_cameras;

    /// A ramp feature map holding each pixel's own column and row gives
    /// back, at a vertex, the pixel position the renderer's pinhole gives it.
    #[test]
    fn pooling_samples_where_the_pinhole_projects() {
        let device = Device::flex();
        let cams = six_cameras(3.0, 50.0, 32, 32);
        let proj = FrontProjection::new(&cams[0]).unwrap();
        let pin = cams[0].pinhole();
        let (w, h) = (32usize, 32usize);
        let mut data = vec![0f32; 2 * w * h];
        for i in 0..h {
            for j in 0..w {
                data[i * w + j] = j as f32;
                data[w * h + i * w + j] = i as f32;
            }
        }
        let fm = Tensor::<4>::from_data(TensorData::new(data, [1, 2, h, w]), &device);
        let pts = [[0.1f32, 0.2, 0.3], [-0.4, 0.35, -0.2], [0.0, 0.0, 0.0], [0.5, -0.45, 0.1]];
        let flat: Vec<f32> = pts.iter().flatten().copied().collect();
        let verts = Tensor::<3>::from_data(TensorData::new(flat, [1, 4, 3]), &device);
        let pooled = VertexAlign::new(&pts, &proj, &device).pool(fm.clone()).into_data().try_to_vec::<f32>().unwrap();
        // The same values as grid sampling at the tensor projection.
        let grid = sample(fm, proj.grid(verts)).into_data().try_to_vec::<f32>().unwrap();
        for k in 0..4 {
            for c in 0..2 {
                assert!((grid[k * 2 + c] - pooled[k * 5 + c]).abs() < 1e-4, "{k} {c}");
            }
        }
        for (k, p) in pts.iter().enumerate() {
            let q = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            // The pinhole of formats, in camera space (camera at z = 3).
            let uv = pin.project(q - DVec3::new(0.0, 0.0, 3.0));
            let (u, v) = (pooled[k * 5] as f64, pooled[k * 5 + 1] as f64);
            assert!((u - uv.x).abs() < 1e-3 && (v - uv.y).abs() < 1e-3, "vertex {k}: {u},{v} vs {uv:?}");
            assert_eq!(&pooled[k * 5 + 2..k * 5 + 5], &p[..], "xyz appended");
            let (hu, hv) = proj.pixel(q);
            assert!((hu - uv.x).abs() < 1e-9 && (hv - uv.y).abs() < 1e-9);
        }
        assert!(FrontProjection::new(&cams[1]).is_err(), "the back camera is refused");
    }

    #[test]
    fn a_coarser_feature_map_covers_the_same_image() {
        // A 4x4 map of a constant per quadrant: the vertex in the top-left
        // quarter of the image reads the top-left quadrant's value.
        let device = Device::flex();
        let cams = six_cameras(3.0, 50.0, 128, 128);
        let proj = FrontProjection::new(&cams[0]).unwrap();
        let mut data = vec![0f32; 16];
        for i in 0..4 {
            for j in 0..4 {
                data[i * 4 + j] = (2 * (i / 2) + j / 2) as f32;
            }
        }
        let fm = Tensor::<4>::from_data(TensorData::new(data, [1, 1, 4, 4]), &device);
        // Top-left quadrant centre: x < 0, y > 0.
        let verts =
            Tensor::<3>::from_data(TensorData::new(vec![-0.35f32, 0.35, 0.0, 0.35, -0.35, 0.0], [1, 2, 3]), &device);
        let s = sample(fm.clone(), proj.grid(verts)).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(s, vec![0.0, 3.0]);
        let pts = [[-0.35f32, 0.35, 0.0], [0.35, -0.35, 0.0], [2.0, 0.0, 0.0]];
        let p = VertexAlign::new(&pts, &proj, &device).pool(fm).into_data().try_to_vec::<f32>().unwrap();
        assert_eq!((p[0], p[4], p[8]), (0.0, 3.0, 0.0), "outside the image: zero");
    }
}
