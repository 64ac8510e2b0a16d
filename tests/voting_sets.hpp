// A voting set shared by the baselines' tests and the persistence tests.
#pragma once
#include <vector>

#include "util/rng.hpp"
#include "wm/voting.hpp"

namespace wmscene::test {

// Experiment-4-like: target = Object1 and Object3.
inline std::vector<wm::VotingImage> experiment4(uint64_t seed) {
  util::Rng rng(seed);
  std::vector<wm::VotingImage> im;
  for (int i = 0; i < 80; ++i) {
    wm::VotingImage v;
    v.target = i < 40;
    const int kind = v.target ? 0 : 1 + int(rng.below(3));  // non-target: one, other, neither
    if (kind == 0 || kind == 1) v.percepts.push_back("Object1");
    if (kind == 0 || kind == 2) v.percepts.push_back("Object3");
    if (rng.bernoulli(0.9)) v.percepts.push_back("Object9");
    if (rng.bernoulli(0.7)) v.percepts.push_back("Object10");
    im.push_back(v);
  }
  return im;
}

}  // namespace wmscene::test
