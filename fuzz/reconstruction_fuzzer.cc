// COLMAP sparse models, binary and text (colmap_ext/scene/reconstruction.h). The input's first
// byte picks the form ('B' binary, anything else text); the rest holds cameras, images and
// points3D, separated by kFileSeparator. A model that reads must have int-sized cameras, and is
// validated as its callers do (Validate may throw Error for inconsistent ids: that is its contract,
// so it is caught here).

#include "colmap_ext/scene/reconstruction.h"
#include "fuzz/fuzz_target.h"

namespace dpface::fuzz {
namespace {

colmap::Reconstruction SmallModel() {
  colmap::Reconstruction model;
  colmap::Camera camera;
  camera.camera_id = 1;
  camera.model = colmap::CameraModel::kSimpleRadial;
  camera.width = 640;
  camera.height = 480;
  camera.params = {500, 320, 240, 0.01};
  model.cameras[1] = camera;
  camera.camera_id = 2;
  camera.model = colmap::CameraModel::kOpenCV;
  camera.params = {500, 510, 320, 240, 0.01, -0.002, 0.001, 0.0005};
  model.cameras[2] = camera;
  for (uint32_t id : {1u, 2u}) {
    colmap::Image image;
    image.image_id = id;
    image.camera_id = id;
    image.name = id == 1 ? "a.png" : "b c.png";
    image.cam_from_world = Rigid3d(Eigen::Quaterniond(0.9, 0.1 * id, 0.2, 0.1), {1, 2, 300});
    for (uint64_t k = 0; k < 3; ++k) {
      colmap::Point2D point;
      point.xy = Eigen::Vector2d(100.5 + k, 200.25 * id);
      point.point3D_id = k < 2 ? 10 + k : colmap::kInvalidPoint3DId;
      image.points2D.push_back(point);
    }
    model.images[id] = image;
  }
  for (uint64_t k = 0; k < 2; ++k) {
    colmap::Point3D point;
    point.xyz = Eigen::Vector3d(k, -2.5, 301);
    point.color << 10, 20, 30;
    point.error = 0.5;
    point.track = {{1, static_cast<uint32_t>(k)}, {2, static_cast<uint32_t>(k)}};
    model.points3D[10 + k] = point;
  }
  return model;
}

const char* const kBinaryNames[] = {"cameras.bin", "images.bin", "points3D.bin"};
const char* const kTextNames[] = {"cameras.txt", "images.txt", "points3D.txt"};

}  // namespace

std::vector<std::string> SeedInputs() {
  const colmap::Reconstruction model = SmallModel();
  const fs::path folder = ScratchDirectory() / "seed_model";
  fs::create_directories(folder);
  model.WriteBinary(folder);
  model.WriteText(folder);
  std::vector<std::string> binary, text;
  for (int k = 0; k < 3; ++k) {
    binary.push_back(ReadFileToString(folder / kBinaryNames[k]));
    text.push_back(ReadFileToString(folder / kTextNames[k]));
  }
  fs::remove_all(folder);
  return {"B" + JoinFiles(binary), "T" + JoinFiles(text)};
}

int TestOneInput(const std::string& input) {
  const bool binary = !input.empty() && input[0] == 'B';
  const std::vector<std::string> files = SplitFiles(input.substr(input.empty() ? 0 : 1), 3);
  const fs::path folder = ScratchDirectory() / "model";
  fs::remove_all(folder);
  fs::create_directories(folder);
  for (int k = 0; k < 3; ++k) {
    WriteScratchFile(StrCat("model/", binary ? kBinaryNames[k] : kTextNames[k]), files[k]);
  }
  return ParsesOrThrowsInputError([&] {
    colmap::Reconstruction model;
    model.Read(folder);
    // Sizes are used as int downstream: a reader must reject what does not fit (a text WIDTH of
    // -1 once read as 2^64 - 1).
    for (const auto& [id, camera] : model.cameras) {
      DPFACE_CHECK(camera.width <= INT32_MAX && camera.height <= INT32_MAX, "camera ", id, " is ",
                   camera.width, "x", camera.height);
    }
    std::string validated = "consistent";
    try {
      model.Validate();
    } catch (const InputError&) {
      throw;
    } catch (const Error&) {
      validated = "inconsistent ids";
    }
    std::string content = StrCat(model.cameras.size(), " cameras, ", model.images.size(),
                                 " images, ", model.points3D.size(), " points3D (", validated, ")");
    for (const auto& [id, camera] : model.cameras) {
      content += StrCat("; camera ", id, " ", CameraModelName(camera.model), " ", camera.width, "x",
                        camera.height);
    }
    for (const auto& [id, image] : model.images) {
      content +=
          StrCat("; image ", id, " ", image.name, " with ", image.points2D.size(), " points2D");
    }
    return content;
  });
}

}  // namespace dpface::fuzz

DPFACE_FUZZ_ENTRY_POINT
