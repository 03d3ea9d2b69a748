//! The differentiable renderer as Burn operations (DESIGN.md section 6):
//! six-view silhouettes of predicted meshes (by default the antialiased
//! hard outline, or SoftRas' soft union: `rdsr_npr::render::silhouette`) and
//! their front normal map and depth, for meshes in the front camera's frame.
//! The pixel work runs in `rdsr_npr::render::{silhouette, zbuffer}` on the host
//! ([`crate::hostop`]); the vertex normals and their interpolation are
//! ordinary tensor ops, so gradients reach the positions through the
//! normals and the barycentrics (not through which face a pixel sees).

use crate::hostop::{self, HostOp, HostTensor};
use anyhow::{bail, Result};
use burn::tensor::{Device, IndexingUpdateOp, Int, Tensor, TensorData};
use rdsr_formats::Camera;
use rdsr_npr::render::camera::PixelCamera;
use rdsr_npr::render::silhouette::{self, MeshBatch, SilhouetteConfig, SilhouetteState};
use rdsr_npr::render::zbuffer;
use std::sync::Arc;

/// The front render of a batch: `normal` `[B, 3, H, W]` as `(n + 1) / 2` of
/// the camera-space shading normal (0 on background, as `normal.png`),
/// `depth` `[B, 1, H, W]` the camera-space distance along -z (0 on
/// background), `mask` `[B, 1, H, W]` (1 where a face is seen, no gradient).
#[derive(Clone)]
pub struct FrontRender {
    pub normal: Tensor<4>,
    pub depth: Tensor<4>,
    pub mask: Tensor<4>,
}

/// A mesh template's faces with the cameras it is rendered by.
pub struct Renderer {
    faces: Arc<Vec<[u32; 3]>>,
    corners: [Tensor<1, Int>; 3],
    views: Arc<Vec<PixelCamera>>,
    front: PixelCamera,
    cfg: SilhouetteConfig,
    vertices: usize,
}

/// The renderers' pixel camera for a camera of `formats`, mesh frame = world.
pub fn pixel_camera(cam: &Camera) -> PixelCamera {
    PixelCamera::from_camera(cam)
}

impl Renderer {
    /// A renderer for meshes of `vertices` vertices with these `faces`, seen
    /// by `views` (the soft silhouettes) and `front` (normal map and depth).
    pub fn new(
        vertices: usize,
        faces: Vec<[u32; 3]>,
        views: &[Camera],
        front: &Camera,
        cfg: SilhouetteConfig,
        device: &Device,
    ) -> Result<Self> {
        if let Some((f, i)) =
            faces.iter().enumerate().find_map(|(f, t)| t.iter().find(|&&i| i as usize >= vertices).map(|&i| (f, i)))
        {
            bail!("face {f} refers to vertex {i}, but the template has {vertices}");
        }
        if views.is_empty() || views.iter().any(|c| (c.width, c.height) != (views[0].width, views[0].height)) {
            bail!("the silhouette cameras must share one image size");
        }
        cfg.validate()?;
        for (i, c) in views.iter().chain([front]).enumerate() {
            c.validate().map_err(|e| anyhow::anyhow!("camera {i}: {e}"))?;
        }
        let corner = |k: usize| {
            let idx: Vec<i64> = faces.iter().map(|f| f[k] as i64).collect();
            Tensor::<1, Int>::from_data(TensorData::new(idx, [faces.len()]), device)
        };
        Ok(Self {
            corners: [corner(0), corner(1), corner(2)],
            faces: Arc::new(faces),
            views: Arc::new(views.iter().map(pixel_camera).collect()),
            front: pixel_camera(front),
            cfg,
            vertices,
        })
    }

    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    pub fn config(&self) -> &SilhouetteConfig {
        &self.cfg
    }

    fn check(&self, verts: &Tensor<3>) -> Result<usize> {
        let [b, v, d] = verts.dims();
        if v != self.vertices || d != 3 || b == 0 {
            bail!("vertices have shape [{b}, {v}, {d}], the renderer expects [B, {}, 3]", self.vertices);
        }
        Ok(b)
    }

    /// Silhouettes `[B, K, H, W]` of `verts` `[B, V, 3]` in the K views.
    pub fn silhouettes(&self, verts: Tensor<3>) -> Result<Tensor<4>> {
        self.check(&verts)?;
        let op = SilhouetteOp { faces: self.faces.clone(), cameras: self.views.clone(), cfg: self.cfg };
        Ok(hostop::apply(op, vec![verts.into()]).get::<4>(0))
    }

    /// Hard silhouettes (z-buffer coverage, no gradient) of host vertices
    /// `[B * V * 3]` in the K views: `[B, K, H, W]` row-major, true = covered.
    pub fn hard_silhouettes(&self, verts: &[f32], batch: usize) -> Result<Vec<bool>> {
        let (w, h) = (self.views[0].width, self.views[0].height);
        let mut out = vec![false; batch * self.views.len() * w * h];
        for (k, cam) in self.views.iter().enumerate() {
            let frags =
                zbuffer::rasterize(MeshBatch { vertices: verts, batch, faces: &self.faces }, cam, self.cfg.near)?;
            for b in 0..batch {
                let dst = &mut out[(b * self.views.len() + k) * w * h..][..w * h];
                for (o, &f) in dst.iter_mut().zip(&frags.face[b * w * h..(b + 1) * w * h]) {
                    *o = f != u32::MAX;
                }
            }
        }
        Ok(out)
    }

    /// The front normal map, depth and mask of `verts` `[B, V, 3]`.
    pub fn front(&self, verts: Tensor<3>) -> Result<FrontRender> {
        let b = self.check(&verts)?;
        let device = verts.device();
        let (w, h) = (self.front.width, self.front.height);
        let host = crate::host::to_host(verts.clone())?;
        let frags = zbuffer::rasterize(
            MeshBatch { vertices: &host, batch: b, faces: &self.faces },
            &self.front,
            self.cfg.near,
        )?;
        let face_ids = Arc::new(frags.face.clone());
        let bary = hostop::apply(
            BaryOp { faces: self.faces.clone(), camera: self.front, face: face_ids.clone() },
            vec![verts.clone().into()],
        )
        .get::<4>(0)
        .reshape([b * h * w, 3]);
        let pixels = PixelFaces::new(&face_ids, &self.faces, self.vertices, b, &device);
        Ok(shade(verts, bary, &pixels, &self.corners, &self.front, (w, h)))
    }
}

/// Which vertices each pixel interpolates: per corner k, the index of the
/// corner's vertex in the flattened batch `[B * V]` (0 on background), and
/// the mask `[B * H * W, 1]` (no gradient).
pub struct PixelFaces {
    pub corner: [Tensor<1, Int>; 3],
    pub mask: Tensor<2>,
}

impl PixelFaces {
    /// From the face per pixel of a visibility buffer (`u32::MAX`: background).
    pub fn new(face: &[u32], faces: &[[u32; 3]], vertices: usize, batch: usize, device: &Device) -> Self {
        let n = face.len();
        let per_image = n / batch.max(1);
        let mut idx = [vec![0i64; n], vec![0i64; n], vec![0i64; n]];
        let mut mask = vec![0f32; n];
        for (p, &f) in face.iter().enumerate() {
            if f != u32::MAX {
                for k in 0..3 {
                    idx[k][p] = ((p / per_image) * vertices + faces[f as usize][k] as usize) as i64;
                }
                mask[p] = 1.0;
            }
        }
        Self {
            corner: idx.map(|v| Tensor::<1, Int>::from_data(TensorData::new(v, [n]), device)),
            mask: Tensor::<2>::from_data(TensorData::new(mask, [n, 1]), device),
        }
    }
}

/// The normal map and depth from the barycentrics `[B * H * W, 3]` of the
/// visible faces: vertex normals of `verts` `[B, V, 3]` interpolated and
/// normalised, rotated into the camera, encoded `(n + 1) / 2`; depth
/// `-(R v + t)_z` interpolated. Plain tensor ops (any float type), so both
/// inputs get gradients.
pub fn shade(
    verts: Tensor<3>,
    bary: Tensor<2>,
    pixels: &PixelFaces,
    corners: &[Tensor<1, Int>; 3],
    camera: &PixelCamera,
    (w, h): (usize, usize),
) -> FrontRender {
    let [b, nv, _] = verts.dims();
    let device = verts.device();
    let n_pix = b * h * w;
    let dtype = verts.dtype();
    let constant = |v: Vec<f64>, shape: [usize; 2]| Tensor::<2>::from_data(TensorData::new(v, shape), (&device, dtype));
    let normals = vertex_normals(verts.clone(), corners).reshape([b * nv, 3]);
    let lambda = |k: usize| bary.clone().slice([0..n_pix, k..k + 1]);
    let mut n = normals.clone().select(0, pixels.corner[0].clone()) * lambda(0);
    for k in 1..3 {
        n = n + normals.clone().select(0, pixels.corner[k].clone()) * lambda(k);
    }
    let n = n.clone() / (n.clone() * n).sum_dim(1).add_scalar(1e-20).sqrt();
    // Camera space: n_cam = R n; as rows, n R^T.
    let r = camera.rotation;
    let rt = constant((0..3).flat_map(|i| (0..3).map(move |j| r[j][i])).collect(), [3, 3]);
    let mask = pixels.mask.clone().cast(dtype);
    let normal =
        (n.matmul(rt).add_scalar(1.0).mul_scalar(0.5) * mask.clone()).reshape([b, h, w, 3]).permute([0, 3, 1, 2]);
    // Depth along -z: w = -(R v + t)_z per vertex, interpolated.
    let rz = constant(r[2].iter().map(|&v| -v).collect(), [3, 1]);
    let wv = verts.reshape([b * nv, 3]).matmul(rz).sub_scalar(camera.translation[2]);
    let mut depth = wv.clone().select(0, pixels.corner[0].clone()) * lambda(0);
    for k in 1..3 {
        depth = depth + wv.clone().select(0, pixels.corner[k].clone()) * lambda(k);
    }
    let depth = (depth * mask.clone()).reshape([b, 1, h, w]);
    FrontRender { normal, depth, mask: mask.reshape([b, 1, h, w]) }
}

/// Angle-weighted unit vertex normals `[B, V, 3]` of `verts` `[B, V, 3]`
/// (Thuermer and Wuethrich 1998, as the dataset's level meshes store them),
/// from differentiable tensor ops; `corners[k]` holds corner k of every face.
pub fn vertex_normals(verts: Tensor<3>, corners: &[Tensor<1, Int>; 3]) -> Tensor<3> {
    let p = corners.clone().map(|c| verts.clone().select(1, c));
    let e01 = p[1].clone() - p[0].clone();
    let e02 = p[2].clone() - p[0].clone();
    let e12 = p[2].clone() - p[1].clone();
    let cross = e01.clone().cross(e02.clone(), 2);
    // The small constant keeps sqrt's gradient finite on degenerate faces.
    let len = (cross.clone() * cross.clone()).sum_dim(2).add_scalar(1e-24).sqrt();
    let unit = cross / len.clone();
    let dot = |a: &Tensor<3>, b: &Tensor<3>| (a.clone() * b.clone()).sum_dim(2);
    // Corner angles atan2(|e x e'|, e . e'): stable where acos is not.
    let angles = [len.clone().atan2(dot(&e01, &e02)), len.clone().atan2(-dot(&e01, &e12)), len.atan2(dot(&e02, &e12))];
    let mut sum = verts.zeros_like();
    for (k, a) in angles.into_iter().enumerate() {
        sum = sum.select_assign(1, corners[k].clone(), unit.clone() * a, IndexingUpdateOp::Add);
    }
    sum.clone() / (sum.clone() * sum).sum_dim(2).add_scalar(1e-20).sqrt()
}

/// The silhouettes as a host op: vertices `[B, V, 3]` -> `[B, K, H, W]`.
struct SilhouetteOp {
    faces: Arc<Vec<[u32; 3]>>,
    cameras: Arc<Vec<PixelCamera>>,
    cfg: SilhouetteConfig,
}

impl HostOp for SilhouetteOp {
    type State = SilhouetteState<f32>;

    fn forward(&self, inputs: &[HostTensor]) -> (Vec<HostTensor>, Self::State) {
        let b = inputs[0].shape[0];
        let mesh = MeshBatch { vertices: &inputs[0].data, batch: b, faces: &self.faces };
        // The renderer checked shapes, indices and cameras: nothing here can fail.
        let state = silhouette::forward(mesh, &self.cameras, &self.cfg).expect("soft silhouette inputs were checked");
        let shape = vec![b, state.views, state.height, state.width];
        (vec![HostTensor::new(shape, state.silhouettes.clone())], state)
    }

    fn backward(
        &self,
        state: &Self::State,
        inputs: &[HostTensor],
        grads: &[HostTensor],
        needs: &[bool],
    ) -> Vec<Option<HostTensor>> {
        if !needs[0] {
            return vec![None];
        }
        let g = silhouette::backward(state, &self.cameras, &self.cfg, &grads[0].data)
            .expect("gradient of the forward's shape");
        vec![Some(HostTensor::new(inputs[0].shape.clone(), g))]
    }
}

/// Barycentrics of fixed faces as a host op: vertices `[B, V, 3]` -> `[B, H, W, 3]`.
struct BaryOp {
    faces: Arc<Vec<[u32; 3]>>,
    camera: PixelCamera,
    face: Arc<Vec<u32>>,
}

impl HostOp for BaryOp {
    type State = ();

    fn forward(&self, inputs: &[HostTensor]) -> (Vec<HostTensor>, ()) {
        let b = inputs[0].shape[0];
        let mesh = MeshBatch { vertices: &inputs[0].data, batch: b, faces: &self.faces };
        let bary = zbuffer::barycentrics(mesh, &self.camera, &self.face).expect("barycentric inputs were checked");
        (vec![HostTensor::new(vec![b, self.camera.height, self.camera.width, 3], bary)], ())
    }

    fn backward(&self, _: &(), inputs: &[HostTensor], grads: &[HostTensor], needs: &[bool]) -> Vec<Option<HostTensor>> {
        if !needs[0] {
            return vec![None];
        }
        let b = inputs[0].shape[0];
        let mesh = MeshBatch { vertices: &inputs[0].data, batch: b, faces: &self.faces };
        let g = zbuffer::bary_backward(mesh, &self.camera, &self.face, &grads[0].data)
            .expect("gradient of the forward's shape");
        vec![Some(HostTensor::new(inputs[0].shape.clone(), g))]
    }
}
