//! Gradients of the Burn renderer ops. The normal map and depth are tensor
//! ops over the kernels' barycentrics ([`shade`]): checked in f64 against
//! central finite differences, with respect to the vertices and to the
//! barycentrics. The kernels' own gradients are checked in f64 in npr's
//! tests; here the chain through the host ops is checked exactly: the
//! autodiff gradient of the whole front render equals the direct part
//! plus `bary_backward` of the barycentric part, and the silhouette op's
//! gradient equals `silhouette::backward`.

use burn::tensor::{DType, Device, Tensor, TensorData};
use rdsr_formats::frame::six_cameras;
use rdsr_npr::render::camera::PixelCamera;
use rdsr_npr::render::silhouette::{self, MeshBatch, SilhouetteConfig};
use rdsr_npr::render::zbuffer;
use rdsr_train::render::{shade, PixelFaces, Renderer};
use rdsr_train::template::Template;

/// A bumpy level-2 icosphere (162 vertices), two of them.
fn mesh() -> (Vec<f64>, Vec<[u32; 3]>, usize) {
    let t = Template::icosphere(2, 0.7);
    let mut v = Vec::new();
    for b in 0..2 {
        for p in &t.positions {
            let s = 1.0 + 0.15 * ((3.0 * p[0] + b as f32).sin() * (2.0 * p[1]).cos()) as f64;
            v.extend(p.iter().map(|&c| c as f64 * s));
        }
    }
    (v, t.faces.clone(), t.vertex_count())
}

fn corners(faces: &[[u32; 3]], device: &Device) -> [Tensor<1, burn::tensor::Int>; 3] {
    [0, 1, 2].map(|k| {
        let idx: Vec<i64> = faces.iter().map(|f| f[k] as i64).collect();
        Tensor::from_data(TensorData::new(idx, [faces.len()]), device)
    })
}

#[test]
fn shade_gradients_match_central_differences_in_f64() {
    let (v, faces, nv) = mesh();
    let cam = PixelCamera::from_camera(&six_cameras(3.0, 50.0, 24, 24)[0]);
    let frags = zbuffer::rasterize(MeshBatch { vertices: &v[..], batch: 2, faces: &faces }, &cam, 0.1).unwrap();
    let bary =
        zbuffer::barycentrics(MeshBatch { vertices: &v[..], batch: 2, faces: &faces }, &cam, &frags.face).unwrap();
    let device = Device::flex();
    let ad = device.clone().autodiff();
    let n_pix = 2 * 24 * 24;
    // Seeded upstream weights for the normal map and the depth.
    let gn: Vec<f64> = (0..n_pix * 3).map(|i| ((i * 7919) % 13) as f64 / 6.0 - 1.0).collect();
    let gd: Vec<f64> = (0..n_pix).map(|i| ((i * 104729) % 11) as f64 / 5.0 - 1.0).collect();
    let loss = |vv: &[f64], bb: &[f64], dev: &Device| -> (Tensor<1>, Tensor<3>, Tensor<2>) {
        let mut verts = Tensor::<3>::from_data(TensorData::new(vv.to_vec(), [2, nv, 3]), (dev, DType::F64));
        let mut bt = Tensor::<2>::from_data(TensorData::new(bb.to_vec(), [n_pix, 3]), (dev, DType::F64));
        if dev.is_autodiff() {
            verts = verts.require_grad();
            bt = bt.require_grad();
        }
        let px = PixelFaces::new(&frags.face, &faces, nv, 2, dev);
        let out = shade(verts.clone(), bt.clone(), &px, &corners(&faces, dev), &cam, (24, 24));
        let wn = Tensor::<4>::from_data(TensorData::new(gn.clone(), [2, 3, 24, 24]), (dev, DType::F64));
        let wd = Tensor::<4>::from_data(TensorData::new(gd.clone(), [2, 1, 24, 24]), (dev, DType::F64));
        ((out.normal * wn).sum() + (out.depth * wd).sum(), verts, bt)
    };
    let (l, verts, bt) = loss(&v, &bary, &ad);
    let grads = l.backward();
    let gv: Vec<f64> = verts.grad(&grads).unwrap().into_data().try_to_vec::<f64>().unwrap();
    let gb: Vec<f64> = bt.grad(&grads).unwrap().into_data().try_to_vec::<f64>().unwrap();
    let value = |vv: &[f64], bb: &[f64]| -> f64 { loss(vv, bb, &device).0.into_scalar::<f64>() };
    let h = 1e-6;
    let check = |analytic: &[f64], x: &[f64], f: &dyn Fn(&[f64]) -> f64, what: &str| {
        let mut xp = x.to_vec();
        let mut worst = 0.0f64;
        let mut scale = 0.0f64;
        let mut fd = vec![0.0; x.len()];
        for i in 0..x.len() {
            xp[i] = x[i] + h;
            let a = f(&xp);
            xp[i] = x[i] - h;
            let b = f(&xp);
            xp[i] = x[i];
            fd[i] = (a - b) / (2.0 * h);
            scale = scale.max(fd[i].abs());
        }
        for i in 0..x.len() {
            worst = worst.max((analytic[i] - fd[i]).abs() / scale);
        }
        println!("{what}: max error {worst:.2e} of the largest gradient {scale:.3}");
        assert!(scale > 0.0 && worst < 1e-3, "{what}: error {worst:.2e}");
    };
    check(&gv, &v, &|x| value(x, &bary), "normal map + depth wrt vertices");
    // Barycentrics: only those of seen pixels matter; check a strided subset for time.
    let seen: Vec<usize> = (0..n_pix).filter(|&p| frags.face[p] != u32::MAX).step_by(7).collect();
    assert!(seen.len() > 20);
    let sub: Vec<f64> = seen.iter().flat_map(|&p| bary[3 * p..3 * p + 3].to_vec()).collect();
    let sub_grad: Vec<f64> = seen.iter().flat_map(|&p| gb[3 * p..3 * p + 3].to_vec()).collect();
    let embed = |s: &[f64]| {
        let mut b = bary.clone();
        for (j, &p) in seen.iter().enumerate() {
            b[3 * p..3 * p + 3].copy_from_slice(&s[3 * j..3 * j + 3]);
        }
        b
    };
    check(&sub_grad, &sub, &|s| value(&v, &embed(s)), "normal map + depth wrt barycentrics");
}

#[test]
fn host_ops_chain_exactly() {
    let (v64, faces, nv) = mesh();
    let v: Vec<f32> = v64.iter().map(|&x| x as f32).collect();
    let cams = six_cameras(3.0, 50.0, 32, 32);
    let device = Device::flex().autodiff();
    // Silhouettes, both formulations: the op's gradient is silhouette::backward of the upstream weights.
    for cfg in [SilhouetteConfig::soft_union(3e-3, 1e-4), SilhouetteConfig::default()] {
        let r = Renderer::new(nv, faces.clone(), &cams, &cams[0], cfg, &device).unwrap();
        let verts = Tensor::<3>::from_data(TensorData::new(v.clone(), [2, nv, 3]), &device).require_grad();
        let sil = r.silhouettes(verts.clone()).unwrap();
        let g: Vec<f32> = (0..2 * 6 * 32 * 32).map(|i| ((i * 31) % 17) as f32 / 8.0 - 1.0).collect();
        let wt = Tensor::<4>::from_data(TensorData::new(g.clone(), [2, 6, 32, 32]), &device);
        let grads = (sil * wt).sum().backward();
        let got: Vec<f32> = verts.grad(&grads).unwrap().into_data().try_to_vec::<f32>().unwrap();
        let soft_cams: Vec<PixelCamera> = cams.iter().map(PixelCamera::from_camera).collect();
        let state =
            silhouette::forward(MeshBatch { vertices: &v[..], batch: 2, faces: &faces }, &soft_cams, &cfg).unwrap();
        let want = silhouette::backward(&state, &soft_cams, &cfg, &g).unwrap();
        let scale = want.iter().fold(0f32, |m, x| m.max(x.abs()));
        let err = got.iter().zip(&want).fold(0f32, |m, (a, b)| m.max((a - b).abs())) / scale;
        assert!(scale > 0.0 && err < 1e-5, "silhouette op gradient differs by {err:.2e} ({:?})", cfg.silhouette);
    }
    let r = Renderer::new(nv, faces.clone(), &cams, &cams[0], SilhouetteConfig::default(), &device).unwrap();
    let soft_cams: Vec<PixelCamera> = cams.iter().map(PixelCamera::from_camera).collect();

    // Front: autodiff of the whole render = direct part + bary_backward of the barycentric part.
    let verts = Tensor::<3>::from_data(TensorData::new(v.clone(), [2, nv, 3]), &device).require_grad();
    let front = r.front(verts.clone()).unwrap();
    let wn = Tensor::<4>::from_data(
        TensorData::new(
            (0..2 * 3 * 1024).map(|i| ((i * 13) % 7) as f32 / 3.0 - 1.0).collect::<Vec<f32>>(),
            [2, 3, 32, 32],
        ),
        &device,
    );
    let grads = ((front.normal * wn.clone()).sum() + front.depth.sum()).backward();
    let full: Vec<f32> = verts.grad(&grads).unwrap().into_data().try_to_vec::<f32>().unwrap();
    let cam = soft_cams[0];
    let frags = zbuffer::rasterize(MeshBatch { vertices: &v[..], batch: 2, faces: &faces }, &cam, 0.1).unwrap();
    let bary =
        zbuffer::barycentrics(MeshBatch { vertices: &v[..], batch: 2, faces: &faces }, &cam, &frags.face).unwrap();
    let verts2 = Tensor::<3>::from_data(TensorData::new(v.clone(), [2, nv, 3]), &device).require_grad();
    let bt = Tensor::<2>::from_data(TensorData::new(bary, [2 * 1024, 3]), &device).require_grad();
    let px = PixelFaces::new(&frags.face, &faces, nv, 2, &device);
    let out = shade(verts2.clone(), bt.clone(), &px, &corners(&faces, &device), &cam, (32, 32));
    let grads = ((out.normal * wn).sum() + out.depth.sum()).backward();
    let direct: Vec<f32> = verts2.grad(&grads).unwrap().into_data().try_to_vec::<f32>().unwrap();
    let gb: Vec<f32> = bt.grad(&grads).unwrap().into_data().try_to_vec::<f32>().unwrap();
    let via_bary =
        zbuffer::bary_backward(MeshBatch { vertices: &v[..], batch: 2, faces: &faces }, &cam, &frags.face, &gb)
            .unwrap();
    // Relative to the parts, not to their sum: in-plane motion leaves the
    // depth unchanged, so the direct and barycentric parts partly cancel and
    // their rounding (f32, summed in scatter order) is on their own scale.
    let scale = (0..full.len()).fold(0f32, |m, i| m.max(full[i].abs()).max(direct[i].abs() + via_bary[i].abs()));
    let err = (0..full.len()).fold(0f32, |m, i| m.max((full[i] - direct[i] - via_bary[i]).abs())) / scale;
    println!("front render chain: error {err:.2e} of the largest gradient or part {scale:.3}");
    assert!(scale > 0.0 && err < 1e-5, "front render gradient differs by {err:.2e}");
}
