//! Host ops as Burn autodiff nodes: gradients through `hostop::apply` equal
//! Burn's own autodiff of the same formula, or the hand-derived ones.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use burn::tensor::{Device, Tensor, TensorData};
use rdsr_train::hostop::{self, HostOp, HostTensor};

/// Deterministic values in [lo, hi).
fn random(n: usize, seed: u64, lo: f32, hi: f32) -> Vec<f32> {
    let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((s >> 40) as f32 / (1u64 << 24) as f32)
        })
        .collect()
}

fn tensor<const D: usize>(shape: [usize; D], data: Vec<f32>, device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(data, shape), device)
}

fn values<const D: usize>(t: &Tensor<D>) -> Vec<f32> {
    t.to_data().try_into_vec_as::<f32>().unwrap()
}

fn assert_close(got: &[f32], want: &[f32], tol: f32, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= tol * (1.0 + w.abs()), "{what}[{i}]: got {g}, want {w} (tol {tol})");
    }
}

/// y = c x^2, elementwise; dy/dx = 2 c x.
struct SquareScale {
    c: f32,
    backward_calls: Arc<AtomicUsize>,
}

impl SquareScale {
    fn new(c: f32) -> Self {
        Self { c, backward_calls: Arc::default() }
    }
}

impl HostOp for SquareScale {
    type State = ();

    fn forward(&self, inputs: &[HostTensor]) -> (Vec<HostTensor>, ()) {
        (vec![inputs[0].map(|x| self.c * x * x)], ())
    }

    fn backward(
        &self,
        _: &(),
        inputs: &[HostTensor],
        grad_outputs: &[HostTensor],
        _: &[bool],
    ) -> Vec<Option<HostTensor>> {
        self.backward_calls.fetch_add(1, Ordering::SeqCst);
        vec![Some(inputs[0].zip(&grad_outputs[0], |x, g| 2.0 * self.c * x * g))]
    }
}

/// out1 = a * b (elementwise, shape of a), out2 = sum(a) in each of `n2`
/// values. Records the `needs_grad` it was given.
struct ProdSum {
    n2: usize,
    needs_grad: Arc<Mutex<Vec<bool>>>,
}

impl ProdSum {
    fn new(n2: usize) -> Self {
        Self { n2, needs_grad: Arc::default() }
    }
}

impl HostOp for ProdSum {
    /// sum(a), kept to show state passing.
    type State = f32;

    fn forward(&self, inputs: &[HostTensor]) -> (Vec<HostTensor>, f32) {
        let (a, b) = (&inputs[0], &inputs[1]);
        let sum: f32 = a.data.iter().sum();
        let out2 = HostTensor::new(vec![self.n2], vec![sum; self.n2]);
        (vec![a.zip(b, |a, b| a * b), out2], sum)
    }

    fn backward(
        &self,
        sum: &f32,
        inputs: &[HostTensor],
        grad_outputs: &[HostTensor],
        needs_grad: &[bool],
    ) -> Vec<Option<HostTensor>> {
        assert_eq!(*sum, inputs[0].data.iter().sum::<f32>());
        *self.needs_grad.lock().unwrap() = needs_grad.to_vec();
        let (a, b) = (&inputs[0], &inputs[1]);
        let (g1, g2) = (&grad_outputs[0], &grad_outputs[1]);
        let g2_sum: f32 = g2.data.iter().sum();
        let ga = needs_grad[0].then(|| b.zip(g1, |b, g| b * g + g2_sum));
        let gb = needs_grad[1].then(|| a.zip(g1, |a, g| a * g));
        vec![ga, gb]
    }
}

#[test]
fn square_scale_matches_burn_autodiff() {
    let device = Device::flex().autodiff();
    let (shape, c) = ([3, 4, 5], 0.7);
    let n = 60;
    let x_data = random(n, 1, -2.0, 2.0);
    let w = tensor(shape, random(n, 2, -1.0, 1.0), &device);

    let x = tensor(shape, x_data.clone(), &device).require_grad();
    let y: Tensor<3> = hostop::apply(SquareScale::new(c), vec![x.clone().into()]).get(0);
    assert!(y.is_tracked());
    let grads = (y.clone() * w.clone()).sum().backward();
    let gx = values(&x.grad(&grads).unwrap());

    let x_ref = tensor(shape, x_data.clone(), &device).require_grad();
    let y_ref = x_ref.clone().powf_scalar(2.0) * c;
    let grads_ref = (y_ref.clone() * w.clone()).sum().backward();
    let gx_ref = values(&x_ref.grad(&grads_ref).unwrap());

    assert_close(&values(&y), &values(&y_ref), 1e-6, "y");
    assert_close(&gx, &gx_ref, 1e-6, "dL/dx");
    // and the closed form 2 c x w
    let w_data = values(&w);
    let want: Vec<f32> = x_data.iter().zip(&w_data).map(|(x, w)| 2.0 * c * x * w).collect();
    assert_close(&gx, &want, 1e-6, "2cxw");
}

#[test]
fn two_inputs_two_outputs_with_a_constant() {
    let device = Device::flex().autodiff();
    let (a_data, b_data) = (random(6, 3, -1.0, 1.0), random(6, 4, -1.0, 1.0));
    let (w1_data, w2_data) = (random(6, 5, -1.0, 1.0), random(4, 6, -1.0, 1.0));
    let w1 = tensor([2, 3], w1_data.clone(), &device);
    let w2 = tensor([4], w2_data.clone(), &device);
    let w2_sum: f32 = w2_data.iter().sum();

    // a requires grad, b is a constant.
    let a = tensor([2, 3], a_data.clone(), &device).require_grad();
    let b = tensor([2, 3], b_data.clone(), &device);
    let op = ProdSum::new(4);
    let seen = op.needs_grad.clone();
    let out = hostop::apply(op, vec![(&a).into(), (&b).into()]);
    assert_eq!((out.len(), out.shape(0), out.shape(1)), (2, &[2, 3][..], &[4][..]));
    let (out1, out2): (Tensor<2>, Tensor<1>) = (out.get(0), out.get(1));
    let ab: Vec<f32> = a_data.iter().zip(&b_data).map(|(a, b)| a * b).collect();
    assert_close(&values(&out1), &ab, 1e-6, "out1");
    assert_close(&values(&out2), &[a_data.iter().sum::<f32>(); 4], 1e-6, "out2");

    let loss = (out1 * w1.clone()).sum() + (out2 * w2.clone()).sum();
    let grads = loss.backward();
    assert_eq!(*seen.lock().unwrap(), vec![true, false]);
    let want_a: Vec<f32> = b_data.iter().zip(&w1_data).map(|(b, w)| b * w + w2_sum).collect();
    assert_close(&values(&a.grad(&grads).unwrap()), &want_a, 1e-6, "dL/da");
    assert!(b.grad(&grads).is_none(), "the constant has no gradient");

    // The other way round: b requires grad, a is a constant.
    let a = tensor([2, 3], a_data.clone(), &device);
    let b = tensor([2, 3], b_data.clone(), &device).require_grad();
    let op = ProdSum::new(4);
    let seen = op.needs_grad.clone();
    let out = hostop::apply(op, vec![(&a).into(), (&b).into()]);
    let loss = (out.get::<2>(0) * w1).sum() + (out.get::<1>(1) * w2).sum();
    let grads = loss.backward();
    assert_eq!(*seen.lock().unwrap(), vec![false, true]);
    let want_b: Vec<f32> = a_data.iter().zip(&w1_data).map(|(a, w)| a * w).collect();
    assert_close(&values(&b.grad(&grads).unwrap()), &want_b, 1e-6, "dL/db");
    assert!(a.grad(&grads).is_none());
}

#[test]
fn chain_of_two_host_ops_and_burn_ops() {
    let device = Device::flex().autodiff();
    let shape = [4, 6];
    let x_data = random(24, 7, -1.5, 1.5);
    let w = tensor(shape, random(24, 8, -1.0, 1.0), &device);
    let (c1, c2) = (0.8, -1.3);

    // u = sin(x) + 1; y1 = c1 u^2; v = y1 / 2 - x; y2 = c2 v^2; L = sum(tanh(y2) w)
    let x = tensor(shape, x_data.clone(), &device).require_grad();
    let u = x.clone().sin() + 1.0;
    let op1 = SquareScale::new(c1);
    let calls1 = op1.backward_calls.clone();
    let y1: Tensor<2> = hostop::apply(op1, vec![u.into()]).get(0);
    let v = y1 * 0.5 - x.clone();
    let op2 = SquareScale::new(c2);
    let calls2 = op2.backward_calls.clone();
    let y2: Tensor<2> = hostop::apply(op2, vec![v.into()]).get(0);
    let loss = (y2.tanh() * w.clone()).sum();
    let grads = loss.clone().backward();
    let gx = values(&x.grad(&grads).unwrap());
    assert_eq!((calls1.load(Ordering::SeqCst), calls2.load(Ordering::SeqCst)), (1, 1));

    let x_ref = tensor(shape, x_data, &device).require_grad();
    let u = x_ref.clone().sin() + 1.0;
    let v = u.powf_scalar(2.0) * c1 * 0.5 - x_ref.clone();
    let loss_ref = ((v.powf_scalar(2.0) * c2).tanh() * w).sum();
    let grads_ref = loss_ref.clone().backward();
    let gx_ref = values(&x_ref.grad(&grads_ref).unwrap());

    assert_close(&values(&loss), &values(&loss_ref), 1e-5, "loss");
    assert_close(&gx, &gx_ref, 1e-5, "dL/dx");
}

#[test]
fn unused_output_gives_zero_gradient() {
    let device = Device::flex().autodiff();
    let (a_data, b_data) = (random(6, 9, -1.0, 1.0), random(6, 10, -1.0, 1.0));
    let w2_data = random(3, 11, -1.0, 1.0);
    let w2_sum: f32 = w2_data.iter().sum();

    // Only out2 = sum(a) reaches the loss: dL/da = sum(w2), dL/db = 0.
    let a = tensor([6], a_data.clone(), &device).require_grad();
    let b = tensor([6], b_data.clone(), &device).require_grad();
    let out = hostop::apply(ProdSum::new(3), vec![(&a).into(), (&b).into()]);
    let loss = (out.get::<1>(1) * tensor([3], w2_data, &device)).sum();
    let grads = loss.backward();
    assert_close(&values(&a.grad(&grads).unwrap()), &[w2_sum; 6], 1e-6, "dL/da");
    if let Some(gb) = b.grad(&grads) {
        assert_close(&values(&gb), &[0.0; 6], 0.0, "dL/db");
    }

    // Only out1 = a b: dL/da = b, dL/db = a.
    let out = hostop::apply(ProdSum::new(3), vec![(&a).into(), (&b).into()]);
    let grads = out.get::<1>(0).sum().backward();
    assert_close(&values(&a.grad(&grads).unwrap()), &b_data, 1e-6, "dL/da");
    assert_close(&values(&b.grad(&grads).unwrap()), &a_data, 1e-6, "dL/db");

    // No output reaches the loss: the op's backward never runs.
    let op = SquareScale::new(2.0);
    let calls = op.backward_calls.clone();
    let _unused: Tensor<1> = hostop::apply(op, vec![(&a).into()]).get(0);
    let grads = (a.clone() * 3.0).sum().backward();
    assert_close(&values(&a.grad(&grads).unwrap()), &[3.0; 6], 1e-6, "dL/da");
    assert_eq!(calls.load(Ordering::SeqCst), 0);
}

#[test]
fn without_autodiff_only_forward_runs() {
    let x_data = random(10, 12, -1.0, 1.0);
    let want: Vec<f32> = x_data.iter().map(|x| 1.5 * x * x).collect();

    // Plain flex device.
    let device = Device::flex();
    let op = SquareScale::new(1.5);
    let calls = op.backward_calls.clone();
    let x = tensor([2, 5], x_data.clone(), &device);
    let y: Tensor<2> = hostop::apply(op, vec![x.into()]).get(0);
    assert_eq!(y.device(), device);
    assert_eq!(y.dims(), [2, 5]);
    assert_close(&values(&y), &want, 1e-6, "y");
    assert_eq!(calls.load(Ordering::SeqCst), 0);

    // An autodiff device whose inputs are all constants: untracked output.
    let device = Device::flex().autodiff();
    let x = tensor([2, 5], x_data, &device);
    let y: Tensor<2> = hostop::apply(SquareScale::new(1.5), vec![x.into()]).get(0);
    assert!(y.is_autodiff() && !y.is_tracked());
    assert_close(&values(&y), &want, 1e-6, "y (autodiff, constant)");
}

#[test]
fn balanced_checkpointing_and_a_constant_from_a_plain_device() {
    use burn::tensor::GradientCheckpointingStrategy;
    let device = Device::flex().autodiff();
    let (a_data, b_data) = (random(5, 13, -1.0, 1.0), random(5, 14, -1.0, 1.0));
    let a = tensor([5], a_data, &device)
        .with_gradient_checkpointing_strategy(GradientCheckpointingStrategy::Balanced)
        .require_grad();
    // b lives on the plain flex device: a constant of the op.
    let b = tensor([5], b_data.clone(), &Device::flex());
    let out = hostop::apply(ProdSum::new(2), vec![(&a).into(), b.into()]);
    let y: Tensor<1> = out.get(0);
    let grads = (y.exp() * 1.0).sum().backward();
    let want: Vec<f32> = {
        let y = values(&out.get::<1>(0));
        b_data.iter().zip(&y).map(|(b, y)| b * y.exp()).collect()
    };
    assert_close(&values(&a.grad(&grads).unwrap()), &want, 1e-6, "dL/da");
}
