#!/usr/bin/python3
"""Write a synthetic GigaPose Lightning checkpoint from a key listing, for testing convert_checkpoint.py.

    /usr/bin/python3 python/make_synthetic_checkpoint.py \
        --keys ../shared/fixtures/reference/gigapose_checkpoint_keys.json --scale-down --out synth.ckpt \
        --expected synth_expected.pt

The checkpoint is nested like a Lightning one: {"epoch", "global_step", "pytorch-lightning_version",
"state_dict": OrderedDict(key -> tensor), "optimizer_states", "lr_schedulers", "hyper_parameters"} with
random values (float32 ~ N(0, 1), BatchNorm running_var positive, num_batches_tracked random int64).

The full listing is ViT-L (317M floats, 1.3 GB); --scale-down keeps the same key structure with smaller
widths (ViT 1024 -> 64, qkv 3072 -> 192, MLP 4096 -> 256, depth 24 -> 2; ResNet/regressor widths / 8:
128 -> 16, 192 -> 24, 256 -> 32, 512 -> 64) and drops blocks >= 2. --expected also writes the state dict
as a plain dict (loadable from LibTorch, unlike an OrderedDict) so a test can compare the converted values.
"""

import argparse
import collections
import json
import re
import sys

import torch

AE_SCALE = {1024: 64, 3072: 192, 4096: 256}
IST_SCALE = {128: 16, 192: 24, 256: 32, 512: 64}
SCALED_DEPTH = 2


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--keys", required=True, help="key listing (fixtures/reference/gigapose_checkpoint_keys.json)")
    parser.add_argument("--out", required=True, help="checkpoint to write")
    parser.add_argument("--expected", help="also write the state dict as a plain dict here")
    parser.add_argument("--scale-down", action="store_true", help="smaller widths and depth (see above)")
    parser.add_argument("--seed", type=int, default=0, help="torch random seed")
    args = parser.parse_args(argv)

    with open(args.keys) as f:
        listing = json.load(f)
    gen = torch.Generator().manual_seed(args.seed)
    state = collections.OrderedDict()
    for entry in listing["keys"]:
        name, shape, dtype = entry["name"], list(entry["shape"]), entry["dtype"]
        if args.scale_down:
            m = re.match(r"ae_net\.dinov2_model\.blocks\.(\d+)\.", name)
            if m and int(m.group(1)) >= SCALED_DEPTH:
                continue
            table = AE_SCALE if name.startswith("ae_net.") else IST_SCALE
            shape = [table.get(d, d) for d in shape]
        if dtype == "int64":
            state[name] = torch.randint(0, 100000, shape, generator=gen, dtype=torch.int64)
        elif dtype == "float32":
            t = torch.randn(shape, generator=gen, dtype=torch.float32)
            state[name] = t.abs() + 0.1 if name.endswith("running_var") else t
        else:
            print("make_synthetic_checkpoint: unsupported dtype %s of %s" % (dtype, name), file=sys.stderr)
            return 1
    ckpt = {
        "epoch": 0,
        "global_step": 0,
        "pytorch-lightning_version": "synthetic",
        "state_dict": state,
        "optimizer_states": [],
        "lr_schedulers": [],
        "hyper_parameters": {"note": "synthetic checkpoint from %s" % args.keys},
    }
    torch.save(ckpt, args.out)
    if args.expected:
        torch.save(dict(state), args.expected)
    print("make_synthetic_checkpoint: %d tensors, %d floats -> %s" % (
        len(state), sum(t.numel() for t in state.values() if t.is_floating_point()), args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
