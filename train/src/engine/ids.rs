//! Parameter ids that do not change from run to run. Burn draws every
//! `ParamId` at random (`burn_std::id::IdGenerator`, from a thread-local
//! RNG that no seed reaches), and a checkpoint records them, so two
//! identical runs wrote different `model.bpk` and `optimizer.bpk`. The
//! model's parameters are numbered by their position in visiting order
//! right after `init` ([`number_params`]). A BatchNorm's running statistics
//! (`RunningState`) keep the id they were drawn, because Burn's
//! `RunningState::map` drops a mapper's id (and loading ignores the
//! record's), so `model.bpk` is written with their position as their id
//! ([`numbered_record`]). The trained parameters keep their own id there:
//! it is the key of their state in `optimizer.bpk` (a run resumed from a
//! checkpoint of an earlier version has Burn's random ones), whose tensors
//! are put in name order ([`ordered_optimizer`]), as Burn writes them in a
//! hash map's order.

use anyhow::{anyhow, Result};
use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::tensor::{Bool, Int, Tensor};
use std::collections::HashMap;

/// Numbers every tensor of a module (parameters and running statistics) 1, 2, ... in visiting order.
struct Number(u64);

impl Number {
    fn next<T: burn::module::Parameter>(&mut self, p: Param<T>) -> Param<T> {
        self.0 += 1;
        let (_, value, mapper) = p.consume();
        Param::from_mapped_value(ParamId::from(self.0), value, mapper)
    }
}

impl ModuleMapper for Number {
    fn map_float<const D: usize>(&mut self, p: Param<Tensor<D>>) -> Param<Tensor<D>> {
        self.next(p)
    }
    fn map_int<const D: usize>(&mut self, p: Param<Tensor<D, Int>>) -> Param<Tensor<D, Int>> {
        self.next(p)
    }
    fn map_bool<const D: usize>(&mut self, p: Param<Tensor<D, Bool>>) -> Param<Tensor<D, Bool>> {
        self.next(p)
    }
}

/// The module with its parameters' ids their positions in visiting order.
pub fn number_params<M: Module>(m: M) -> M {
    m.map(&mut Number(0))
}

/// The record path (`a.b.c`, as Burn's records name them) of every tensor
/// that takes no gradient (the running statistics), with its position in
/// visiting order (the one [`number_params`] counts).
#[derive(Default)]
struct Positions {
    path: Vec<String>,
    seen: u64,
    untrained: HashMap<String, u64>,
}

impl Positions {
    fn add(&mut self, trained: bool) {
        self.seen += 1;
        if !trained {
            self.untrained.insert(self.path.join("."), self.seen);
        }
    }
}

impl ModuleVisitor for Positions {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        self.add(p.val().is_require_grad());
    }
    fn visit_int<const D: usize>(&mut self, _p: &Param<Tensor<D, Int>>) {
        self.add(false);
    }
    fn visit_bool<const D: usize>(&mut self, _p: &Param<Tensor<D, Bool>>) {
        self.add(false);
    }
}

/// The burnpack bytes of the record of the training model `model` (on the
/// autodiff device, so that its trained parameters are the ones that take
/// a gradient), taken of `model.valid()`: the trained parameters keep their
/// ids, every other tensor's id is its position in visiting order.
pub fn numbered_record<M: Module>(model: &M) -> Result<Vec<u8>> {
    let mut pos = Positions::default();
    model.visit(&mut pos);
    let bytes = model.valid().into_record().into_bytes().map_err(|e| anyhow!("saving the model: {e}"))?;
    rewrite(bytes, |tensors| {
        for t in tensors {
            if let Some(&id) = pos.untrained.get(&t.name) {
                t.param_id = Some(id);
            }
        }
        Ok(())
    })
}

/// The burnpack bytes of an optimiser's state with its tensors in name
/// order: Burn writes them in the order of a hash map keyed by parameter
/// id, which differs from process to process.
pub fn ordered_optimizer(optim: &burn::optim::ModuleOptimizer) -> Result<Vec<u8>> {
    let bytes = optim.into_bytes().map_err(|e| anyhow!("saving the optimiser: {e}"))?;
    rewrite(bytes, |tensors| {
        tensors.sort_by(|a, b| a.name.cmp(&b.name));
        Ok(())
    })
}

/// A burnpack buffer with its tensors changed by `f`, its metadata and scalars kept.
fn rewrite(bytes: burn::tensor::Bytes, f: impl FnOnce(&mut Vec<burn_pack::Tensor>) -> Result<()>) -> Result<Vec<u8>> {
    let err = |e: burn_pack::Error| anyhow!("writing a checkpoint: {e}");
    let reader = burn_pack::Reader::from_bytes(bytes).map_err(err)?;
    let (metadata, scalars) = (reader.metadata().clone(), reader.scalars().clone());
    let mut tensors = reader.into_tensors().map_err(err)?;
    f(&mut tensors)?;
    let mut writer = burn_pack::Writer::new(tensors);
    for (k, v) in &scalars {
        writer = writer.with_scalar(k, *v);
    }
    for (k, v) in &metadata {
        writer = writer.with_metadata(k, v);
    }
    Ok(writer.into_bytes().map_err(err)?.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nets::unet::{SrModelConfig, SrNet, UNetConfig};
    use burn::tensor::Device;

    fn net(device: &Device) -> SrNet {
        let unet = UNetConfig { encoder_widths: vec![2, 2, 2], decoder_widths: vec![2, 2], batch_norm_momentum: 0.1 };
        SrNet::new(&SrModelConfig { resolution: 8, unet }, device)
    }

    /// Every tensor's path, in visiting order, with its id in memory.
    struct Live(Vec<String>, Vec<(String, u64)>);
    impl ModuleVisitor for Live {
        fn enter_module(&mut self, name: &str, _container: &str) {
            self.0.push(name.to_string());
        }
        fn exit_module(&mut self, _name: &str, _container: &str) {
            self.0.pop();
        }
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.1.push((self.0.join("."), p.id.val()));
        }
    }

    fn live(m: &SrNet) -> Vec<(String, u64)> {
        let mut v = Live(Vec::new(), Vec::new());
        m.visit(&mut v);
        v.1
    }

    /// Every tensor's name and id in a burnpack buffer.
    fn written(bytes: Vec<u8>) -> HashMap<String, u64> {
        let r = burn_pack::Reader::from_bytes(burn::tensor::Bytes::from_bytes_vec(bytes)).unwrap();
        r.into_tensors().unwrap().into_iter().map(|t| (t.name.clone(), t.param_id.unwrap())).collect()
    }

    #[test]
    fn trained_parameters_keep_their_ids_and_the_rest_get_positions() {
        let device = Device::flex().autodiff();
        // Burn's random ids, as a checkpoint of an earlier version has them:
        // they key the optimiser's state, so the file must keep them.
        let model = net(&device);
        let file = written(numbered_record(&model).unwrap());
        let mem = live(&model);
        assert_eq!(file.len(), mem.len());
        let mut running = 0;
        for (k, (name, id)) in mem.iter().enumerate() {
            if name.ends_with("running_mean") || name.ends_with("running_var") {
                assert_eq!(file[name], k as u64 + 1, "{name}: its position");
                running += 1;
            } else {
                assert_eq!(file[name], *id, "{name}: its own id");
            }
        }
        assert!(running > 0);
        // After number_params every id is a position, in memory and in the file.
        let numbered = number_params(net(&device));
        let file = written(numbered_record(&numbered).unwrap());
        for (k, (name, id)) in live(&numbered).iter().enumerate() {
            assert_eq!(file[name], k as u64 + 1, "{name}");
            if !(name.ends_with("running_mean") || name.ends_with("running_var")) {
                assert_eq!(*id, k as u64 + 1, "{name}");
            }
        }
    }
}
