#include "colmap_ext/controllers/iteration_record.h"

#include <glog/logging.h>

#include "face_prior/landmarks.h"
#include "util/error.h"

namespace dpface {
namespace {

nlohmann::json ImagePoseToJson(const ImagePose& view) {
  nlohmann::json json;
  json["image"] = view.image;
  json["width"] = view.width;
  json["height"] = view.height;
  const Eigen::Quaterniond& q = view.cam_from_world.rotation;
  json["qvec_wxyz"] = {q.w(), q.x(), q.y(), q.z()};
  const Eigen::Vector3d& t = view.cam_from_world.translation;
  json["tvec_mm"] = {t.x(), t.y(), t.z()};
  json["focal_length_px"] = view.focal_length_px;
  json["focal_source"] = FocalSourceName(view.focal_source);
  json["focal_relative_sigma"] = view.focal_relative_sigma;
  json["principal_point_px"] = {view.principal_point_px.x(), view.principal_point_px.y()};
  json["landmarks_px"] = nlohmann::json::array();
  for (const Eigen::Vector2d& p : view.landmarks_px) json["landmarks_px"].push_back({p.x(), p.y()});
  return json;
}

ImagePose ImagePoseFromJson(const nlohmann::json& json) {
  ImagePose view;
  view.success = true;
  view.image = json.at("image").get<std::string>();
  view.width = json.at("width").get<int>();
  view.height = json.at("height").get<int>();
  const auto& q = json.at("qvec_wxyz");
  const auto& t = json.at("tvec_mm");
  view.cam_from_world =
      Rigid3d(Eigen::Quaterniond(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(),
                                 q[3].get<double>()),
              Eigen::Vector3d(t[0].get<double>(), t[1].get<double>(), t[2].get<double>()));
  view.focal_length_px = json.at("focal_length_px").get<double>();
  const std::string source = json.value("focal_source", std::string("none"));
  for (FocalSource known : {FocalSource::kUser, FocalSource::kExif, FocalSource::kPreviousIteration,
                            FocalSource::kEstimated, FocalSource::kDefault}) {
    if (source == FocalSourceName(known)) view.focal_source = known;
  }
  view.focal_relative_sigma = json.value("focal_relative_sigma", 0.0);
  view.principal_point_px = {json.at("principal_point_px")[0].get<double>(),
                             json.at("principal_point_px")[1].get<double>()};
  for (const auto& p : json.at("landmarks_px")) {
    view.landmarks_px.emplace_back(p[0].get<double>(), p[1].get<double>());
  }
  return view;
}

// The known cameras as resolved (ImageReader.camera_params or the contents of camera_path): a
// changed cameras file under the same path is a changed input.
nlohmann::json KnownCamerasStamp(const colmap::KnownCameras& known) {
  nlohmann::json stamp = nlohmann::json::object();
  for (const auto& [image, camera] : known.by_image) {
    stamp[image] = {{"model", colmap::CameraModelName(camera.model)},
                    {"size", {camera.width, camera.height}},
                    {"params", camera.params}};
  }
  return stamp;
}

// A finished fit as FitSummary::CoefficientsJson wrote it (success: it was saved).
FitSummary FitFromCoefficients(const nlohmann::json& json, const RowMatrixX3d& vertices) {
  FitSummary fit;
  fit.success = true;
  fit.vertices = vertices;
  const auto vector = [](const nlohmann::json& values) {
    Eigen::VectorXd v(values.size());
    for (size_t i = 0; i < values.size(); ++i) v[i] = values[i].get<double>();
    return v;
  };
  fit.identity = vector(json.at("identity"));
  fit.expression = vector(json.at("expression"));
  fit.points_from_model.scale = json.at("scale").get<double>();
  Eigen::Matrix3d rotation;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rotation(r, c) = json.at("rotation")[r][c].get<double>();
  }
  fit.points_from_model.rigid =
      Rigid3d(Eigen::Quaterniond(rotation), vector(json.at("translation")).head<3>());
  return fit;
}

}  // namespace

nlohmann::json IterationRecord::ToJson() const {
  nlohmann::json done;
  done["views"] = nlohmann::json::array();
  for (const ImagePose& view : views) done["views"].push_back(ImagePoseToJson(view));
  done["landmark_shift_px"] = landmark_shift_px;
  done["num_fused_points"] = num_fused_points;
  done["mean_reprojection_error_px"] = mean_reprojection_error_px;
  done["bundle_adjusted"] = bundle_adjusted;
  done["stereo_highpass_sigma_px"] = stereo_highpass_sigma_px;
  return done;
}

IterationRecord IterationRecord::FromJson(const nlohmann::json& json) {
  IterationRecord record;
  for (const auto& view : json.at("views")) record.views.push_back(ImagePoseFromJson(view));
  record.landmark_shift_px = json.value("landmark_shift_px", 0.0);
  record.num_fused_points = json.value("num_fused_points", 0);
  record.mean_reprojection_error_px = json.value("mean_reprojection_error_px", 0.0);
  record.bundle_adjusted = json.value("bundle_adjusted", false);
  record.stereo_highpass_sigma_px = json.value("stereo_highpass_sigma_px", 0.0);
  return record;
}

StageKey IterationKey(const AutomaticReconstructorOptions& options, int k,
                      const StageKey& landmark_key, const nlohmann::json& photo_stamps,
                      const colmap::KnownCameras& known_cameras) {
  return MakeStageKey({{"options", IterationStageOptions(options, k)},
                       {"landmarks", landmark_key.hash},
                       {"photos", photo_stamps},
                       {"cameras", KnownCamerasStamp(known_cameras)}});
}

void SaveIteration(const Workspace& workspace, int k, const StageKey& key,
                   const FinishedIteration& finished, const colmap::Reconstruction& reconstruction,
                   const TriangleMesh& face, const fs::path& fused_ply) {
  const fs::path iteration_dir = workspace.Iteration(k);
  CreateDirectories(iteration_dir);
  colmap::WriteSparseModel(reconstruction, iteration_dir / "sparse");
  WritePly(iteration_dir / "face.ply", face);
  // The result iteration's deformation and texture use the stereo of its own poses.
  AtomicWriteWith(iteration_dir / "fused.ply", [&](const fs::path& temporary) {
    fs::copy_file(fused_ply, temporary, fs::copy_options::overwrite_existing);
  });
  WriteLandmarks3d(iteration_dir / "landmarks3d.json", finished.fitted_landmarks);
  WriteJson(iteration_dir / "fit.json", finished.fit.ToJson());
  WriteJson(iteration_dir / "coefficients.json", finished.fit.CoefficientsJson());
  workspace.MarkFinished(iteration_dir / "done.json", key, finished.record.ToJson());  // last
}

std::optional<IterationRecord> ReadIterationRecord(const Workspace& workspace, int k,
                                                   const StageKey& key) {
  const fs::path done_file = workspace.Iteration(k) / "done.json";
  if (!workspace.IsFinished(done_file, key, StrCat("iteration ", k))) return std::nullopt;
  return IterationRecord::FromJson(ReadJson(done_file));
}

std::optional<FinishedIteration> LoadFinishedIteration(const Workspace& workspace, int k,
                                                       IterationRecord record,
                                                       const MorphableModel& model) {
  const fs::path iteration_dir = workspace.Iteration(k);
  const TriangleMesh face = ReadMesh(iteration_dir / "face.ply");
  if (face.vertices.rows() != model.mean.rows()) return std::nullopt;
  FinishedIteration finished;
  finished.record = std::move(record);
  finished.fitted_landmarks = EmbedLandmarks(model.mediapipe468, face.vertices, model.faces);
  // The fit, so that the next iteration's fit starts from it as after an uninterrupted run.
  finished.fit.vertices = face.vertices;
  const fs::path coefficients = iteration_dir / "coefficients.json";
  if (fs::exists(coefficients)) {
    finished.fit = FitFromCoefficients(ReadJson(coefficients), face.vertices);
  }
  return finished;
}

}  // namespace dpface
