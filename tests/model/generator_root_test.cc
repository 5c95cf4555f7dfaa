// Frames without the channel vector (GeneratorOptions::fill_channels off, as the server runs):
// the same joint angles and the same root path, on a real root-motion model.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "core/model/generator.h"
#include "tests/common/test_model.h"

namespace tdbn::model {
namespace {

TEST(GeneratorRootTest, FramesWithoutChannelsCarryTheSameAnglesAndRootPath) {
  const auto model = testing::WalkRunModel();
  ASSERT_TRUE(model->layout.root_motion);
  ASSERT_FALSE(model->skeleton.bones.empty());
  GeneratorOptions with = ModelGeneratorOptions(*model);
  with.seed = 9;
  with.start_clip = "walk";
  GeneratorOptions without = with;
  without.fill_channels = false;
  absl::StatusOr<Generator> a = Generator::Create(model, with);
  absl::StatusOr<Generator> b = Generator::Create(model, without);
  ASSERT_TRUE(a.ok() && b.ok());
  const VectorF walk = *ControlPattern(*model, Named("walk"));
  const VectorF run = *ControlPattern(*model, Named("run"));
  // The second pair goes through a batch, mixing both settings in one step.
  absl::StatusOr<Generator> c = Generator::Create(model, with);
  absl::StatusOr<Generator> d = Generator::Create(model, without);
  ASSERT_TRUE(c.ok() && d.ok());
  BatchStepper batch;
  Frame fa, fb;
  std::vector<Frame> fcd(2);
  double turned = 0;
  for (int t = 0; t < 240; ++t) {
    const VectorF& control = t < 120 ? walk : run;
    ASSERT_TRUE(a->Step(control, &fa).ok());
    ASSERT_TRUE(b->Step(control, &fb).ok());
    Generator* both[] = {&*c, &*d};
    const VectorF controls[] = {control, control};
    ASSERT_TRUE(batch.Step(both, controls, absl::MakeSpan(fcd)).ok());
    for (const Frame* f : {&fb, &fcd[1]}) {
      ASSERT_EQ(f->joint_angles_deg.size(), fa.joint_angles_deg.size());
      ASSERT_EQ(std::memcmp(f->joint_angles_deg.data(), fa.joint_angles_deg.data(),
                            fa.joint_angles_deg.size() * sizeof(float)),
                0)
          << "frame " << t;
      // Bit-equal: the same arithmetic, not merely close.
      ASSERT_EQ(f->root_position, fa.root_position) << "frame " << t;
      ASSERT_EQ(f->root_heading_deg, fa.root_heading_deg) << "frame " << t;
      EXPECT_TRUE(f->channels.empty());
    }
    EXPECT_EQ(fa.channels.size(), fcd[0].channels.size());
    EXPECT_EQ(fa.root_position, fcd[0].root_position);
    turned = std::max(turned, std::abs(fa.root_heading_deg));
  }
  EXPECT_FALSE(fa.channels.empty());
  // The root really travelled, so the comparison covered a path, not a point at the origin.
  EXPECT_GT(std::hypot(fa.root_position.x(), fa.root_position.z()), 100.0)
      << fa.root_position.transpose();
  std::printf("root after 6 s: (%.1f, %.1f) ASF units, |heading| up to %.1f deg\n",
              fa.root_position.x(), fa.root_position.z(), turned);
}

}  // namespace
}  // namespace tdbn::model
