// The automatic reconstructor's options and resume keys (the end-to-end runs are in
// tests/automatic_reconstructor_test.cc).
#include "colmap_ext/controllers/automatic_reconstructor_options.h"

#include <gtest/gtest.h>

#include "util/error.h"
#include "util/option_manager.h"

namespace dpface {
namespace {

bool StartsWith(const std::string& text, const std::string& prefix) {
  return text.compare(0, prefix.size(), prefix) == 0;
}

// A value of the option's type that differs from `value`.
std::string ChangedValue(const std::string& type, const nlohmann::json& value) {
  if (type == "bool") return value.get<bool>() ? "0" : "1";
  if (type == "int") return std::to_string(value.get<int>() + 1);
  if (type == "float") return std::to_string(value.get<double>() * 1.5 + 0.25);
  if (type == "text") return value.get<std::string>() + "_changed";
  // A choice: another one of "a|b|c".
  std::string choice;
  for (size_t start = 0; start <= type.size();) {
    const size_t end = std::min(type.find('|', start), type.size());
    choice = type.substr(start, end - start);
    if (choice != value.get<std::string>()) return choice;
    start = end + 1;
  }
  ADD_FAILURE() << "no other choice in " << type;
  return choice;
}

TEST(AutomaticReconstructorOptions, DefaultsAreValid) {
  AutomaticReconstructorOptions options;
  options.image_path = "images";
  options.workspace_path = "ws";
  EXPECT_NO_THROW(options.Check());
}

void ExpectUsageErrorNaming(const AutomaticReconstructorOptions& options, const std::string& flag) {
  try {
    options.Check();
    ADD_FAILURE() << "accepted";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find(flag), std::string::npos) << error.what();
  }
}

TEST(AutomaticReconstructorOptions, TheRefinementFaceSizeIsCheckedAndNamed) {
  AutomaticReconstructorOptions options;
  options.image_path = "images";
  options.workspace_path = "ws";
  EXPECT_EQ(options.fpr_max_face_size_px, 160);
  options.fpr_max_face_size_px = 0;
  EXPECT_NO_THROW(options.Check());
  options.fpr_max_face_size_px = -1;
  ExpectUsageErrorNaming(options, "--FacePoseRefinement.max_face_size_px");
}

TEST(AutomaticReconstructorOptions, RangeErrorsNameTheFlag) {
  AutomaticReconstructorOptions options;
  options.image_path = "images";
  options.workspace_path = "ws";
  options.num_fpr_iterations = 99;
  ExpectUsageErrorNaming(options, "--FacePoseRefinement.num_iterations");
}

// Every option of the command line reaches ToJson under its name, and each stage's key follows
// exactly the options that stage depends on: change each option once and see which keys move.
TEST(AutomaticReconstructorOptions, ResumeKeysFollowEveryOption) {
  AutomaticReconstructorOptions defaults;
  OptionManager names("automatic_reconstructor");
  AddAutomaticReconstructorOptions(&names, &defaults);
  const nlohmann::json default_json = defaults.ToJson();
  ASSERT_EQ(default_json.size(), names.Names().size());
  const nlohmann::json landmarks0 = LandmarkStageOptions(defaults);
  const nlohmann::json first0 = IterationStageOptions(defaults, 0);
  const nlohmann::json later0 = IterationStageOptions(defaults, 2);
  int num_checked = 0;
  for (const std::string& name : names.Names()) {
    SCOPED_TRACE(name);
    AutomaticReconstructorOptions options;
    OptionManager manager("automatic_reconstructor");
    AddAutomaticReconstructorOptions(&manager, &options);
    manager.Set(name, ChangedValue(manager.Type(name), default_json.at(name)));
    ASSERT_NE(options.ToJson().at(name), default_json.at(name));

    const bool run_wide = name == "workspace_path" || name == "overwrite" ||
                          name == "num_threads" || name == "log_level" ||
                          StartsWith(name, "InputCheck.") ||
                          (name.size() > 12 && name.substr(name.size() - 12) == ".num_threads");
    const bool after_iterations =
        StartsWith(name, "MeshRefiner.") || StartsWith(name, "Nostrils.") ||
        StartsWith(name, "Scale.") || StartsWith(name, "ReportPage.") ||
        StartsWith(name, "Texture.");
    const bool iteration_count = name == "FacePoseRefinement.num_iterations" ||
                                 name == "FacePoseRefinement.min_landmark_shift_px" ||
                                 name == "FacePoseRefinement.with_bundle_adjustment";
    const bool refinement_only = StartsWith(name, "FacePoseRefinement.") && !iteration_count &&
                                 name != "FacePoseRefinement.max_face_size_px";
    const bool affects_iterations = !run_wide && !after_iterations && !iteration_count;

    EXPECT_EQ(LandmarkStageOptions(options) != landmarks0, StartsWith(name, "FaceDetection."));
    EXPECT_EQ(IterationStageOptions(options, 0) != first0, affects_iterations && !refinement_only);
    EXPECT_EQ(IterationStageOptions(options, 2) != later0, affects_iterations);
    ++num_checked;
  }
  EXPECT_GT(num_checked, 150);
}

TEST(AutomaticReconstructorOptions, ToJsonUsesTheCommandLineNames) {
  AutomaticReconstructorOptions options;
  options.fit.huber_mm = 0.7;
  options.refine = false;
  const nlohmann::json json = options.ToJson();
  EXPECT_EQ(json.at("ModelFit.huber_mm").get<double>(), 0.7);
  EXPECT_FALSE(json.at("MeshRefiner.enabled").get<bool>());
  EXPECT_EQ(json.at("PatchMatchStereo.warm_start_num_iterations").get<int>(), 1);
}

}  // namespace
}  // namespace dpface
