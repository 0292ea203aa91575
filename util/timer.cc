#include "util/timer.h"

#include <glog/logging.h>

#include <iomanip>

namespace dpface {

void LogHeading(const std::string& heading, int verbosity) {
  VLOG(verbosity) << "==== " << heading << " ====";
}

double LogElapsed(const Timer& timer, const std::string& what, int verbosity) {
  const double seconds = timer.ElapsedSeconds();
  VLOG(verbosity) << what << " took " << std::fixed << std::setprecision(3) << seconds << " s";
  return seconds;
}

}  // namespace dpface
