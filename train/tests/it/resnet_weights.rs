//! ResNet weight import: a checkpoint with torchvision's `resnet` keys and
//! shapes (enumerated here independently of the network, for any widths),
//! plus the classifier (`fc.*`) and the BatchNorm counters
//! (`num_batches_tracked`, int64), loads with every conv and BatchNorm
//! tensor in its place, the extra tensors counted as unused, and a file
//! with a missing key or a wrong shape is refused naming it.
//!
//! The safetensors file is written here byte by byte. The `.pth` half uses
//! PyTorch when a Python with torch is found (`RDSR_TORCH_PYTHON`, else
//! `.venv-bench/bin/python`, else `python3`) and is skipped with a message
//! otherwise: a hand-written torch module with torchvision's structure
//! (checked against `torchvision.models.resnet50` when torchvision is
//! installed) writes a checkpoint with identifying values, and random
//! networks whose eval-mode outputs ours must reproduce to 1e-4.

use burn::nn::conv::Conv2d;
use burn::nn::BatchNorm;
use burn::tensor::{Device, Tensor, TensorData};
use rdsr_train::nets::resnet::{ResNet, ResNetConfig};
use std::path::Path;

/// One tensor of a torchvision state dict.
#[derive(Clone, Debug)]
struct Entry {
    name: String,
    shape: Vec<usize>,
    /// int64 counter (`num_batches_tracked`) rather than f32.
    counter: bool,
}

fn small(stem_downsample: bool) -> ResNetConfig {
    ResNetConfig { width: 4, blocks: vec![1, 1, 1, 1], stem_downsample, ..ResNetConfig::paper() }
}

/// torchvision's `resnet` state dict (Bottleneck blocks, v1.5) for these
/// widths, in torchvision's order, with a `classes`-way `fc`.
fn torchvision_entries(cfg: &ResNetConfig, classes: usize) -> Vec<Entry> {
    let mut e = Vec::new();
    let mut push = |name: String, shape: Vec<usize>| e.push(Entry { name, shape, counter: false });
    let bn = |push: &mut dyn FnMut(String, Vec<usize>), prefix: &str, c: usize| {
        for s in ["weight", "bias", "running_mean", "running_var"] {
            push(format!("{prefix}.{s}"), vec![c]);
        }
        push(format!("{prefix}.num_batches_tracked"), vec![]);
    };
    let w = cfg.width;
    push("conv1.weight".into(), vec![w, cfg.in_channels, 7, 7]);
    bn(&mut push, "bn1", w);
    let mut inplanes = w;
    for k in 0..4 {
        let planes = w << k;
        for i in 0..cfg.blocks[k] {
            let p = format!("layer{}.{i}", k + 1);
            push(format!("{p}.conv1.weight"), vec![planes, inplanes, 1, 1]);
            bn(&mut push, &format!("{p}.bn1"), planes);
            push(format!("{p}.conv2.weight"), vec![planes, planes, 3, 3]);
            bn(&mut push, &format!("{p}.bn2"), planes);
            push(format!("{p}.conv3.weight"), vec![planes * 4, planes, 1, 1]);
            bn(&mut push, &format!("{p}.bn3"), planes * 4);
            if i == 0 {
                push(format!("{p}.downsample.0.weight"), vec![planes * 4, inplanes, 1, 1]);
                bn(&mut push, &format!("{p}.downsample.1"), planes * 4);
            }
            inplanes = planes * 4;
        }
    }
    push("fc.weight".into(), vec![classes, inplanes]);
    push("fc.bias".into(), vec![classes]);
    for x in e.iter_mut() {
        x.counter = x.name.ends_with("num_batches_tracked");
    }
    e
}

fn is_used(e: &Entry) -> bool {
    !e.counter && !e.name.starts_with("fc.")
}

/// Element `p` of tensor number `id`: identifies both.
fn value(id: usize, p: usize) -> f32 {
    id as f32 + (p % 1000) as f32 * 1e-4
}

fn write_safetensors(path: &Path, entries: &[Entry]) {
    let mut header = serde_json::Map::new();
    let mut blob = Vec::new();
    for (id, e) in entries.iter().enumerate() {
        let n: usize = e.shape.iter().product();
        let start = blob.len();
        let dtype = if e.counter {
            blob.extend((id as i64 * 100).to_le_bytes());
            "I64"
        } else {
            for p in 0..n {
                blob.extend(value(id + 1, p).to_le_bytes());
            }
            "F32"
        };
        header.insert(
            e.name.clone(),
            serde_json::json!({"dtype": dtype, "shape": e.shape, "data_offsets": [start, blob.len()]}),
        );
    }
    let mut h = serde_json::to_vec(&serde_json::Value::Object(header)).unwrap();
    while !h.len().is_multiple_of(8) {
        h.push(b' ');
    }
    let mut out = (h.len() as u64).to_le_bytes().to_vec();
    out.extend(h);
    out.extend(blob);
    std::fs::write(path, out).unwrap();
}

fn vec1(t: Tensor<1>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

fn conv_w(c: &Conv2d) -> (Vec<usize>, Vec<f32>) {
    assert!(c.bias.is_none(), "torchvision's convs have no bias");
    (c.weight.dims().to_vec(), c.weight.val().into_data().try_to_vec::<f32>().unwrap())
}

fn bn_t(b: &BatchNorm, stat: &str) -> (Vec<usize>, Vec<f32>) {
    let t = match stat {
        "weight" => b.gamma.val(),
        "bias" => b.beta.val(),
        "running_mean" => b.running_mean.value(),
        "running_var" => b.running_var.value(),
        other => panic!("BatchNorm has no {other}"),
    };
    (t.dims().to_vec(), vec1(t))
}

/// Our tensor for a torchvision key, reached by the fields (not the store).
fn ours(net: &ResNet, key: &str) -> (Vec<usize>, Vec<f32>) {
    let parts: Vec<&str> = key.split('.').collect();
    match parts.as_slice() {
        ["conv1", "weight"] => conv_w(&net.conv1),
        ["bn1", stat] => bn_t(&net.bn1, stat),
        [layer, i, rest @ ..] if layer.starts_with("layer") => {
            let k: usize = layer["layer".len()..].parse().unwrap();
            let b = &net.layers()[k - 1][i.parse::<usize>().unwrap()];
            match rest {
                ["conv1", "weight"] => conv_w(&b.conv1),
                ["conv2", "weight"] => conv_w(&b.conv2),
                ["conv3", "weight"] => conv_w(&b.conv3),
                ["bn1", stat] => bn_t(&b.bn1, stat),
                ["bn2", stat] => bn_t(&b.bn2, stat),
                ["bn3", stat] => bn_t(&b.bn3, stat),
                ["downsample", "0", "weight"] => conv_w(&b.downsample.as_ref().expect("downsample").conv),
                ["downsample", "1", stat] => bn_t(&b.downsample.as_ref().expect("downsample").bn, stat),
                _ => panic!("unknown key {key}"),
            }
        }
        _ => panic!("unknown key {key}"),
    }
}

/// Every conv and BatchNorm tensor holds the file's values (to `tol`).
fn check_mapping(net: &ResNet, entries: &[Entry], tol: f32) {
    let mut checked = 0;
    for (id, e) in entries.iter().enumerate() {
        if !is_used(e) {
            continue;
        }
        let (shape, v) = ours(net, &e.name);
        assert_eq!(shape, e.shape, "{}", e.name);
        for (p, x) in v.iter().enumerate() {
            let want = value(id + 1, p);
            assert!((x - want).abs() <= tol, "{}[{p}] = {x}, file has {want}", e.name);
        }
        checked += 1;
    }
    // conv1 + bn1 (4), then per block 3 convs + 3 BatchNorms, + the shortcut in block 0.
    let blocks: usize = small(true).blocks.iter().sum();
    assert_eq!(checked, 5 + blocks * 15 + 4 * 5);
}

fn load(cfg: &ResNetConfig, path: &Path) -> anyhow::Result<(ResNet, rdsr_train::nets::weights::WeightsProvenance)> {
    let cfg = ResNetConfig { weights: path.display().to_string(), ..cfg.clone() };
    ResNet::from_config(&cfg, &Device::flex())
}

#[test]
fn torchvision_key_list_has_resnet50_size() {
    // The enumeration above at paper size: torchvision resnet50's 320
    // state-dict entries and 25,557,032 parameters (fc included).
    let e = torchvision_entries(&ResNetConfig::paper(), 1000);
    assert_eq!(e.len(), 320);
    let params: usize = e
        .iter()
        .filter(|e| !e.counter && !e.name.contains("running_"))
        .map(|e| e.shape.iter().product::<usize>())
        .sum();
    assert_eq!(params, 25_557_032);
}

#[test]
fn safetensors_resnet_loads_with_torchvision_names() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = small(true);
    let entries = torchvision_entries(&cfg, 10);
    let p = dir.path().join("resnet.safetensors");
    write_safetensors(&p, &entries);
    let (net, prov) = load(&cfg, &p).unwrap();
    check_mapping(&net, &entries, 0.0);
    assert_eq!(prov.format, "safetensors");
    assert_eq!(prov.file.as_deref(), Some(p.display().to_string().as_str()));
    assert_eq!(prov.sha256.as_deref().map(str::len), Some(64));
    assert!(prov.warning.is_none());
    let unused = entries.iter().filter(|e| !is_used(e)).count();
    assert_eq!(unused, 2 + 17, "fc weight and bias, one counter per BatchNorm");
    assert_eq!(prov.unused, unused);
    // The same names load into the other stem (only strides differ).
    let (net, _) = load(&small(false), &p).unwrap();
    check_mapping(&net, &entries, 0.0);
    assert_eq!(net.forward(Tensor::zeros([1, 3, 16, 16], &Device::flex())).dims(), [1, 128, 2, 2]);

    // A missing key is refused, named as torchvision names it.
    for key in
        ["layer3.0.bn2.running_var", "layer4.0.downsample.1.weight", "layer2.0.downsample.0.weight", "conv1.weight"]
    {
        let bad = dir.path().join("missing.safetensors");
        let kept: Vec<Entry> = entries.iter().filter(|e| e.name != key).cloned().collect();
        write_safetensors(&bad, &kept);
        let e = load(&cfg, &bad).unwrap_err().to_string();
        assert!(e.contains("missing.safetensors") && e.contains("missing keys") && e.contains(key), "{key}: {e}");
    }
    // A wrong shape is refused, naming the tensor and both shapes.
    let bad = dir.path().join("shape.safetensors");
    let mut wrong = entries.clone();
    let i = wrong.iter().position(|e| e.name == "layer2.0.conv2.weight").unwrap();
    wrong[i].shape = vec![8, 8, 1, 1];
    write_safetensors(&bad, &wrong);
    let e = load(&cfg, &bad).unwrap_err().to_string();
    eprintln!("{e}");
    assert!(
        e.contains("shape.safetensors") && e.contains("layer2.0.conv2.weight") && e.contains("[8, 8, 3, 3]"),
        "{e}"
    );
    // A checkpoint of other widths does not load into this config.
    let wide = dir.path().join("wide.safetensors");
    write_safetensors(&wide, &torchvision_entries(&ResNetConfig { width: 8, ..cfg.clone() }, 10));
    let e = load(&cfg, &wide).unwrap_err().to_string();
    assert!(e.contains("shape mismatch for conv1.weight"), "{e}");
}

/// torchvision's ResNet structure by hand (torchvision need not be
/// installed). argv: output folder, the JSON of the expected entries.
const TORCH_SCRIPT: &str = r#"
import json, sys, torch, torch.nn as nn
out, spec = sys.argv[1], json.load(open(sys.argv[2]))

class Bottleneck(nn.Module):
    def __init__(self, inplanes, planes, stride, downsample):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, stride=stride, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.conv3 = nn.Conv2d(planes, planes * 4, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(planes * 4)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def forward(self, x):
        identity = x if self.downsample is None else self.downsample(x)
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.relu(self.bn2(self.conv2(y)))
        y = self.bn3(self.conv3(y))
        return self.relu(y + identity)

class ResNet(nn.Module):
    def __init__(self, in_ch, width, blocks, stem, classes):
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, width, 7, stride=2 if stem else 1, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(width)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1) if stem else nn.Identity()
        self.inplanes = width
        self.layer1 = self.make(width, blocks[0], 1)
        self.layer2 = self.make(width * 2, blocks[1], 2)
        self.layer3 = self.make(width * 4, blocks[2], 2)
        self.layer4 = self.make(width * 8, blocks[3], 2)
        self.fc = nn.Linear(width * 32, classes)

    def make(self, planes, n, stride):
        ds = None
        if stride != 1 or self.inplanes != planes * 4:
            ds = nn.Sequential(nn.Conv2d(self.inplanes, planes * 4, 1, stride=stride, bias=False),
                               nn.BatchNorm2d(planes * 4))
        layers = [Bottleneck(self.inplanes, planes, stride, ds)]
        self.inplanes = planes * 4
        layers += [Bottleneck(self.inplanes, planes, 1, None) for _ in range(1, n)]
        return nn.Sequential(*layers)

    def trunk(self, x):
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        return self.layer4(self.layer3(self.layer2(self.layer1(x))))

def layout(sd):
    return [[k, list(v.shape)] for k, v in sd.items()]

# The hand-written structure gives the entries the Rust side enumerates.
paper = ResNet(3, 64, [3, 4, 6, 3], True, 1000)
assert layout(paper.state_dict()) == spec["paper"], "hand-written resnet50 layout differs"
try:
    import torchvision
    tv = torchvision.models.resnet50(weights=None)
    assert layout(tv.state_dict()) == spec["paper"], "torchvision resnet50 layout differs"
    print("torchvision", torchvision.__version__, "resnet50 layout matches")
except ImportError:
    print("torchvision not installed: layout checked against the hand-written module only")

# Identifying values (as the Rust side's value(id, p)).
small = ResNet(3, 4, [1, 1, 1, 1], True, 10)
sd = small.state_dict()
assert layout(sd) == spec["small"], "small layout differs"
with torch.no_grad():
    for i, (k, v) in enumerate(sd.items()):
        if k.endswith("num_batches_tracked"):
            v.fill_(i * 100)
        else:
            p = (torch.arange(v.numel()) % 1000).float()
            v.copy_(((i + 1) + p * 1e-4).reshape(v.shape))
torch.save(sd, out + "/ids.pth")

# Random networks in eval mode: state dict, input and output.
def randomise(m):
    with torch.no_grad():
        for mod in m.modules():
            if isinstance(mod, nn.BatchNorm2d):
                mod.weight.uniform_(0.5, 1.5)
                mod.bias.normal_(0.0, 0.1)
                mod.running_mean.normal_(0.0, 0.1)
                mod.running_var.uniform_(0.5, 1.5)
                mod.num_batches_tracked.fill_(7)

torch.manual_seed(0)
for name, in_ch, width, blocks, stem, shape in spec["cases"]:
    m = ResNet(in_ch, width, blocks, stem, 10)
    randomise(m)
    m.eval()
    x = torch.rand(shape)
    with torch.no_grad():
        y = m.trunk(x)
    torch.save(m.state_dict(), out + "/" + name + ".pth")
    json.dump({"x": x.flatten().tolist(), "y": y.flatten().tolist(), "y_shape": list(y.shape)},
              open(out + "/" + name + ".json", "w"))
print("ok")
"#;

#[test]
fn pytorch_resnet_checkpoints_load_and_match_torch_when_available() {
    let Some(py) = crate::skip::torch_python("the .pth import is untested here") else { return };
    let dir = tempfile::tempdir().unwrap();
    let layout = |e: &[Entry]| e.iter().map(|e| serde_json::json!([e.name, e.shape])).collect::<Vec<_>>();
    let small_entries = torchvision_entries(&small(true), 10);
    // (name, config, input shape)
    let cases: Vec<(&str, ResNetConfig, [usize; 4])> = vec![
        ("stem", small(true), [2, 3, 64, 64]),
        ("nostem", small(false), [2, 3, 24, 20]),
        ("deeper", ResNetConfig { width: 4, blocks: vec![2, 1, 3, 2], in_channels: 5, ..small(true) }, [1, 5, 40, 40]),
        ("paper", ResNetConfig::paper(), [1, 3, 64, 64]),
    ];
    let spec = serde_json::json!({
        "paper": layout(&torchvision_entries(&ResNetConfig::paper(), 1000)),
        "small": layout(&small_entries),
        "cases": cases.iter().map(|(n, c, s)| serde_json::json!([n, c.in_channels, c.width, c.blocks, c.stem_downsample, s])).collect::<Vec<_>>(),
    });
    let spec_path = dir.path().join("spec.json");
    std::fs::write(&spec_path, serde_json::to_vec(&spec).unwrap()).unwrap();
    let out = std::process::Command::new(&py)
        .args(["-c", TORCH_SCRIPT, &dir.path().display().to_string(), &spec_path.display().to_string()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    eprintln!("{}", String::from_utf8_lossy(&out.stdout).trim());

    // Identifying values through the .pth reader.
    let (net, prov) = load(&small(true), &dir.path().join("ids.pth")).unwrap();
    check_mapping(&net, &small_entries, 2e-5);
    assert_eq!((prov.format.as_str(), prov.unused), ("pytorch", 2 + 17));

    // Eval-mode outputs of random networks.
    let device = Device::flex();
    for (name, cfg, shape) in &cases {
        let (net, prov) = load(cfg, &dir.path().join(format!("{name}.pth"))).unwrap();
        let bns = torchvision_entries(cfg, 10).iter().filter(|e| e.counter).count();
        assert_eq!(prov.unused, 2 + bns, "{name}");
        let io: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join(format!("{name}.json"))).unwrap()).unwrap();
        let floats = |k: &str| io[k].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32).collect::<Vec<_>>();
        let x = Tensor::<4>::from_data(TensorData::new(floats("x"), *shape), &device);
        let y = net.forward(x);
        let want_shape: Vec<usize> =
            io["y_shape"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
        assert_eq!(y.dims().to_vec(), want_shape, "{name}");
        assert_eq!(want_shape[1], cfg.out_channels());
        let got = y.into_data().try_to_vec::<f32>().unwrap();
        let want = floats("y");
        let max_abs = want.iter().fold(0.0f32, |m, v| m.max(v.abs()));
        let scale = max_abs.max(1.0);
        let diff = got.iter().zip(&want).fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
        eprintln!("{name}: output {want_shape:?}, max |y| {max_abs:.3}, max |ours - torch| {diff:.2e}");
        assert!(diff <= 1e-4 * scale, "{name}: max difference {diff} (max |y| {max_abs})");
    }
}
