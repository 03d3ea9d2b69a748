//! The checkpoint round trip: save, load, identical outputs.

use crate::common;

use common::*;

use burn::module::Module;
use burn::tensor::Device;
use rdsr_train::nets::unet::SrNet;
use rdsr_train::tasks::sr::train;

#[test]
fn checkpoint_round_trip_gives_identical_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let shards = common::synthetic_shards(dir.path(), &OBJECTS, 32, true);
    let mut cfg = tiny_config(32, 3);
    cfg.train.checkpoint_every = 0;
    let run = dir.path().join("run");
    train(&options(cfg.clone(), &shards, &run)).unwrap();
    let m1 = load_latest(&run, &cfg);
    // Train mode (batch statistics) and eval mode (running statistics) both agree.
    let ad = Device::flex().autodiff();
    let m2 = rdsr_train::engine::checkpoint::load_model(
        &rdsr_train::engine::checkpoint::latest(&run).unwrap().unwrap(),
        SrNet::new(&cfg.model, &ad),
    )
    .unwrap();
    assert_eq!(outputs(&m1, 32), outputs(&m2.valid(), 32));
    let t1 = m2.forward(input(32, &ad)).into_data().try_to_vec::<f32>().unwrap();
    let m3 = rdsr_train::engine::checkpoint::load_model(
        &rdsr_train::engine::checkpoint::latest(&run).unwrap().unwrap(),
        SrNet::new(&cfg.model, &ad),
    )
    .unwrap();
    assert_eq!(t1, m3.forward(input(32, &ad)).into_data().try_to_vec::<f32>().unwrap());
    // Running statistics moved away from their initial values, and were saved.
    let fresh = weights(&SrNet::new(&cfg.model, &Device::flex()));
    assert_ne!(weights(&m1), fresh);
}
