"""The PyTorch side of scripts/gpu/check.sh: the PyTorch peers that the CPU
benchmarks already have, run unchanged on one device (default cuda) and
timed with a clock that waits for it. Prints one JSON object.

    python3 scripts/gpu/torch_bench.py sr [--device cuda] [--steps 20]
        tests/bench/train_bench.py's torch_bench: SR-Net (tests/bench/torch_nets.py's
        U-Net, paper widths, batch 16, 128x128) training steps with the L1 terms
        and with the whole loss (random frozen VGG16), and inference at batch 1.
    python3 scripts/gpu/torch_bench.py sd --config SD.json --sr-config SR.json --template T.obj
        tests/bench/sd_bench.py's worker: SD-Net + DM-Net + confidence net,
        the frozen SR-Net and VGG16 (stand-ins for the renderer), batch 12.

Needs nothing but an installed PyTorch (and the standard library). How the
unchanged code runs on the device:

* every tensor and module the peers create goes onto --device: a
  TorchFunctionMode like torch.set_default_device's, except that a tensor
  drawn from a CPU torch.Generator is drawn on the CPU and then moved (so
  the peers' seeded generators keep working);
* torch_nets' ImageNet mean and std, made at import, are moved there too;
* the peers time with time.perf_counter(): their module's `time` is given a
  perf_counter that calls torch.cuda.synchronize() first, so that each
  interval holds the device work queued in it;
* sd_bench reads its TOML configs with tomllib (Python 3.11+): it is given
  JSON copies (scripts/gpu/bundle.sh writes them) and a tomllib whose
  loads() is json.loads, so Python 3.8-3.10 work too.

PyTorch runs with its defaults (cuDNN's TF32 convolutions on,
cudnn.benchmark off), as a user's script would.
"""

import argparse
import contextlib
import io
import json
import os
import sys
import time
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "bench"))


def on_device(dev):
    """A mode that creates every factory-made tensor on `dev`."""
    import torch
    from torch.overrides import TorchFunctionMode
    from torch.utils._device import _device_constructors

    ctors = _device_constructors()
    target = torch.device(dev)

    class OnDevice(TorchFunctionMode):
        def __torch_function__(self, func, types, args=(), kwargs=None):
            kwargs = dict(kwargs or {})
            if func in ctors and kwargs.get("device") is None:
                g = kwargs.get("generator")
                if g is not None and g.device.type != target.type:
                    return func(*args, **kwargs).to(target)
                kwargs["device"] = target
            return func(*args, **kwargs)

    return OnDevice()


def synced_clock(dev):
    """A stand-in for the `time` module whose perf_counter waits for the device."""
    import torch

    cuda = torch.device(dev).type == "cuda"

    def perf_counter():
        if cuda:
            torch.cuda.synchronize()
        return time.perf_counter()

    return types.SimpleNamespace(perf_counter=perf_counter, time=time.time, strftime=time.strftime,
                                 sleep=time.sleep)


def prepare(dev):
    import torch
    import torch_nets

    if torch.device(dev).type == "cuda" and not torch.cuda.is_available():
        raise SystemExit(f"torch {torch.__version__}: CUDA is not available (torch.version.cuda = "
                         f"{torch.version.cuda})")
    torch_nets.VGG_MEAN = torch_nets.VGG_MEAN.to(dev)
    torch_nets.VGG_STD = torch_nets.VGG_STD.to(dev)


def device_info(dev):
    import torch

    info = {"torch": torch.__version__, "device": dev, "torch_cuda": torch.version.cuda,
            "cudnn": torch.backends.cudnn.version() if torch.backends.cudnn.is_available() else None,
            "python": sys.version.split()[0]}
    if torch.device(dev).type == "cuda":
        info["device_name"] = torch.cuda.get_device_name(torch.device(dev))
        info["max_memory_allocated_mib"] = torch.cuda.max_memory_allocated(torch.device(dev)) / 2**20
    return info


def sr(args):
    prepare(args.device)
    import train_bench

    train_bench.time = synced_clock(args.device)
    ns = argparse.Namespace(batch=args.batch or 16, steps=args.steps, perceptual_steps=args.steps,
                            inference_runs=args.inference_runs)
    t = time.perf_counter()
    with on_device(args.device):
        r = train_bench.torch_bench(ns)
    r["wall_s"] = time.perf_counter() - t
    r["batch"] = ns.batch
    return r


def sd(args):
    prepare(args.device)
    # sd_bench imports tomllib at its top; its configs come as JSON here.
    sys.modules["tomllib"] = types.SimpleNamespace(loads=json.loads)
    import sd_bench

    sd_bench.time = synced_clock(args.device)
    for p in (args.config, args.sr_config, args.template):
        if not p or not Path(p).is_file():
            raise SystemExit(f"sd needs --config, --sr-config (JSON) and --template (OBJ); missing: {p}")
    ns = argparse.Namespace(config=args.config, sr_config=args.sr_config, template=args.template,
                            batch=args.batch or 12, steps=args.steps, threads=min(os.cpu_count() or 2, 16),
                            neighbour_sum=args.neighbour_sum)
    buf = io.StringIO()
    t = time.perf_counter()
    with on_device(args.device), contextlib.redirect_stdout(buf):
        sd_bench.worker(ns)
    r = json.loads(buf.getvalue().strip().splitlines()[-1])
    r["wall_s"] = time.perf_counter() - t
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=["sr", "sd"])
    ap.add_argument("--device", default="cuda")
    ap.add_argument("--steps", type=int, default=20, help="timed steps (after one warm-up) of each kind")
    ap.add_argument("--inference-runs", type=int, default=20)
    ap.add_argument("--batch", type=int, default=0, help="default: 16 (sr), 12 (sd)")
    ap.add_argument("--config", help="sd: the SD config as JSON")
    ap.add_argument("--sr-config", help="sd: the SR config as JSON")
    ap.add_argument("--template", help="sd: the template OBJ (rdsr-train template)")
    ap.add_argument("--neighbour-sum", choices=["sparse", "index_add"], default="sparse")
    args = ap.parse_args()
    r = sr(args) if args.what == "sr" else sd(args)
    r.update(device_info(args.device))
    print(json.dumps(r))


if __name__ == "__main__":
    main()
