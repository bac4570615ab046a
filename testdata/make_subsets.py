#!/usr/bin/python3
"""Makes the in-repository reference fixtures (testdata/reference/, testdata/bop_metrics/) from ../shared.

Every number in the files written here is an unchanged output (or input) of the official code, as stored in
../shared/fixtures (see testdata/README.md and the two copied READMEs for what each file holds):

* copies, byte for byte: fixtures/bop_metrics/** and four small files of fixtures/reference/;
* subsets (fewer samples, templates or channels) of three large fixtures of fixtures/reference/, each a plain dict
  str -> Tensor saved with torch.save, like the originals. Every tensor is either an original tensor or a slice of
  one; two kinds of 0/1 or k/255 values are stored as uint8, and the script checks that the decoding the tests
  use gives back the original float32 numbers bit for bit. `subset.*` entries say which slices were kept.

Usage (Debian's python3 with python3-torch 1.13, the version that wrote the originals):
  /usr/bin/python3 testdata/make_subsets.py            # (re)write testdata/ from ../shared
  /usr/bin/python3 testdata/make_subsets.py --check    # compare testdata/ with what ../shared gives; exit 77 if
                                                       # ../shared is absent, 1 on any difference
The shared folder is GIGAPOSE_SHARED_DIR if set, else ../shared beside the repository (or --shared DIR).
"""

import argparse
import hashlib
import os
import shutil
import sys
import tempfile

try:
    import torch
except ImportError:  # reported by main()
    torch = None

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TESTDATA = os.path.join(REPO, "testdata")

# Byte-for-byte copies: (source relative to the shared folder, destination relative to testdata/).
COPIES = [
    ("fixtures/reference/README.md", "reference/README.md"),
    ("fixtures/reference/ransac_pose.pt", "reference/ransac_pose.pt"),
    ("fixtures/reference/losses.pt", "reference/losses.pt"),
    ("fixtures/reference/template_poses_level1.json", "reference/template_poses_level1.json"),
    ("fixtures/reference/gigapose_checkpoint_keys.json", "reference/gigapose_checkpoint_keys.json"),
]
COPY_TREES = [("fixtures/bop_metrics", "bop_metrics")]

# Unrelated templates kept per object in the matching subset, beside the retrieved and the related ones.
MATCHING_DISTRACTORS = 4
# Crop channels kept (0 = R, a random k/255 value per pixel: every index of the nearest-neighbour map shows).
CROP_CHANNELS = [0]


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def own(t):
    """A contiguous tensor owning exactly its storage (torch.save writes the whole storage of a view)."""
    return t.contiguous().clone()


def to_uint8_exact(t, denominator):
    """t (float32, values k / denominator with integer k in 0..255) as uint8 k; checks the decoding is exact."""
    assert t.dtype == torch.float32
    k = torch.round(t * denominator)
    assert k.min().item() >= 0 and k.max().item() <= 255
    u = k.to(torch.uint8)
    decoded = u.to(torch.float32) / denominator  # what the tests compute (IEEE float32 division)
    assert torch.equal(decoded, t), "uint8 encoding would change a value"
    return own(u)


def ist_net_subset(src):
    """ist_net.pt: every weight, config and pair output; the backbone input/intermediates of image 0 only."""
    d = torch.load(src)
    out = {}
    for k, v in d.items():
        if k.startswith("state.") or k.startswith("cfg.") or k.startswith("pairs.") or \
                k.startswith("forward.") or k.startswith("inference."):
            out[k] = own(v)
    out["input"] = own(d["input"][0:1])
    out["backbone.layer4_out"] = own(d["backbone.layer4_out"][0:1])
    out["features"] = own(d["features"])  # both images: the pairs use image 0 and image 1
    out["subset.input_images"] = torch.tensor([0], dtype=torch.int64)
    return out


def crop_subset(src):
    """crop.pt: all three images and boxes, channel CROP_CHANNELS only, k/255 values stored as uint8 k."""
    d = torch.load(src)
    ch = torch.tensor(CROP_CHANNELS, dtype=torch.int64)
    out = {}
    for k in ("boxes", "M", "cfg.target_size", "debug.scale"):
        out[k] = own(d[k])
    n = d["boxes"].shape[0]
    for i in range(n):
        out["image_%d" % i] = to_uint8_exact(d["image_%d" % i].index_select(0, ch), 255.0)
    out["images_out"] = to_uint8_exact(d["images_out"].index_select(1, ch), 255.0)
    out["subset.channels"] = own(ch)
    out["subset.uint8_denominator"] = torch.tensor(255.0, dtype=torch.float64)
    return out


def matching_subset(src):
    """matching.pt: both detections; per object the retrieved + related templates and a few unrelated ones;
    template masks at the 16 x 16 pixels the official nearest reduction reads; query masks complete (uint8)."""
    d = torch.load(src)
    labels = d["labels"]
    n_obj, n_tpl = d["template_feats"].shape[0], d["template_feats"].shape[1]
    keep = []
    for o in range(n_obj):
        ids = set()
        for b in range(labels.shape[0]):
            if labels[b].item() - 1 == o:
                ids |= set(d["out.id_src"][b].tolist()) | set(d["gen.related_ids"][b].tolist())
        keep.append(ids)
    size = max(len(ids) for ids in keep) + MATCHING_DISTRACTORS
    for o in range(n_obj):
        others = [i for i in range(n_tpl) if i not in keep[o]]
        need = size - len(keep[o])
        step = len(others) // need
        keep[o] = sorted(keep[o] | set(others[::step][:need]))
        assert len(keep[o]) == size
    ids = torch.tensor(keep, dtype=torch.int64)  # n_obj x size, original template ids

    out = {}
    for k in ("labels", "tar_feat", "out.id_src", "out.score_src", "out.score_pts", "out.tar_pts", "out.src_pts",
              "debug.tar_mask_16"):
        out[k] = own(d[k])
    for k, v in d.items():
        if k.startswith("cfg.") or k.startswith("gen."):
            out[k] = own(v)
    out["tar_mask"] = to_uint8_exact(d["tar_mask"], 1.0)
    out["template_feats"] = own(torch.stack([d["template_feats"][o].index_select(0, ids[o]) for o in range(n_obj)]))
    # The masks the kept templates use, renumbered, at pixels (14 i, 14 j): PyTorch's nearest 224 -> 16 reads
    # exactly those (source index floor(dst * 224 / 16)).
    mask_index = torch.stack([d["template_mask_index"][o].index_select(0, ids[o]) for o in range(n_obj)])
    used = sorted(set(mask_index.flatten().tolist()))
    renumber = {m: i for i, m in enumerate(used)}
    image_size, grid = d["cfg.image_size"].item(), d["tar_feat"].shape[-1]
    stride = image_size // grid
    bank = d["template_mask_bank"].index_select(0, torch.tensor(used, dtype=torch.int64))
    out["template_mask_bank"] = own(bank[:, 0::stride, 0::stride])
    out["template_mask_index"] = torch.tensor([[renumber[m] for m in row] for row in mask_index.tolist()],
                                              dtype=torch.int64)
    src16 = d["debug.src_masks_16"]
    obj_of = [labels[b].item() - 1 for b in range(labels.shape[0])]
    out["debug.src_masks_16"] = own(torch.stack([src16[b].index_select(0, ids[obj_of[b]])
                                                 for b in range(labels.shape[0])]))
    # The sampled bank is the harness's 16 x 16 reduction of every kept template (a check of the claim above).
    for b, o in enumerate(obj_of):
        sampled = out["template_mask_bank"][out["template_mask_index"][o]]
        assert torch.equal(sampled, out["debug.src_masks_16"][b]), "pixel (14 i, 14 j) sampling"
    out["subset.template_ids"] = ids
    out["subset.template_mask_bank_ids"] = torch.tensor(used, dtype=torch.int64)
    out["subset.template_mask_bank_stride"] = torch.tensor(stride, dtype=torch.int64)
    return out


SUBSETS = [
    ("fixtures/reference/ist_net.pt", "reference/ist_net_subset.pt", ist_net_subset),
    ("fixtures/reference/crop.pt", "reference/crop_subset.pt", crop_subset),
    ("fixtures/reference/matching.pt", "reference/matching_subset.pt", matching_subset),
]


def write_all(shared, out_dir):
    for src, dst in COPIES:
        os.makedirs(os.path.dirname(os.path.join(out_dir, dst)), exist_ok=True)
        shutil.copyfile(os.path.join(shared, src), os.path.join(out_dir, dst))
    for src, dst in COPY_TREES:
        target = os.path.join(out_dir, dst)
        if os.path.exists(target):
            shutil.rmtree(target)
        shutil.copytree(os.path.join(shared, src), target, copy_function=shutil.copyfile)
        for root, dirs, files in os.walk(target):  # the shared folder is read-only; the copies need not be
            for name in dirs:
                os.chmod(os.path.join(root, name), 0o755)
            for name in files:
                os.chmod(os.path.join(root, name), 0o644)
    for src, dst, make in SUBSETS:
        path = os.path.join(out_dir, dst)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        torch.save(make(os.path.join(shared, src)), path)


def same_tensor_dicts(a_path, b_path):
    a, b = torch.load(a_path), torch.load(b_path)
    if type(a) is not dict or type(b) is not dict:
        return "not a plain dict"
    if sorted(a) != sorted(b):
        return "keys differ: %s" % sorted(set(a) ^ set(b))
    for k in a:
        if a[k].dtype != b[k].dtype or a[k].shape != b[k].shape or not torch.equal(a[k], b[k]):
            return "entry %s differs" % k
    return None


def check(shared):
    problems = []
    with tempfile.TemporaryDirectory() as tmp:
        write_all(shared, tmp)
        for root, _, files in os.walk(tmp):
            for name in files:
                rel = os.path.relpath(os.path.join(root, name), tmp)
                ours = os.path.join(TESTDATA, rel)
                if not os.path.exists(ours):
                    problems.append("missing in testdata/: " + rel)
                elif rel.endswith("_subset.pt"):
                    why = same_tensor_dicts(os.path.join(tmp, rel), ours)
                    if why:
                        problems.append(rel + ": " + why)
                elif sha256(ours) != sha256(os.path.join(root, name)):
                    problems.append(rel + ": differs from the shared file")
    for src, dst, _ in SUBSETS:
        print("%s  %s (source of %s)" % (sha256(os.path.join(shared, src)), src, dst))
    for p in problems:
        print("DIFFERENCE: " + p)
    print("testdata/ %s ../shared" % ("differs from" if problems else "matches"))
    return 1 if problems else 0


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--shared", default=os.environ.get("GIGAPOSE_SHARED_DIR",
                                                           os.path.join(os.path.dirname(REPO), "shared")))
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args()
    if torch is None:
        print("needs python3-torch (Debian: apt-get install python3-torch)")
        return 77 if args.check else 1
    if not os.path.isdir(os.path.join(args.shared, "fixtures")):
        print("needs the shared folder with fixtures/ (../shared or GIGAPOSE_SHARED_DIR); not found at "
              + args.shared)
        return 77 if args.check else 1
    if args.check:
        return check(args.shared)
    write_all(args.shared, TESTDATA)
    for src, dst, _ in SUBSETS:
        print("%s  %s -> testdata/%s (%d bytes)" % (sha256(os.path.join(args.shared, src)), src, dst,
                                                     os.path.getsize(os.path.join(TESTDATA, dst))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
