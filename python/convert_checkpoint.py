#!/usr/bin/python3
"""Convert the official GigaPose Lightning checkpoint (gigaPose_v1.ckpt) into the project's weight file.

Run with Debian's /usr/bin/python3 (python3-torch), not a pyenv python:

    /usr/bin/python3 python/convert_checkpoint.py gigaPose_v1.ckpt gigapose_v1.gpw

Input: a torch.save of a dict whose "state_dict" holds ae_net.dinov2_model.* (DINOv2 ViT), ist_net.backbone.*
and ist_net.regressor.* (ISTNet); a bare state dict is accepted too. The architecture (ViT width, depth,
patch, MLP, ResNet widths, descriptor and hidden sizes) is inferred from the tensor shapes; the number of
attention heads is not visible in the shapes and defaults to embed_dim / 64 (every official DINOv2 model
uses 64-d heads; pass --num-heads otherwise).

Output (read by src/gigapose/nn/weight_file.h): torch.save of a plain dict
    {"format": "gigapose-weights", "version": 1,
     "meta": JSON string {"architecture": {"ae": {...}, "ist": {...}}, "provenance": {...}},
     "tensors": {"ae.<dinov2 name>" | "ist.<istnet name>": tensor}}
Every checkpoint tensor must map to exactly one expected tensor with the expected shape and dtype, and every
expected tensor must be present; otherwise the script fails and lists the problems.

--dry-run-keys KEYS.json checks the mapping on a names/shapes/dtypes listing (the format of
fixtures/reference/gigapose_checkpoint_keys.json) without any tensor data, and --report writes the
mapping (architecture and every converted name/shape/dtype) as JSON.
"""

import argparse
import hashlib
import json
import math
import os
import re
import sys

FORMAT = "gigapose-weights"
VERSION = 1

PREFIXES = [
    ("ae_net.dinov2_model.", "ae."),
    ("ist_net.backbone.", "ist.backbone."),
    ("ist_net.regressor.", "ist.regressor."),
]


class ConversionError(Exception):
    pass


def map_name(name):
    """Checkpoint key -> weight-file name, or None when the key belongs to no known network."""
    for source, target in PREFIXES:
        if name.startswith(source):
            return target + name[len(source):]
    return None


def infer_ae(shapes, num_heads=None, head_dim=64, layernorm_eps=1e-6, interpolate_offset=0.1):
    """DINOv2 ViT architecture from {name without 'ae.': shape}."""
    def need(name):
        if name not in shapes:
            raise ConversionError("cannot infer the ViT architecture: tensor 'ae.%s' is missing" % name)
        return shapes[name]

    if any(n.startswith("register_tokens") for n in shapes):
        raise ConversionError("ViT with register tokens is not supported (GigaPose uses dinov2 without registers)")
    dim = need("cls_token")[-1]
    block_ids = sorted({int(m.group(1)) for n in shapes for m in [re.match(r"blocks\.(\d+)\.", n)] if m})
    if not block_ids:
        raise ConversionError("no ViT blocks (ae.blocks.<i>.*) found")
    if block_ids != list(range(len(block_ids))):
        raise ConversionError("ViT blocks are not numbered 0..n-1: %s" % block_ids)
    depth = len(block_ids)
    patch = need("patch_embed.proj.weight")[-1]
    n_pos = need("pos_embed")[1] - 1
    grid = int(round(math.sqrt(n_pos)))
    if grid * grid != n_pos:
        raise ConversionError("pos_embed has %d patch rows, not a square grid" % n_pos)
    if "blocks.0.mlp.fc1.weight" in shapes:
        ffn_layer, ffn_hidden = "mlp", need("blocks.0.mlp.fc1.weight")[0]
        ffn_bias = "blocks.0.mlp.fc1.bias" in shapes
    elif "blocks.0.mlp.w12.weight" in shapes:
        ffn_layer, ffn_hidden = "swiglu", need("blocks.0.mlp.w12.weight")[0] // 2
        ffn_bias = "blocks.0.mlp.w12.bias" in shapes
    else:
        raise ConversionError("cannot find the ViT MLP (blocks.0.mlp.fc1 or blocks.0.mlp.w12)")
    if num_heads is None:
        if dim % head_dim:
            raise ConversionError("embed_dim %d is not a multiple of head_dim %d; pass --num-heads" % (dim, head_dim))
        num_heads = dim // head_dim
    if dim % num_heads:
        raise ConversionError("embed_dim %d is not divisible by num_heads %d" % (dim, num_heads))
    return {
        "type": "dinov2_vit",
        "embed_dim": dim,
        "depth": depth,
        "num_heads": num_heads,
        "patch_size": patch,
        "img_size": grid * patch,
        "ffn_hidden": ffn_hidden,
        "ffn_layer": ffn_layer,
        "layerscale": "blocks.0.ls1.gamma" in shapes,
        "qkv_bias": "blocks.0.attn.qkv.bias" in shapes,
        "ffn_bias": ffn_bias,
        "proj_bias": "blocks.0.attn.proj.bias" in shapes,
        "layernorm_eps": layernorm_eps,
        "interpolate_offset": interpolate_offset,
        "num_register_tokens": 0,
    }


def infer_ist(shapes, input_size=256):
    """ISTNet (ResNet backbone + Regressor) architecture from {name without 'ist.': shape}."""
    def need(name):
        if name not in shapes:
            raise ConversionError("cannot infer the ISTNet architecture: tensor 'ist.%s' is missing" % name)
        return shapes[name]

    conv1 = need("backbone.conv1.weight")
    return {
        "type": "gigapose_istnet_resnet",
        "input_dim": conv1[1],
        "input_size": input_size,
        "initial_dim": conv1[0],
        "block_dims": [need("backbone.layer%d.0.conv1.weight" % i)[0] for i in range(1, 5)],
        "descriptor_size": need("backbone.layer4_outconv.weight")[0],
        "hidden_dim": need("regressor.scale_predictor.2.weight")[0],
        "use_tanh_act": True,
        "normalize_output": True,
        "bn_eps": 1e-5,
    }


def expected_ae(a):
    """[(name, shape, dtype)] of a DINOv2 ViT, official state-dict order (mirrors network_architecture.cc)."""
    d, grid = a["embed_dim"], a["img_size"] // a["patch_size"]
    out = [("cls_token", [1, 1, d]), ("pos_embed", [1, grid * grid + 1, d]), ("mask_token", [1, d]),
           ("patch_embed.proj.weight", [d, 3, a["patch_size"], a["patch_size"]]), ("patch_embed.proj.bias", [d])]

    def linear(name, n_in, n_out, bias):
        out.append((name + ".weight", [n_out, n_in]))
        if bias:
            out.append((name + ".bias", [n_out]))

    for i in range(a["depth"]):
        b = "blocks.%d." % i
        out += [(b + "norm1.weight", [d]), (b + "norm1.bias", [d])]
        linear(b + "attn.qkv", d, 3 * d, a["qkv_bias"])
        linear(b + "attn.proj", d, d, a["proj_bias"])
        if a["layerscale"]:
            out.append((b + "ls1.gamma", [d]))
        out += [(b + "norm2.weight", [d]), (b + "norm2.bias", [d])]
        if a["ffn_layer"] == "mlp":
            linear(b + "mlp.fc1", d, a["ffn_hidden"], a["ffn_bias"])
            linear(b + "mlp.fc2", a["ffn_hidden"], d, a["ffn_bias"])
        else:
            linear(b + "mlp.w12", d, 2 * a["ffn_hidden"], a["ffn_bias"])
            linear(b + "mlp.w3", a["ffn_hidden"], d, a["ffn_bias"])
        if a["layerscale"]:
            out.append((b + "ls2.gamma", [d]))
    out += [("norm.weight", [d]), ("norm.bias", [d])]
    return [(n, s, "float32") for n, s in out]


def expected_ist(a):
    """[(name, shape, dtype)] of ISTNet, official state-dict order (mirrors network_architecture.cc)."""
    out = []

    def bn(name, c):
        out.extend([(name + ".weight", [c], "float32"), (name + ".bias", [c], "float32"),
                    (name + ".running_mean", [c], "float32"), (name + ".running_var", [c], "float32"),
                    (name + ".num_batches_tracked", [], "int64")])

    out.append(("backbone.conv1.weight", [a["initial_dim"], a["input_dim"], 7, 7], "float32"))
    bn("backbone.bn1", a["initial_dim"])
    n_in = a["initial_dim"]
    for layer in range(4):
        dim = a["block_dims"][layer]
        for block in range(2):
            b = "backbone.layer%d.%d." % (layer + 1, block)
            block_in = n_in if block == 0 else dim
            out.append((b + "conv1.weight", [dim, block_in, 3, 3], "float32"))
            out.append((b + "conv2.weight", [dim, dim, 3, 3], "float32"))
            bn(b + "bn1", dim)
            bn(b + "bn2", dim)
            if block == 0 and layer > 0:
                out.append((b + "downsample.0.weight", [dim, block_in, 1, 1], "float32"))
                bn(b + "downsample.1", dim)
        n_in = dim
    out.append(("backbone.layer4_outconv.weight", [a["descriptor_size"], a["block_dims"][3], 1, 1], "float32"))
    d2, h2, h = 2 * a["descriptor_size"], 2 * a["hidden_dim"], a["hidden_dim"]
    for head, n_out in (("scale_predictor", 1), ("inplane_predictor", 2)):
        for idx, (i, o) in zip((0, 2, 4), ((d2, h2), (h2, h), (h, n_out))):
            out.append(("regressor.%s.%d.weight" % (head, idx), [o, i], "float32"))
            out.append(("regressor.%s.%d.bias" % (head, idx), [o], "float32"))
    return out


def plan(source, num_heads=None, head_dim=64, ist_input_size=256):
    """source: {checkpoint key: (shape list, dtype str)} -> (architecture, [(key, name, shape, dtype)]).

    Raises ConversionError listing every unmapped, missing, extra or mis-shaped tensor."""
    problems = []
    mapped = {}
    for key, (shape, dtype) in source.items():
        name = map_name(key)
        if name is None:
            problems.append("checkpoint key '%s' belongs to no known network (expected prefixes %s)"
                            % (key, ", ".join(p for p, _ in PREFIXES)))
            continue
        mapped[name] = (key, list(shape), dtype)
    ae_shapes = {n[3:]: s for n, (_, s, _) in mapped.items() if n.startswith("ae.")}
    ist_shapes = {n[4:]: s for n, (_, s, _) in mapped.items() if n.startswith("ist.")}
    architecture = {}
    expected = []
    if ae_shapes:
        architecture["ae"] = infer_ae(ae_shapes, num_heads, head_dim)
        expected += [("ae." + n, s, t) for n, s, t in expected_ae(architecture["ae"])]
    if ist_shapes:
        architecture["ist"] = infer_ist(ist_shapes, ist_input_size)
        expected += [("ist." + n, s, t) for n, s, t in expected_ist(architecture["ist"])]
    if not architecture:
        problems.append("no network tensor found")
    entries = []
    expected_names = set()
    for name, shape, dtype in expected:
        expected_names.add(name)
        if name not in mapped:
            problems.append("missing tensor '%s' (shape %s)" % (name, shape))
            continue
        key, got_shape, got_dtype = mapped[name]
        if got_shape != shape:
            problems.append("tensor '%s' (checkpoint '%s') has shape %s, expected %s" % (name, key, got_shape, shape))
        if got_dtype != dtype and not (dtype == "float32" and got_dtype in ("float16", "bfloat16", "float64")):
            problems.append("tensor '%s' (checkpoint '%s') has dtype %s, expected %s" % (name, key, got_dtype, dtype))
        entries.append((key, name, shape, dtype))
    for name, (key, shape, _) in mapped.items():
        if name not in expected_names:
            problems.append("checkpoint tensor '%s' (shape %s) is not used by the inferred architecture" % (key, shape))
    if problems:
        raise ConversionError("%d problem(s):\n  " % len(problems) + "\n  ".join(problems))
    return architecture, entries


def dtype_name(tensor):
    return str(tensor.dtype).replace("torch.", "")


def sha256_file(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 24), b""):
            h.update(chunk)
    return h.hexdigest()


def load_state_dict(path):
    import torch
    try:
        ckpt = torch.load(path, map_location="cpu")
    except Exception as e:  # noqa: BLE001 - report any unpickling failure with the file name
        raise ConversionError("cannot read checkpoint '%s': %s" % (path, e))
    if isinstance(ckpt, dict) and "state_dict" in ckpt:
        ckpt = ckpt["state_dict"]
    if not isinstance(ckpt, dict):
        raise ConversionError("checkpoint '%s' holds no state_dict (got %s)" % (path, type(ckpt).__name__))
    for key, value in ckpt.items():
        if not torch.is_tensor(value):
            raise ConversionError("checkpoint '%s': state_dict entry '%s' is not a tensor" % (path, key))
    return ckpt


def convert(ckpt_path, out_path, num_heads=None, head_dim=64, ist_input_size=256):
    import torch
    state = load_state_dict(ckpt_path)
    source = {k: (list(v.shape), dtype_name(v)) for k, v in state.items()}
    architecture, entries = plan(source, num_heads, head_dim, ist_input_size)
    tensors = {}
    for key, name, _, dtype in entries:
        t = state[key].detach().cpu()
        t = t.to(torch.float32) if dtype == "float32" else t.to(torch.int64)
        tensors[name] = t.contiguous().clone()
    provenance = {
        "source": os.path.basename(ckpt_path),
        "source_sha256": sha256_file(ckpt_path),
        "converter": "python/convert_checkpoint.py",
        "torch_version": torch.__version__,
        "num_source_tensors": len(state),
    }
    meta = {"architecture": architecture, "provenance": provenance}
    data = {"format": FORMAT, "version": VERSION, "meta": json.dumps(meta), "tensors": tensors}
    tmp = out_path + ".tmp"
    torch.save(data, tmp)
    os.replace(tmp, out_path)
    return architecture, entries


def dry_run(keys_json):
    with open(keys_json) as f:
        listing = json.load(f)
    source = {k["name"]: (list(k["shape"]), k["dtype"]) for k in listing["keys"]}
    if len(source) != len(listing["keys"]):
        raise ConversionError("'%s' lists duplicate keys" % keys_json)
    return plan(source)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", nargs="?", help="official Lightning checkpoint (gigaPose_v1.ckpt)")
    parser.add_argument("output", nargs="?", help="weight file to write (e.g. gigapose_v1.gpw)")
    parser.add_argument("--num-heads", type=int, default=None,
                        help="ViT attention heads (default embed_dim / --head-dim)")
    parser.add_argument("--head-dim", type=int, default=64, help="ViT head width used to infer the heads (64)")
    parser.add_argument("--ist-input-size", type=int, default=256,
                        help="ISTNet backbone resize target (configs/model/ist_net/resnet.yaml: 256)")
    parser.add_argument("--dry-run-keys", metavar="KEYS_JSON",
                        help="check the mapping on a key listing (gigapose_checkpoint_keys.json), no tensors")
    parser.add_argument("--report", metavar="JSON", help="write the mapping (architecture, names, shapes) as JSON")
    args = parser.parse_args(argv)
    try:
        if args.dry_run_keys:
            architecture, entries = dry_run(args.dry_run_keys)
        else:
            if not args.checkpoint or not args.output:
                parser.error("checkpoint and output are required (or use --dry-run-keys)")
            architecture, entries = convert(args.checkpoint, args.output, args.num_heads, args.head_dim,
                                            args.ist_input_size)
    except ConversionError as e:
        print("convert_checkpoint: error: %s" % e, file=sys.stderr)
        return 1
    if args.report:
        report = {"architecture": architecture, "num_tensors": len(entries),
                  "tensors": [{"source": k, "name": n, "shape": s, "dtype": t} for k, n, s, t in entries]}
        with open(args.report, "w") as f:
            json.dump(report, f, indent=1)
    print("convert_checkpoint: %d tensors mapped; architecture %s%s" % (
        len(entries), json.dumps(architecture), "" if args.dry_run_keys else " -> " + args.output))
    return 0


if __name__ == "__main__":
    sys.exit(main())
