// A small walk/run Temporal DBN trained once per test process from real CMU subject-35 clips, so
// server tests exercise real generation (not a stub) in a few seconds.
#ifndef TDBN_TESTS_COMMON_TEST_MODEL_H_
#define TDBN_TESTS_COMMON_TEST_MODEL_H_

#include <memory>
#include <string>
#include <vector>

#include "core/model/model.h"

namespace tdbn::testing {

// Controls "walk" and "run" (gait parameter). Aborts the test binary if the data cannot be read.
std::shared_ptr<const model::Model> WalkRunModel();

// Index of the joint channel "bone.dof" (e.g. "rtibia.rx") in the model's layout, or -1.
int ChannelIndex(const model::Model& model, const std::string& name);

// Peak-to-peak range of `values` (after dropping the first `skip`).
double Range(const std::vector<float>& values, int skip = 0);

}  // namespace tdbn::testing

#endif  // TDBN_TESTS_COMMON_TEST_MODEL_H_
