#include "util/models.h"

#include <cstdlib>

#include "util/error.h"

namespace dpface {

fs::path ModelsDir() {
  const char* value = std::getenv("DPFACE_MODELS_DIR");
  if (value != nullptr && *value != '\0') return fs::path(value);
  return fs::path(DPFACE_MODELS_DIR);
}

fs::path SharedDataDir() {
  const char* value = std::getenv("DPFACE_SHARED_DIR");
  if (value != nullptr && *value != '\0') return fs::path(value) / "data";
  return fs::path(DPFACE_SHARED_DIR) / "data";
}

fs::path RequireModelFile(const std::string& name) {
  const fs::path path = ModelsDir() / name;
  std::error_code error;
  if (!fs::is_regular_file(path, error)) {
    throw InputError(StrCat("model file ", path.string(),
                            " is missing (run scripts/setup.sh, or set DPFACE_MODELS_DIR to the "
                            "folder that holds it)"));
  }
  return path;
}

}  // namespace dpface
