#!/usr/bin/python3
"""Records measured inference recommendations in a gigapose weight file (src/gigapose/nn/weight_file.h).

A weight file's provenance may recommend how the commands run it (GigaPoseNetworks::Load, PoseEstimator):
  "inference_dtype": "bf16" | "fp32"   the networks' precision (--force-fp32 overrides it);
  "query_rotations": N                 in-plane rotated query crops (PoseEstimatorOptions::query_rotations = 0
                                       follows it; --query_rotations 1 gives the reference's single crop);
  "canonical_inplane": N | true | false  the canonical second pass with N canonical crops (true = 1; false = 0
                                       = off; PoseEstimatorOptions::canonical_inplane = -1 follows it;
                                       --canonical_inplane 0 turns it off);
  "coarse_improvements": true | false  ransac.refine_translation + recovery.correct_off_axis
                                       (PoseEstimatorOptions::coarse_improvements = -1 follows it;
                                       --coarse_improvements 0 turns them off);
  "angle_search": N                    the coarse in-plane angle search over N angles, which replaces the
                                       query_rotations ring (PoseEstimatorOptions::angle_search = -1 follows it;
                                       --angle_search 0 turns it off).
Set them only after measuring (docs/MODEL.md says which measurement stands behind the shipped file's values);
converted official checkpoints carry none and run as the reference does. The tensors are copied unchanged.

Usage (Debian's python3 with python3-torch, as python/convert_checkpoint.py):
  /usr/bin/python3 scripts/set_weight_recommendations.py IN.gpw OUT.gpw --inference-dtype bf16 \
      --query-rotations 8 --note "docs/MODEL.md, Precision and In-plane invariance (2026-12-17)"
  /usr/bin/python3 scripts/set_weight_recommendations.py IN.gpw --show
"""

import argparse
import json
import os
import sys

FORMAT = "gigapose-weights"


def load(path):
    import torch
    try:
        data = torch.load(path, map_location="cpu")
    except Exception as e:  # noqa: BLE001 - report any unpickling failure with the file name
        sys.exit("%s: not a readable weight file: %s" % (path, e))
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        sys.exit("%s: not a %s file" % (path, FORMAT))
    return data


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("input")
    parser.add_argument("output", nargs="?")
    parser.add_argument("--inference-dtype", choices=["bf16", "fp32", "none"])
    parser.add_argument("--query-rotations", type=int, help="1..64, or 0 to remove the recommendation")
    parser.add_argument("--canonical-inplane",
                        help="recommend the canonical second pass: on (1 crop), off, a number of canonical crops "
                             "(1..16, 0 = off), or none to remove the recommendation")
    parser.add_argument("--coarse-improvements", choices=["on", "off", "none"],
                        help="recommend the coarse improvements (on / off), or remove the recommendation (none)")
    parser.add_argument("--angle-search", type=int, help="2..64 angles, or 0 to remove the recommendation")
    parser.add_argument("--note", help="where the measurement behind the recommendations is written down")
    parser.add_argument("--show", action="store_true", help="print the file's provenance and exit")
    args = parser.parse_args(argv)

    data = load(args.input)
    meta = json.loads(data["meta"])
    provenance = meta.setdefault("provenance", {})
    if args.show:
        print(json.dumps(provenance, indent=2))
        return 0
    if not args.output:
        parser.error("OUT.gpw is required unless --show")
    if args.inference_dtype == "none":
        provenance.pop("inference_dtype", None)
    elif args.inference_dtype:
        provenance["inference_dtype"] = args.inference_dtype
    if args.query_rotations is not None:
        if not 0 <= args.query_rotations <= 64:
            parser.error("--query-rotations must be in [0, 64], got %d" % args.query_rotations)
        if args.query_rotations == 0:
            provenance.pop("query_rotations", None)
        else:
            provenance["query_rotations"] = args.query_rotations
    if args.canonical_inplane == "none":
        provenance.pop("canonical_inplane", None)
    elif args.canonical_inplane in ("on", "off"):
        provenance["canonical_inplane"] = args.canonical_inplane == "on"
    elif args.canonical_inplane is not None:
        if not args.canonical_inplane.isdigit() or not 0 <= int(args.canonical_inplane) <= 16:
            parser.error("--canonical-inplane must be on, off, none or a count in [0, 16], got %r"
                         % args.canonical_inplane)
        provenance["canonical_inplane"] = int(args.canonical_inplane)
    if args.coarse_improvements == "none":
        provenance.pop("coarse_improvements", None)
    elif args.coarse_improvements:
        provenance["coarse_improvements"] = args.coarse_improvements == "on"
    if args.angle_search is not None:
        if args.angle_search != 0 and not 2 <= args.angle_search <= 64:
            parser.error("--angle-search must be 0 or in [2, 64], got %d" % args.angle_search)
        if args.angle_search == 0:
            provenance.pop("angle_search", None)
        else:
            provenance["angle_search"] = args.angle_search
    if args.note:
        provenance["recommendations_measured_in"] = args.note
    data["meta"] = json.dumps(meta)
    import torch
    tmp = args.output + ".tmp"
    torch.save(data, tmp)
    os.replace(tmp, args.output)
    print(json.dumps(provenance, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
