//! Sketch to mesh for rdsr: any drawing brought into the dataset's form
//! ([`sketch_input`]), one reconstruction path for every method
//! ([`reconstruct`]: the Poisson inflation baseline [`inflate`], the
//! template sphere, the learned model [`learned`]), test-time refinement
//! of any of them ([`refine`]), the evaluation of a
//! split ([`eval`], [`report`]) over depth maps and silhouettes
//! ([`views`]; the metrics are `rdsr_formats::measure`'s), shaded pictures
//! ([`shading`]) and previews ([`preview`]), and the command-line front
//! ends of `rdsr-infer` and `rdsr-eval` ([`cli`]).

pub mod cli;
pub mod eval;
pub mod front;
pub mod glb;
pub mod inflate;
pub mod learned;
pub mod load;
pub mod mesh_out;
pub mod outline;
pub mod preview;
pub mod reconstruct;
pub mod refine;
pub mod report;
pub mod serve;
pub mod shading;
pub mod sketch_input;
pub mod views;
