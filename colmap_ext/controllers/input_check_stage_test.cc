// When the overlap probe runs (NeedsOverlapProbe): a view without image matches to any view it
// was matched with, not a pair without matches among views that match others.
#include "colmap_ext/controllers/input_check_stage.h"

#include <gtest/gtest.h>

#include <vector>

namespace dpface {
namespace {

InputPairCheck Pair(const std::string& a, const std::string& b, int num_matches) {
  InputPairCheck pair;
  pair.image_a = a;
  pair.image_b = b;
  pair.matched = true;
  pair.num_matches = num_matches;
  pair.num_candidates = 100;
  return pair;
}

TEST(NeedsOverlapProbe, TwoViewsWithoutMatchesProbe) {
  const AutomaticReconstructorOptions options;
  EXPECT_TRUE(NeedsOverlapProbe(options, {Pair("a", "b", 0)}));
  EXPECT_FALSE(NeedsOverlapProbe(options, {Pair("a", "b", 12)}));
}

TEST(NeedsOverlapProbe, AnOppositePairAmongMatchedViewsDoesNot) {
  const AutomaticReconstructorOptions options;
  // a-c have no matches, but both match b: the views overlap through b.
  EXPECT_FALSE(NeedsOverlapProbe(options, {Pair("a", "b", 40), Pair("b", "c", 35),
                                           Pair("a", "c", 0)}));
  // c matches nothing it was matched with.
  EXPECT_TRUE(NeedsOverlapProbe(options, {Pair("a", "b", 40), Pair("b", "c", 0),
                                          Pair("a", "c", 0)}));
}

TEST(NeedsOverlapProbe, OffWhenTheChecksOrTheProbeAreOff) {
  AutomaticReconstructorOptions options;
  options.input_check.enabled = false;
  EXPECT_FALSE(NeedsOverlapProbe(options, {Pair("a", "b", 0)}));
  options = AutomaticReconstructorOptions();
  options.input_check.probe_face_size_px = 0;
  EXPECT_FALSE(NeedsOverlapProbe(options, {Pair("a", "b", 0)}));
  // Pairs that were not matched, or the same file twice, say nothing about overlap.
  InputPairCheck unmatched = Pair("a", "b", 0);
  unmatched.matched = false;
  EXPECT_FALSE(NeedsOverlapProbe(AutomaticReconstructorOptions(), {unmatched}));
  InputPairCheck same = Pair("a", "b", 0);
  same.identical_files = true;
  EXPECT_FALSE(NeedsOverlapProbe(AutomaticReconstructorOptions(), {same}));
}

}  // namespace
}  // namespace dpface
