#pragma once

// The BOP'19 evaluation of a results CSV file against a BOP dataset, with everything the evaluator needs set up:
// the models_eval meshes (MSSD / MSPD points) and the project's OpenGL renderer for VSD (eval/bop19_evaluator.h).
// `gigapose bop-eval` and the Python API (gigapose.bop.evaluate) call it.
//
// The report (JSON): dataset, split, results, AR, AR_VSD / AR_MSSD / AR_MSPD (the computed ones), scores.<error>
// {AR, thresholds, taus (VSD), recalls, tp_counts, targets_count, obj_recalls {obj_id: {mean_recall, recalls,
// targets}}}, average_time_per_image, rows_total, rows_evaluated, rows_ignored, rows_ignored_by_reason,
// ignored_rows, targets, seconds {errors, scoring, total}.

#include <string>

#include <nlohmann/json.hpp>

#include "gigapose/eval/bop19_evaluator.h"

namespace gigapose {

struct BopEvaluationRequest {
  std::string dataset_dir;        // camera.json, models_eval/, <split>/
  std::string results_path;       // BOP results CSV
  std::string split = "test";
  std::string targets_path;       // empty = <dataset>/test_targets_bop19.json
  Bop19Options options;           // error types, VSD delta, thresholds
};

// The request as its two front ends state it: the error types as comma-separated text ("vsd,mssd,mspd",
// ParseBopErrorTypes), the VSD delta in mm and the MSPD image width (0 = the dataset's camera.json); the other
// Bop19Options keep the BOP'19 values.
BopEvaluationRequest MakeBopEvaluationRequest(const std::string& dataset_dir, const std::string& results_path,
                                              const std::string& split, const std::string& targets_path,
                                              const std::string& error_types, double vsd_delta, int image_width);

nlohmann::json EvaluateBopResultsFile(const BopEvaluationRequest& request);

}  // namespace gigapose
