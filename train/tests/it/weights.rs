//! VGG16 weight import: a checkpoint with torchvision's keys
//! (`features.<i>.weight|bias` for all 13 convs, plus a classifier tensor)
//! written by the test loads with the right layer mapping. The safetensors
//! file is written here byte by byte; the `.pth` is written with PyTorch
//! when a Python with torch is found (`RDSR_TORCH_PYTHON`, else
//! `.venv-bench/bin/python`, else `python3`), and the `.pth` half is
//! skipped with a message otherwise (`make bench` installs torch).

use burn::tensor::Device;
use rdsr_train::nets::vgg::{Vgg16Features, TORCHVISION_CONVS};
use std::path::Path;

/// torchvision's 13 convs of vgg16().features: (index, in, out).
const ALL_CONVS: [(usize, usize, usize); 13] = [
    (0, 3, 64),
    (2, 64, 64),
    (5, 64, 128),
    (7, 128, 128),
    (10, 128, 256),
    (12, 256, 256),
    (14, 256, 256),
    (17, 256, 512),
    (19, 512, 512),
    (21, 512, 512),
    (24, 512, 512),
    (26, 512, 512),
    (28, 512, 512),
];

/// Weight of layer `idx` at flat position `p`: identifies both.
fn value(idx: usize, p: usize) -> f32 {
    idx as f32 + (p % 1000) as f32 * 1e-4
}

fn write_safetensors(path: &Path) {
    let mut tensors: Vec<(String, Vec<usize>, Vec<f32>)> = Vec::new();
    for (idx, cin, cout) in ALL_CONVS {
        let n = cout * cin * 9;
        tensors.push((
            format!("features.{idx}.weight"),
            vec![cout, cin, 3, 3],
            (0..n).map(|p| value(idx, p)).collect(),
        ));
        tensors.push((format!("features.{idx}.bias"), vec![cout], (0..cout).map(|p| -value(idx, p)).collect()));
    }
    tensors.push(("classifier.6.bias".into(), vec![10], vec![0.5; 10]));
    let mut header = serde_json::Map::new();
    let mut offset = 0usize;
    for (name, shape, data) in &tensors {
        let len = data.len() * 4;
        header.insert(
            name.clone(),
            serde_json::json!({"dtype": "F32", "shape": shape, "data_offsets": [offset, offset + len]}),
        );
        offset += len;
    }
    let mut h = serde_json::to_vec(&serde_json::Value::Object(header)).unwrap();
    while h.len() % 8 != 0 {
        h.push(b' ');
    }
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend(h);
    for (_, _, data) in &tensors {
        for v in data {
            out.extend(v.to_le_bytes());
        }
    }
    std::fs::write(path, out).unwrap();
}

fn check_mapping(vgg: &Vgg16Features) {
    for ((name, idx), conv) in TORCHVISION_CONVS.iter().zip(vgg.layers()) {
        let w = conv.weight.val().into_data().try_to_vec::<f32>().unwrap();
        let b = conv.bias.as_ref().unwrap().val().into_data().try_to_vec::<f32>().unwrap();
        for p in [0, 1, 999, w.len() - 1] {
            assert!((w[p] - value(*idx, p)).abs() < 1e-4, "{name} = features.{idx}: weight[{p}] = {}", w[p]);
        }
        assert!((b[3] + value(*idx, 3)).abs() < 1e-4, "{name} bias");
    }
}

#[test]
fn safetensors_vgg16_loads_with_torchvision_layer_mapping() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("vgg16.safetensors");
    write_safetensors(&p);
    let device = Device::flex();
    let (vgg, prov) = Vgg16Features::load(&p, &device).unwrap();
    check_mapping(&vgg);
    assert_eq!(prov.format, "safetensors");
    assert_eq!(prov.unused, 7, "features.24/26/28 weight+bias and the classifier tensor");
    assert_eq!(prov.sha256.as_deref().map(str::len), Some(64));
    // Frozen.
    assert!(vgg.layers().iter().all(|c| !c.weight.is_require_grad()));

    // A file that lacks a needed layer is refused with the file's name.
    let bad = dir.path().join("bad.safetensors");
    let bytes = std::fs::read(&p).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let header =
        String::from_utf8(bytes[8..8 + n].to_vec()).unwrap().replace("features.19.weight", "features.99.weight");
    let mut out = bytes[..8].to_vec();
    out.extend(header.as_bytes());
    out.extend(&bytes[8 + n..]);
    std::fs::write(&bad, out).unwrap();
    let e = Vgg16Features::load(&bad, &device).unwrap_err().to_string();
    assert!(e.contains("bad.safetensors"), "{e}");
}

#[test]
fn pytorch_vgg16_checkpoint_loads_when_torch_is_available() {
    let Some(py) = crate::skip::torch_python("the .pth import is untested here") else { return };
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("vgg16.pth");
    // torchvision's layout without torchvision: an nn.Sequential with the same indices.
    let script = format!(
        r#"
import torch, torch.nn as nn
convs = {convs:?}
layers = []
for i in range(29):
    layers.append(nn.Identity())
for idx, cin, cout in convs:
    c = nn.Conv2d(cin, cout, 3, padding=1)
    with torch.no_grad():
        n = c.weight.numel()
        p = torch.arange(n) % 1000
        c.weight.copy_((idx + p * 1e-4).reshape(c.weight.shape).float())
        c.bias.copy_(-(idx + (torch.arange(cout) % 1000) * 1e-4).float())
    layers[idx] = c
m = nn.Module()
m.features = nn.Sequential(*layers)
sd = m.state_dict()
sd["classifier.6.bias"] = torch.full((10,), 0.5)
torch.save(sd, r"{path}")
"#,
        convs = ALL_CONVS.iter().map(|&(i, a, b)| [i, a, b]).collect::<Vec<_>>(),
        path = p.display()
    );
    let out = std::process::Command::new(&py).args(["-c", &script]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (vgg, prov) = Vgg16Features::load(&p, &Device::flex()).unwrap();
    check_mapping(&vgg);
    assert_eq!((prov.format.as_str(), prov.unused), ("pytorch", 7));
}
