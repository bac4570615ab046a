#pragma once

// Test helper (header-only, tests only): training options that draw small pairs of procedural boxes, for the
// train layer's tests (seconds per pair on 2 cores).

#include "gigapose/train/trainer.h"

namespace gigapose::testing {

// mesh_source "boxes" (8 boxes from the seed), 320 x 240 renders, the object 70-140 px wide; seed 3.
inline TrainOptions SmallBoxPairsOptions() {
  TrainOptions o;
  o.mesh_source = "boxes";
  o.sampler.width = 320;
  o.sampler.height = 240;
  o.sampler.fx_min = 250;
  o.sampler.fx_max = 500;
  o.sampler.object_size_min_px = 70;
  o.sampler.object_size_max_px = 140;
  o.sampler.max_offset_px = 40;
  o.seed = 3;
  return o;
}

}  // namespace gigapose::testing
