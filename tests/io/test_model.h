// A small, hand-built, fully consistent model for file-format tests: every field set, values drawn
// from a seeded generator so that a lost or swapped value shows up.
#ifndef TDBN_TESTS_IO_TEST_MODEL_H_
#define TDBN_TESTS_IO_TEST_MODEL_H_

#include "core/model/model.h"

namespace tdbn::io::testing {

model::Model MakeTestModel();

// EXPECTs every field of `actual` equal to `expected` (bit-exact floats).
void ExpectModelsEqual(const model::Model& expected, const model::Model& actual);

}  // namespace tdbn::io::testing

#endif  // TDBN_TESTS_IO_TEST_MODEL_H_
