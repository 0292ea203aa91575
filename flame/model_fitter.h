#pragma once

// Fitting a morphable model (flame/morphable_model.h) to 3D points with normals (e.g. COLMAP's
// fused.ply, mm) and, optionally, to landmarks: robust ICP over a similarity (or rigid)
// transform plus identity and expression coefficients.
//
// Unknowns: points_from_model = (s, R, t) and coefficients a (identity), b (expression). A model
// point x(a, b) (a barycentric point on the model surface) maps to y = s R x(a, b) + t in the
// points' frame. Each outer iteration re-finds correspondences: every point p_i (a seeded random
// subset of at most max_points) takes its closest point y_i on the posed model's fitting region
// (k-d tree, flame/mesh_query.h) and is dropped when that closest point lies on the region's
// boundary, is farther than max_distance_mm, its normal disagrees with the point's normal
// (cos < min_normal_cosine, when normals are given), or is among the trim_fraction farthest.
// With those M correspondences fixed (triangle + barycentric coordinates), Gauss-Newton steps
// (IRLS for the Huber loss, dense normal equations, ~7 + K unknowns) minimise
//
//   E = 1/M sum_i rho_h( n_i . (y_i - p_i) )                       point-to-plane, Huber scale h
//     + w_pt / M sum_i |y0_i - p_i|^2                              point-to-point (pose only)
//     + lambda_id |a|^2 + lambda_ex |b|^2                          Gaussian priors (sigma units)
//     + w_l3 / L sum_l |y_l - q_l|^2 / sigma_l3^2                  3D landmarks q_l (optional)
//     + w_l2 / (L V) sum_v,l |pi_v(y_l) - u_vl|^2 / sigma_l2^2     2D landmarks in V views
//
// where n_i is the model's (interpolated vertex) normal at y_i, y_l the model's embedded landmark
// l (model.mediapipe468), pi_v the pinhole projection of view v. Units: mm, mm^2 for the priors'
// weights (lambda: the mean squared residual that one unit of |a|^2 costs), px for 2D landmarks.
// y0_i is the model point for the shape at the start of the outer iteration: the point-to-point
// term constrains only the pose (it stops the similarity sliding along the face), while shape
// follows the normals (a shape change moves surface points tangentially, which point-to-point
// would wrongly penalise). Expression coefficients are clamped to the model's
// [expression_min, expression_max] after each step (ICT's blendshapes: [0, 1]).
// Coarse to fine: the first num_rigid_iterations move only the rotation and translation (the
// scale joins with the shape: the modes span size too, and a scale fitted to the mean shape alone
// keeps a size difference the prior would not charge for); the number of modes then grows
// geometrically from initial_mode_fraction to all over num_coarse_iterations. Without shape
// modes every iteration fits the full similarity.
//
// A fit is reported as failed (success = false, with the reason in message; its vertices are
// still filled for inspection) when it diverges (non-finite values), keeps fewer than
// min_correspondences, ends with a median point-to-plane residual above max_median_residual_mm,
// leaves the scale range [min_scale, max_scale], needs coefficients far outside the prior
// (RMS of a above max_coefficient_rms), or when the matched points are flat (RMS distance from
// their best-fit plane below min_relief_mm: a wall has no face shape, and a flexible model can
// bend itself onto one).
//
// Speed: correspondences and normal equations are O(M K^2); with max_points = 4000 and ~150 modes
// a fit takes well under a second on two cores (scripts/bench_fit.sh).

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "flame/fit_options.h"
#include "flame/morphable_model.h"
#include "util/mesh.h"
#include "util/rigid3d.h"

namespace dpface {

// x -> scale * (R x) + t.
struct Similarity3d {
  double scale = 1.0;
  Rigid3d rigid;  // rotation R and translation t (t is not scaled)

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return scale * (rigid.rotation * x) + rigid.translation;
  }
  RowMatrixX3d Apply(const RowMatrixX3d& points) const;
};

// Weighted least-squares similarity (Umeyama, TPAMI 1991) with target ~ result * source; rows with
// a non-finite value in either matrix are skipped. Throws InputError with fewer than 3 valid rows.
Similarity3d EstimateSimilarity(const RowMatrixX3d& source, const RowMatrixX3d& target,
                                bool estimate_scale = true);

// An explicit start; without one the fit starts from the 3D landmarks (similarity of the mean
// shape's landmarks to them) if given, else from the identity rotation, scale 1 and the
// translation that aligns the centroid of the region's front-facing mean vertices with the
// centroid of the points.
struct FitInitialization {
  Similarity3d points_from_model;
  Eigen::VectorXd identity;    // may be empty (zeros)
  Eigen::VectorXd expression;  // may be empty (zeros)
};

struct FitIteration {
  int iteration = 0;
  int num_identity = 0;             // modes active
  int num_expression = 0;
  int num_correspondences = 0;
  double mean_abs_residual_mm = 0;  // point-to-plane, over the correspondences kept
  double median_abs_residual_mm = 0;
  double rms_residual_mm = 0;
  double energy = 0;                // E above, after the iteration's steps
  double scale = 1;
};

struct FitSummary {
  bool success = false;
  std::string message;              // why it failed, or a one-line summary
  Eigen::VectorXd identity;         // all model modes (unused ones 0)
  Eigen::VectorXd expression;
  Similarity3d points_from_model;   // y = s R x + t
  RowMatrixX3d vertices;            // N x 3 fitted model in the points' frame, mm
  std::vector<FitIteration> iterations;
  int num_input_points = 0;
  int num_points_used = 0;          // the subset
  int num_correspondences = 0;      // in the last iteration
  double identity_rms = 0;          // RMS of the fitted identity coefficients (sigma units)
  double relief_mm = 0;             // RMS distance of the matched points from their best plane
  double time_s = 0;

  // The fitted mesh (vertices in the points' frame and the model's triangles).
  TriangleMesh Mesh(const MorphableModel& model) const;
  // Report: success, message, transform, per-iteration residuals, counts, time.
  nlohmann::json ToJson() const;
  // {"identity": [...], "expression": [...], "scale", "rotation" (3x3), "translation"}.
  nlohmann::json CoefficientsJson() const;
};

// Fits `model` to `points_mm` (P x 3; `normals` P x 3 unit vectors or empty). Throws InputError on
// bad input (no points, NaNs, mismatched sizes, a region the model lacks, landmarks without the
// model's 468 embedding); a fit that does not converge is returned with success = false.
FitSummary FitModel(const MorphableModel& model, const RowMatrixX3d& points_mm,
                    const RowMatrixX3d& normals, const FitOptions& options,
                    const FitLandmarks& landmarks = {},
                    const FitInitialization* initialization = nullptr);

// FitModel for several fits of one model and region: what depends on them alone (the region's
// mesh and boundary, the basis rows of the region and of the landmark embedding; ~60 ms for the
// default model, mostly gathering 3n x 180 basis rows) is built once. `model` must outlive the
// fitter. Fit() is FitModel() with options.region equal to the fitter's region.
class ModelFitter {
 public:
  // Throws InputError for a region the model lacks or one without triangles.
  ModelFitter(const MorphableModel& model, const std::string& region);
  ~ModelFitter();
  ModelFitter(const ModelFitter&) = delete;
  ModelFitter& operator=(const ModelFitter&) = delete;

  FitSummary Fit(const RowMatrixX3d& points_mm, const RowMatrixX3d& normals,
                 const FitOptions& options, const FitLandmarks& landmarks = {},
                 const FitInitialization* initialization = nullptr) const;

 private:
  struct Parts;
  const MorphableModel& model_;
  std::string region_name_;
  std::unique_ptr<const Parts> parts_;
};

}  // namespace dpface
