#pragma once

// The error protocol of the paper's authors, which follows NoW (Sanyal et al., "Learning to
// Regress 3D Face Shape and Expression from an Image without 3D Supervision", CVPR 2019) as used
// by Kumar et al., "Disjoint Pose and Shape for 3D Face Reconstruction", ICCV-W 2023:
//
//  1. Crop the ground truth around the nose, from its 468 MediaPipe-topology landmarks:
//       c = nose_bottom + 0.3 (nose_bridge - nose_bottom),
//       r = 1.4 (|outer eye corners| + |nose_bridge - nose_bottom|) / 2,
//     keeping the GT vertices within r of c.
//  2. Initial alignment of the prediction to the GT: Umeyama Procrustes (Umeyama, "Least-squares
//     estimation of transformation parameters between two point patterns", TPAMI 1991) on 7
//     landmarks (eye corners 33, 133, 362, 263; nose tip 1; mouth corners 61, 291) when both
//     sides have landmarks; otherwise the prediction's vertex centroid is moved onto the GT's.
//  3. ICP: every cropped GT point takes its closest point on the prediction's triangles; the
//     closest `icp_trim_fraction` of the pairs give one Gauss-Newton step of point-to-plane
//     alignment (Chen and Medioni, "Object modelling by registration of multiple range images",
//     1992; with a scale unknown for the similarity variant); repeat until the trimmed RMS
//     changes by less than `icp_tolerance_mm`.
//  4. Error of every cropped GT point = its distance to the closest point on the aligned
//     prediction's triangles (mm, GT units). Reported: mean (the paper's "MSE"), median, M90
//     (90th percentile).
//  5. The same errors per ring of the crop radius and per anatomical region (eval/face_regions.h),
//     when the GT has landmarks: the border (the outer ring: jaw line, cheeks towards the ears,
//     under the chin) is where a mean hides most.
// Two variants side by side: "similarity" (steps 2-3 estimate a scale: comparable with the paper)
// and "rigid" (no scale: metric scale counts). The prediction is moved; the GT never is, so the
// errors are in GT millimetres.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "util/file.h"
#include "util/mesh.h"

namespace dpface {

struct EvaluatorOptions {
  // Crop centre: nose_bottom + crop_center_fraction * (nose_bridge - nose_bottom).
  double crop_center_fraction = 0.3;
  // Crop radius = crop_radius_factor * (outer-eye distance + nose length) / 2.
  double crop_radius_factor = 1.4;
  // Maximum ICP iterations per variant (0: the initial alignment only).
  int icp_iterations = 100;
  // Fraction of the closest correspondences kept by each ICP step, in (0, 1].
  double icp_trim_fraction = 0.9;
  // ICP stops when the trimmed RMS distance changes by less than this (mm).
  double icp_tolerance_mm = 1e-6;
  // Plausible face width of both meshes (mm): outside it the units are probably wrong.
  double min_face_width_mm = 80;
  double max_face_width_mm = 300;
  // Error at which the error map saturates to yellow (mm).
  double error_map_max_mm = 3.0;
  // Threads (<= 0: all).
  int num_threads = -1;

  // Throws UsageError naming the field and value.
  void Check() const;
};

// Landmarks in MediaPipe's 468 topology (N x 3, mm); empty when not available.
struct EvaluationLandmarks {
  RowMatrixX3d ground_truth;  // needed for the crop; without them the whole GT is scored
  RowMatrixX3d predicted;     // with GT landmarks: 7-point initial alignment
};

// The errors of one part of the crop (a ring or a region).
struct ErrorGroup {
  std::string name;  // e.g. "0.85-1.00" or "chin_jaw"
  int num_points = 0;
  double mean_mm = 0;
  double median_mm = 0;
  double m90_mm = 0;
  double fraction_over_2mm = 0;  // of the group's points
  double share_of_error = 0;     // the group's summed error / the crop's summed error
};

struct AlignmentMetrics {
  std::string variant;  // "similarity" or "rigid"
  double mean_mm = 0;
  double median_mm = 0;
  double m90_mm = 0;
  double scale = 1;  // estimated scale of the prediction (1 for rigid)
  // gt_frame_point = scale * rotation * prediction_point + translation
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  int icp_iterations = 0;      // ICP iterations run
  std::vector<double> errors_mm;  // per cropped GT vertex (EvaluationResult::cropped_vertices)
  // Per ring (kNumCropRings) and per region (kNumFaceRegions); empty without GT landmarks.
  std::vector<ErrorGroup> rings;
  std::vector<ErrorGroup> regions;
};

struct EvaluationResult {
  std::string initial_alignment;  // "landmarks" or "centroid"
  Eigen::Vector3d crop_center = Eigen::Vector3d::Zero();  // mm, GT frame
  double crop_radius_mm = 0;                               // 0: no crop (no GT landmarks)
  std::vector<int> cropped_vertices;  // GT vertex indices that are scored
  // Per cropped vertex, with GT landmarks (else empty): its ring (CropRing of its distance from
  // crop_center over crop_radius_mm) and its FaceRegion.
  std::vector<int> vertex_rings;
  std::vector<int> vertex_regions;
  AlignmentMetrics similarity;
  AlignmentMetrics rigid;

  // One line: "similarity mean 1.07 median 0.83 M90 2.27 mm | rigid mean ... (N points)".
  std::string Summary() const;
  // The similarity errors per ring and per region, one line each (none without GT landmarks).
  std::vector<std::string> BreakdownLines() const;
  nlohmann::json ToJson() const;
};

// Width of a mesh as the evaluator checks it (mm): the middle one of the three extents of its
// vertices along their principal axes.
double FaceWidthMm(const TriangleMesh& mesh);

// Scores `predicted` against `ground_truth`. Throws InputError on an empty mesh, a mesh without
// triangles, a mesh whose width (FaceWidthMm) is outside [min_face_width_mm, max_face_width_mm],
// landmarks that are not 468 x 3, or a crop with fewer than 100 GT vertices.
EvaluationResult EvaluateFace(const TriangleMesh& predicted, const TriangleMesh& ground_truth,
                              const EvaluatorOptions& options,
                              const EvaluationLandmarks& landmarks = {});

// Writes into `folder`: metrics.json (with the rings and regions), errors.csv (GT vertex,
// similarity_mm, rigid_mm, ring, region), cdf.csv (error_mm, fraction of points under similarity
// and rigid alignment), cdf.svg, the error maps error_map_similarity.png and error_map_rigid.png
// (the GT seen from the front, +z, coloured blue at 0 mm to yellow at >= error_map_max_mm; grey
// outside the crop), and error_mesh.ply: the cropped GT surface (the triangles whose three vertices
// are scored) with the similarity error as vertex colours (the same ramp) and the properties
// `float error_mm` (similarity), `float error_rigid_mm`, `uchar ring` and `uchar region` (the
// indices of CropRingName / FaceRegion; 255 without GT landmarks) — MeshLab and the report page
// show it.
void WriteEvaluation(const fs::path& folder, const EvaluationResult& result,
                     const TriangleMesh& ground_truth, const EvaluatorOptions& options);

// Blue (0) -> yellow (>= max_mm) colour ramp, RGB in [0, 1].
Eigen::Vector3d ErrorColor(double error_mm, double max_mm);

}  // namespace dpface
