//! The mesh generator's networks ([`SdModel`]: SD-Net, DM-Net and the
//! confidence net) and their forward pass over the template ([`Context`]):
//! SD-Net deforms the template sphere, DM-Net adds detail along the normals
//! of the front-facing vertices. Training and inference share it.

use super::config::{SdConfig, CAMERA_DISTANCE};
use crate::nets::confidence::ConfidenceNet;
use crate::nets::pool::{self, FrontProjection};
use crate::nets::sdnet::SdNet;
use crate::nets::unet::UNet;
use crate::render::{vertex_normals, Renderer};
use crate::template::{Template, TemplateTensors};
use anyhow::Result;
use burn::module::Module;
use burn::tensor::activation::tanh;
use burn::tensor::{Device, Tensor, TensorData};

/// The trained networks: one module, one optimiser.
#[derive(Module, Debug)]
pub struct SdModel {
    pub sd: SdNet,
    pub dm: UNet,
    /// Present in the variants that use confidence maps.
    pub conf: Option<ConfidenceNet>,
}

impl SdModel {
    /// Fresh networks (seed the device first).
    pub fn new(cfg: &SdConfig, device: &Device) -> Self {
        let m = &cfg.model;
        Self {
            sd: SdNet::new(&m.sdnet, device),
            dm: UNet::with_channels(&m.dm, 2, 1, device),
            conf: cfg.loss.variant.uses_confidence().then(|| ConfidenceNet::new(&m.confidence, device)),
        }
    }
}

/// What the model predicts for a batch.
pub struct Prediction {
    /// SD-Net's mesh `[B, V, 3]` (before DM-Net).
    pub coarse: Tensor<3>,
    /// The final mesh `[B, V, 3]`.
    pub verts: Tensor<3>,
    /// DM-Net's displacement map `[B, 1, r, r]`.
    pub displacement: Tensor<4>,
    pub confidence: Option<Tensor<4>>,
}

/// The template, its topology, the front projection and the renderer on one device.
pub struct Context {
    pub template: Template,
    pub positions: Tensor<3>,
    pub topo: TemplateTensors,
    pub proj: FrontProjection,
    /// SD-Net's pooling at the template's vertices.
    pub align: pool::VertexAlign,
    pub renderer: Renderer,
    pub resolution: usize,
    pub displacement_scale: f64,
}

impl Context {
    pub fn new(cfg: &SdConfig, device: &Device) -> Result<Self> {
        let m = &cfg.model;
        let template = Template::icosphere(m.template_level, m.template_radius);
        let cams = cfg.cameras();
        let renderer =
            Renderer::new(template.vertex_count(), template.faces.clone(), &cams, &cams[0], cfg.render.soft(), device)?;
        let proj = FrontProjection::new(&cams[0])?;
        Ok(Self {
            positions: template.tensor(device),
            topo: template.topology(device),
            align: pool::VertexAlign::new(&template.positions, &proj, device),
            proj,
            template,
            renderer,
            resolution: m.resolution,
            displacement_scale: m.displacement_scale,
        })
    }

    /// The model's prediction from sketches and masks `[B, 1, r, r]`.
    pub fn predict(&self, model: &SdModel, sketch: Tensor<4>, mask: Tensor<4>) -> Prediction {
        let confidence = model.conf.as_ref().map(|c| c.forward(sketch.clone()));
        Prediction { confidence, ..self.predict_mesh(model, sketch, mask) }
    }

    /// [`Context::predict`] without the confidence maps (only the loss uses them).
    pub fn predict_mesh(&self, model: &SdModel, sketch: Tensor<4>, mask: Tensor<4>) -> Prediction {
        let [b, _, r, _] = sketch.dims();
        let device = sketch.device();
        let v = self.template.vertex_count();
        let blank = Tensor::zeros([b, 1, r, r], &device);
        let input = Tensor::cat(vec![sketch.clone(), mask.clone(), blank], 1);
        let template = self.positions.clone().expand([b, v, 3]);
        let coarse = template + model.sd.forward(input, &self.align, &self.topo.neighbours);
        // DM-Net: a displacement map, sampled under each front-facing vertex
        // of SD-Net's mesh and applied along its (detached) normal.
        let displacement =
            tanh(model.dm.logits(Tensor::cat(vec![sketch.clone(), mask], 1))).mul_scalar(self.displacement_scale);
        let normals = vertex_normals(coarse.clone(), &self.topo.corners).detach();
        let eye = Tensor::<1>::from_data(TensorData::new(vec![0.0f32, 0.0, CAMERA_DISTANCE as f32], [3]), &device)
            .reshape([1, 1, 3]);
        let facing = (normals.clone() * (eye - coarse.clone().detach())).sum_dim(2).greater_elem(0.0).float();
        let d = pool::sample(displacement.clone(), self.proj.grid(coarse.clone()));
        let verts = coarse.clone() + normals * (d * facing);
        Prediction { coarse, verts, displacement, confidence: None }
    }
}
