//! rdsr-train: the Burn trainer of rdsr (DESIGN.md section 6):
//! streaming the WebDataset shards of a split ([`data`], [`batch`]) from a
//! folder, a URL or a pipe ([`location`]), the networks ([`nets`]) and
//! their losses ([`losses`], Eq. 1-14), one training loop for every network
//! ([`engine`]: its config, checkpoints and run folder), the tasks in Burn's
//! config / model / training / inference layout ([`tasks`]: SR-Net with its
//! validation metrics, and the mesh generator), the differentiable renderer
//! as Burn ops ([`render`], over [`hostop`]), the template sphere
//! ([`template`]) and its regularisers of a mesh file ([`mesh_terms`]),
//! host-side tensor helpers ([`host`]), `rdsr-train fit` ([`fit`]),
//! test-time refinement ([`refine`]), the benchmarks ([`bench`]) and the
//! plots ([`plot`]).

pub mod backend;
pub mod batch;
pub mod bench;
pub mod cli;
pub mod data;
pub mod engine;
pub mod fit;
pub mod host;
pub mod hostop;
pub mod location;
pub mod losses;
pub mod mesh_terms;
pub mod nets;
pub mod plot;
pub mod refine;
pub mod render;
pub mod tasks;
pub mod template;
