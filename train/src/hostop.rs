//! Differentiable operations whose forward and backward run on the host in
//! plain Rust over `&[f32]` (the differentiable mesh renderer's kernels), as
//! one Burn autodiff node: inputs are copied to the host, the op runs, its
//! outputs are copied back to the inputs' device, and on `backward()` the
//! upstream gradients make the same trip.
//!
//! Built on Burn's backend-extension mechanism (DESIGN.md section 9): the
//! `#[backend_extension]` trait [`HostOpBackend`] routes a [`Tensor`] to its
//! concrete backend (`Flex`, or `Cube` with the `wgpu`/`cuda` features) or to
//! `Autodiff<B, C>`, where a hand-written [`Backward`] step registers the
//! op's input gradients. Several outputs are packed into one flat tensor (an
//! autodiff node has one output) and cut apart again with ordinary,
//! differentiable `slice` + `reshape`, so each output carries gradient and an
//! output the loss does not use contributes zeros.
//!
//! ```ignore
//! struct Square; // y = x^2
//! impl HostOp for Square {
//!     type State = ();
//!     fn forward(&self, x: &[HostTensor]) -> (Vec<HostTensor>, ()) {
//!         (vec![x[0].map(|v| v * v)], ())
//!     }
//!     fn backward(&self, _: &(), x: &[HostTensor], g: &[HostTensor], _: &[bool]) -> Vec<Option<HostTensor>> {
//!         vec![Some(x[0].zip(&g[0], |x, g| 2.0 * x * g))]
//!     }
//! }
//! let y: Tensor<2> = hostop::apply(Square, vec![x.clone().into()]).get(0);
//! ```

use std::any::Any;
use std::fmt;
use std::sync::{Arc, Mutex};

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::CheckpointStrategy;
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, NodeGuard, Ops, OpsKind};
use burn::backend::tensor::FloatTensor;
use burn::backend::{
    backend_extension, Autodiff, Backend, BackendTensor, Dispatch, DispatchAutodiffContext, DispatchTensor,
    DispatchTensorKind, ExtensionType, FloatDType, TensorMetadata,
};
use burn::tensor::{read_sync, Tensor, TensorData};

/// A dense f32 tensor on the host: row-major `data` of `shape`.
#[derive(Debug, Clone, PartialEq)]
pub struct HostTensor {
    pub shape: Vec<usize>,
    pub data: Vec<f32>,
}

impl HostTensor {
    /// A tensor of `shape` from row-major `data`; panics when the sizes differ.
    pub fn new(shape: Vec<usize>, data: Vec<f32>) -> Self {
        assert_eq!(
            shape.iter().product::<usize>(),
            data.len(),
            "HostTensor: shape {shape:?} does not hold {} values",
            data.len()
        );
        Self { shape, data }
    }

    /// Zeros of `shape`.
    pub fn zeros(shape: Vec<usize>) -> Self {
        let n = shape.iter().product();
        Self { shape, data: vec![0.0; n] }
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Elementwise `f`, same shape.
    pub fn map(&self, f: impl Fn(f32) -> f32) -> Self {
        Self { shape: self.shape.clone(), data: self.data.iter().map(|&v| f(v)).collect() }
    }

    /// Elementwise `f` of two tensors of the same shape.
    pub fn zip(&self, other: &Self, f: impl Fn(f32, f32) -> f32) -> Self {
        assert_eq!(self.shape, other.shape, "HostTensor::zip: shapes differ");
        let data = self.data.iter().zip(&other.data).map(|(&a, &b)| f(a, b)).collect();
        Self { shape: self.shape.clone(), data }
    }
}

/// A differentiable op computed on the host.
///
/// `forward` maps the inputs to the outputs and whatever state `backward`
/// needs; `backward` maps the upstream gradients of *all* outputs (zeros for
/// outputs the loss does not use) to one entry per input: the gradient (same
/// shape as the input) or `None` for zero. `needs_grad[i]` is false for
/// constant inputs, whose entries are ignored, so their work can be skipped.
pub trait HostOp: Send + Sync + 'static {
    /// What `forward` keeps for `backward` (the inputs are kept anyway).
    type State: Send + Sync + 'static;

    fn forward(&self, inputs: &[HostTensor]) -> (Vec<HostTensor>, Self::State);

    fn backward(
        &self,
        state: &Self::State,
        inputs: &[HostTensor],
        grad_outputs: &[HostTensor],
        needs_grad: &[bool],
    ) -> Vec<Option<HostTensor>>;
}

/// The most inputs one op takes (autodiff steps have a fixed arity; see
/// [`track`]).
pub const MAX_INPUTS: usize = 8;

/// One input of [`apply`]: a float tensor of any rank.
pub struct HostInput(DispatchTensor);

impl<const D: usize> From<Tensor<D>> for HostInput {
    fn from(tensor: Tensor<D>) -> Self {
        HostInput(tensor.into_dispatch())
    }
}

impl<const D: usize> From<&Tensor<D>> for HostInput {
    fn from(tensor: &Tensor<D>) -> Self {
        HostInput(tensor.clone().into_dispatch())
    }
}

/// The outputs of [`apply`], taken by index with their rank.
pub struct HostOutputs {
    packed: Tensor<1>,
    shapes: Vec<Vec<usize>>,
    offsets: Vec<usize>,
}

impl HostOutputs {
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// The shape of output `i`.
    pub fn shape(&self, i: usize) -> &[usize] {
        &self.shapes[i]
    }

    /// Output `i` as a rank-`D` tensor; panics when its rank is not `D`.
    /// Differentiable: each call is a slice of the op's packed output.
    pub fn get<const D: usize>(&self, i: usize) -> Tensor<D> {
        let shape = &self.shapes[i];
        assert_eq!(shape.len(), D, "host op output {i} has shape {shape:?}, not rank {D}");
        let dims: [usize; D] = shape.as_slice().try_into().unwrap();
        let (start, end) = (self.offsets[i], self.offsets[i + 1]);
        let flat = if start == 0 && end == self.offsets[self.shapes.len()] {
            self.packed.clone()
        } else {
            self.packed.clone().slice(start..end)
        };
        flat.reshape(dims)
    }
}

/// Runs `op` on `inputs` (all on one device, at most [`MAX_INPUTS`]).
///
/// On an autodiff device, inputs that require grad receive the gradients
/// that `op.backward` returns, chained with the rest of the graph; other
/// inputs are constants. Without autodiff only `forward` runs.
pub fn apply<Op: HostOp>(op: Op, inputs: Vec<HostInput>) -> HostOutputs {
    assert!(!inputs.is_empty(), "a host op needs at least one input tensor");
    assert!(inputs.len() <= MAX_INPUTS, "a host op takes at most {MAX_INPUTS} inputs, got {}", inputs.len());
    let erased = Arc::new(Erased { op, shapes: Mutex::new(None) });
    let dyn_op: Arc<dyn ErasedHostOp> = erased.clone();
    let tensors = inputs.into_iter().map(|input| input.0).collect();
    let packed = <Dispatch as HostOpBackend>::host_op(HostInputs { tensors }, DynOp(dyn_op));
    let shapes = erased.shapes.lock().unwrap().take().expect("host op forward did not run");
    let mut offsets = vec![0];
    for shape in &shapes {
        offsets.push(offsets.last().unwrap() + shape.iter().product::<usize>());
    }
    HostOutputs { packed: Tensor::<1>::from_dispatch(packed), shapes, offsets }
}

// ---- type erasure -----------------------------------------------------------

/// A [`HostOp`] with its state type erased, so that one backend extension
/// and one backward step serve every op.
trait ErasedHostOp: Send + Sync {
    fn name(&self) -> &'static str;
    fn forward(&self, inputs: &[HostTensor]) -> (Vec<HostTensor>, Arc<dyn Any + Send + Sync>);
    fn backward(
        &self,
        state: &(dyn Any + Send + Sync),
        inputs: &[HostTensor],
        grad_outputs: &[HostTensor],
        needs_grad: &[bool],
    ) -> Vec<Option<HostTensor>>;
}

struct Erased<Op> {
    op: Op,
    /// The output shapes of the forward run, for [`apply`] to cut the packed
    /// output (the extension op itself returns a single tensor).
    shapes: Mutex<Option<Vec<Vec<usize>>>>,
}

impl<Op: HostOp> ErasedHostOp for Erased<Op> {
    fn name(&self) -> &'static str {
        std::any::type_name::<Op>()
    }

    fn forward(&self, inputs: &[HostTensor]) -> (Vec<HostTensor>, Arc<dyn Any + Send + Sync>) {
        let (outputs, state) = self.op.forward(inputs);
        *self.shapes.lock().unwrap() = Some(outputs.iter().map(|t| t.shape.clone()).collect());
        (outputs, Arc::new(state))
    }

    fn backward(
        &self,
        state: &(dyn Any + Send + Sync),
        inputs: &[HostTensor],
        grad_outputs: &[HostTensor],
        needs_grad: &[bool],
    ) -> Vec<Option<HostTensor>> {
        let state = state.downcast_ref::<Op::State>().expect("host op state type");
        self.op.backward(state, inputs, grad_outputs, needs_grad)
    }
}

/// The op handed through the extension trait (a plain argument there).
#[derive(Clone)]
struct DynOp(Arc<dyn ErasedHostOp>);

// ---- the backend extension --------------------------------------------------

/// The inputs of a host op: any number of float tensors. `#[derive(ExtensionType)]`
/// has no `Vec` fields, so the mapping across the dispatch boundary is
/// written out below.
struct HostInputs<B: Backend> {
    tensors: Vec<FloatTensor<B>>,
}

impl<B: Backend> ExtensionType<B> for HostInputs<B> {
    type Target = HostInputs<Dispatch>;

    fn map_to_dispatch<F>(self, map_kind: F, autodiff: DispatchAutodiffContext) -> Self::Target
    where
        F: Fn(BackendTensor<B>) -> DispatchTensorKind,
    {
        let tensors = self
            .tensors
            .into_iter()
            .map(|t| DispatchTensor { kind: map_kind(BackendTensor::Float(t)), autodiff })
            .collect();
        HostInputs { tensors }
    }

    fn map_from_dispatch<F>(target: Self::Target, unwrap_kind: F) -> Self
    where
        F: Fn(DispatchTensor) -> BackendTensor<B>,
    {
        let tensors = target.tensors.into_iter().map(|t| unwrap_kind(t).float()).collect();
        HostInputs { tensors }
    }

    fn routing_tensor(target: &Self::Target) -> Option<&DispatchTensor> {
        target.tensors.first()
    }

    fn routing_float_tensor(target: &Self::Target) -> Option<&DispatchTensor> {
        target.tensors.first()
    }

    fn autodiff_context(target: &Self::Target) -> DispatchAutodiffContext {
        target.tensors.iter().fold(DispatchAutodiffContext::Disabled, |ctx, t| ctx.merge(t.autodiff))
    }
}

/// Routes [`apply`] to the tensors' backend. The output is all outputs of
/// the op, flattened and concatenated.
#[backend_extension(Flex, Cube: cfg(any(feature = "wgpu", feature = "cuda")), Autodiff)]
trait HostOpBackend: Backend {
    fn host_op(#[extension_type] inputs: HostInputs<Self>, op: DynOp) -> FloatTensor<Self>;
}

impl HostOpBackend for burn::backend::Flex {
    fn host_op(inputs: HostInputs<Self>, op: DynOp) -> FloatTensor<Self> {
        forward::<Self>(&inputs.tensors, &*op.0).packed
    }
}

#[cfg(any(feature = "wgpu", feature = "cuda"))]
impl HostOpBackend for burn::backend::Cube {
    fn host_op(inputs: HostInputs<Self>, op: DynOp) -> FloatTensor<Self> {
        forward::<Self>(&inputs.tensors, &*op.0).packed
    }
}

impl<B: Backend, C: CheckpointStrategy> HostOpBackend for Autodiff<B, C> {
    fn host_op(inputs: HostInputs<Self>, op: DynOp) -> FloatTensor<Self> {
        let (primitives, guards): (Vec<_>, Vec<_>) = inputs.tensors.into_iter().map(|t| t.into_parts()).unzip();
        macro_rules! arity {
            ($($n:literal)*) => {
                match guards.len() {
                    $($n => track::<B, C, $n>(primitives, guards, op.0),)*
                    n => panic!("a host op takes at most {MAX_INPUTS} inputs, got {n}"),
                }
            };
        }
        arity!(1 2 3 4 5 6 7 8)
    }
}

/// Records the op as one autodiff node with `N` parents (Burn's [`Backward`]
/// has a compile-time arity).
fn track<B: Backend, C: CheckpointStrategy, const N: usize>(
    primitives: Vec<FloatTensor<B>>,
    guards: Vec<NodeGuard>,
    op: Arc<dyn ErasedHostOp>,
) -> FloatTensor<Autodiff<B, C>> {
    let guards: [NodeGuard; N] = guards.try_into().expect("host op arity");
    // Compute bound: never recomputed by checkpointing, the state is kept.
    let prep = <HostBackward as Backward<B, N>>::prepare::<C>(HostBackward, guards).compute_bound().stateful();
    let fwd = forward::<B>(&primitives, &*op);
    match prep {
        OpsKind::Tracked(prep) => {
            let state = HostState {
                op,
                saved: fwd.saved,
                inputs: Arc::new(fwd.inputs),
                input_dtypes: primitives.iter().map(|t| t.dtype().into()).collect(),
                output_shapes: fwd.output_shapes,
            };
            prep.finish(state, fwd.packed)
        }
        OpsKind::UnTracked(prep) => prep.finish(fwd.packed),
    }
}

struct Forward<B: Backend> {
    packed: FloatTensor<B>,
    inputs: Vec<HostTensor>,
    saved: Arc<dyn Any + Send + Sync>,
    output_shapes: Vec<Vec<usize>>,
}

/// Copies the inputs to the host, runs the op's forward and uploads its
/// outputs, concatenated, to the first input's device in its float dtype.
fn forward<B: Backend>(tensors: &[FloatTensor<B>], op: &dyn ErasedHostOp) -> Forward<B> {
    let device = tensors[0].device();
    let dtype: FloatDType = tensors[0].dtype().into();
    let inputs: Vec<HostTensor> = tensors.iter().map(|t| to_host::<B>(t.clone())).collect();
    let (outputs, saved) = op.forward(&inputs);
    let total: usize = outputs.iter().map(HostTensor::len).sum();
    let mut flat = Vec::with_capacity(total);
    for (i, out) in outputs.iter().enumerate() {
        assert_eq!(
            out.shape.iter().product::<usize>(),
            out.data.len(),
            "host op {}: output {i} of shape {:?} has {} values",
            op.name(),
            out.shape,
            out.data.len()
        );
        flat.extend_from_slice(&out.data);
    }
    let output_shapes = outputs.into_iter().map(|t| t.shape).collect();
    let packed = from_host::<B>(flat, vec![total], &device, dtype);
    Forward { packed, inputs, saved, output_shapes }
}

fn to_host<B: Backend>(tensor: FloatTensor<B>) -> HostTensor {
    let shape = tensor.shape().to_vec();
    let data = read_sync(B::float_into_data(tensor)).expect("host op: reading a tensor");
    let data = data.try_into_vec_as::<f32>().expect("host op: f32 data");
    HostTensor { shape, data }
}

fn from_host<B: Backend>(data: Vec<f32>, shape: Vec<usize>, device: &B::Device, dtype: FloatDType) -> FloatTensor<B> {
    let tensor = B::float_from_data(TensorData::new(data, shape), device);
    if dtype == FloatDType::F32 {
        tensor
    } else {
        B::float_cast(tensor, dtype)
    }
}

/// What the backward step keeps: the op, its state and the host copies of
/// its inputs.
#[derive(Clone)]
struct HostState {
    op: Arc<dyn ErasedHostOp>,
    saved: Arc<dyn Any + Send + Sync>,
    inputs: Arc<Vec<HostTensor>>,
    input_dtypes: Vec<FloatDType>,
    output_shapes: Vec<Vec<usize>>,
}

impl fmt::Debug for HostState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("HostState")
            .field("op", &self.op.name())
            .field("output_shapes", &self.output_shapes)
            .finish_non_exhaustive()
    }
}

#[derive(Debug)]
struct HostBackward;

impl<B: Backend, const N: usize> Backward<B, N> for HostBackward {
    type State = HostState;

    fn backward(self, ops: Ops<HostState, N>, grads: &mut Gradients, _: &mut Checkpointer) {
        let state = ops.state;
        let grad = grads.consume::<B>(&ops.node);
        let device = grad.device();
        let flat = to_host::<B>(grad).data;
        let mut offset = 0;
        let grad_outputs: Vec<HostTensor> = state
            .output_shapes
            .iter()
            .map(|shape| {
                let n: usize = shape.iter().product();
                offset += n;
                HostTensor { shape: shape.clone(), data: flat[offset - n..offset].to_vec() }
            })
            .collect();
        let needs_grad: Vec<bool> = ops.parents.iter().map(Option::is_some).collect();
        let grad_inputs = state.op.backward(&*state.saved, &state.inputs, &grad_outputs, &needs_grad);
        assert_eq!(
            grad_inputs.len(),
            N,
            "host op {}: backward returned {} gradients for {N} inputs",
            state.op.name(),
            grad_inputs.len()
        );
        for (i, (parent, grad)) in ops.parents.into_iter().zip(grad_inputs).enumerate() {
            let (Some(node), Some(grad)) = (parent, grad) else { continue };
            let input = &state.inputs[i];
            assert!(
                grad.shape == input.shape && grad.data.len() == input.data.len(),
                "host op {}: gradient {i} has shape {:?} ({} values), input {:?}",
                state.op.name(),
                grad.shape,
                grad.data.len(),
                input.shape
            );
            let grad = from_host::<B>(grad.data, grad.shape, &device, state.input_dtypes[i]);
            grads.register::<B>(node.id, grad);
        }
    }
}
