//! Parameter ids that do not change from run to run. Burn draws every
//! `ParamId` at random (`burn_std::id::IdGenerator`, from a thread-local
//! RNG that no seed reaches), and a checkpoint records them, so two
//! identical runs wrote different `model.bpk` and `optimizer.bpk`. The
//! model's parameters are numbered by their position in visiting order
//! right after `init` ([`number_params`]); a BatchNorm's running statistics
//! (`RunningState`) keep the id they were drawn, because Burn's
//! `RunningState::map` drops a mapper's id (and loading ignores the
//! record's), so `model.bpk` is written with every tensor's position as its
//! id ([`numbered_record`]). The positions count both kinds, so a
//! parameter's id in the file is its id in memory, which `optimizer.bpk`
//! keys its state by; that file's tensors are put in name order
//! ([`ordered_optimizer`]), as Burn writes them in a hash map's order.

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

/// Every tensor's record path (`a.b.c`, as Burn's records name them) and its position in visiting order.
#[derive(Default)]
struct Positions {
    path: Vec<String>,
    at: HashMap<String, u64>,
}

impl Positions {
    fn add(&mut self) {
        let n = self.at.len() as u64 + 1;
        self.at.insert(self.path.join("."), n);
    }
}

impl ModuleVisitor for Positions {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, _p: &Param<Tensor<D>>) {
        self.add();
    }
    fn visit_int<const D: usize>(&mut self, _p: &Param<Tensor<D, Int>>) {
        self.add();
    }
    fn visit_bool<const D: usize>(&mut self, _p: &Param<Tensor<D, Bool>>) {
        self.add();
    }
}

/// The burnpack bytes of `model`'s record, each tensor's id its position in
/// visiting order (what [`number_params`] gave the parameters).
pub fn numbered_record<M: Module>(model: M) -> Result<Vec<u8>> {
    let mut pos = Positions::default();
    model.visit(&mut pos);
    let bytes = model.into_record().into_bytes().map_err(|e| anyhow!("saving the model: {e}"))?;
    rewrite(bytes, |tensors| {
        for t in tensors {
            let id = pos.at.get(&t.name).ok_or_else(|| anyhow!("saving the model: no tensor {} in it", t.name))?;
            t.param_id = Some(*id);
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
