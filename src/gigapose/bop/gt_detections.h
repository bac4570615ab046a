#pragma once

// CNOS-format detections made from a BOP dataset's ground truth: one detection per GT instance whose visible
// fraction (scene_gt_info visib_fract) is above `min_visible_fraction`, with its visible mask (mask_visib/) as a
// COCO RLE, the tight box of that mask, score 1 and time 0. The setting the issue measurements call "masks
// rendered from the GT poses as detections": pose accuracy without detector errors. `gigapose bop-gt-detections`
// writes them (bop/detections.h WriteDetections).

#include <vector>

#include "gigapose/bop/bop_dataset.h"
#include "gigapose/bop/detections.h"

namespace gigapose {

// Over the images of `targets` (each image once), or every image of every scene when `targets` is empty.
std::vector<BopDetection> DetectionsFromGroundTruth(const BopDataset& dataset, const std::vector<BopTarget>& targets,
                                                    double min_visible_fraction = 0.1);

}  // namespace gigapose
