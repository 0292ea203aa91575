// TFLite flatbuffers (face_prior/tflite/tflite_model.h) and their import onto OpenCV DNN
// (face_prior/tflite/tflite_importer.h): a model that parses is imported. Seeds are small models
// written by SerializeTfliteModel; the fetched MediaPipe models are not used (large, and not ours
// to copy).

#include "face_prior/tflite/tflite_importer.h"
#include "fuzz/fuzz_target.h"
#include "tests/testing/tflite_test_util.h"

namespace dpface::fuzz {

std::vector<std::string> SeedInputs() {
  tflite_testing::ModelBuilder b;
  const int input = b.Activation({1, 4, 4, 2}, "input");
  b.model().inputs = {input};
  const int weights = b.Float16Dequantized({3, 3, 3, 2}, tflite_testing::Random(54, 1), "w");
  const int conv = b.Activation({1, 2, 2, 3}, "conv");
  TfliteOptions& options = b.Op(tflite_op::kConv2d, {input, weights, -1}, {conv});
  options.stride_h = options.stride_w = 2;
  options.activation = TfliteActivation::kRelu;
  const int flat = b.Activation({1, 12}, "flat");
  b.Op(tflite_op::kReshape, {conv}, {flat}).new_shape = {1, 12};
  b.model().outputs = {flat};
  return {SerializeTfliteModel(b.model()), SerializeTfliteModel(tflite_testing::SmallModel())};
}

int TestOneInput(const std::string& input) {
  return ParsesOrThrowsInputError([&] {
    const TfliteModel model = ParseTfliteModel(input, "input.tflite");
    const TfliteNet net(model);
    std::string content =
        StrCat(model.tensors.size(), " tensors, ", model.operators.size(), " operators; input");
    for (const int size : net.input_shape()) content += StrCat(" ", size);
    for (size_t k = 0; k < net.output_shapes().size(); ++k) {
      content += StrCat("; output ", net.output_names()[k]);
      for (const int size : net.output_shapes()[k]) content += StrCat(" ", size);
    }
    return content;
  });
}

}  // namespace dpface::fuzz

DPFACE_FUZZ_ENTRY_POINT
