// Messages assembled from serialised frames are byte for byte what the generated code writes for
// the same StreamMotionResponse (so every client parses them as it always did), including the
// edge cases of proto3's encoding: slot 0 and lag 0 left out, -0.0 kept, empty frames and chunks,
// and lengths that need multi-byte varints.
#include "server/frame_wire.h"

#include <memory>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace tdbn::server {
namespace {

v1::Frame MakeFrame(int64_t index, int channels) {
  v1::Frame f;
  f.set_index(index);
  f.set_timestamp_ns(index * 25000000);
  f.set_server_time_unix_ns(1700000000000000000 + index);
  f.mutable_control()->set_named(index % 2 ? "run" : "walk");
  v1::ControlWeight* w = f.add_control_weights();
  w->set_name("walk");
  w->set_weight(0.25f);
  for (int c = 0; c < channels; ++c) f.add_joint_angles_deg(0.5f * c - static_cast<float>(index));
  f.mutable_root()->mutable_position()->set_x(1.5);
  f.mutable_root()->set_heading_deg(-30);
  f.set_perturbed(index % 3 == 0);
  return f;
}

SharedFrame Encode(const v1::Frame& f) {
  auto e = std::make_shared<EncodedFrame>();
  e->index = f.index();
  f.SerializeToString(&e->wire);
  return e;
}

TEST(FrameWireTest, FrameChunkResponseIsWhatProtobufWrites) {
  for (int n : {0, 1, 3, 64}) {
    for (double lag : {0.0, 1.25, -0.0, 1e-300}) {
      std::vector<SharedFrame> frames;
      v1::StreamMotionResponse expected;
      v1::FrameChunk* chunk = expected.mutable_frames();
      for (int i = 0; i < n; ++i) {
        const v1::Frame f = MakeFrame(100 + i, 59);
        frames.push_back(Encode(f));
        *chunk->add_frames() = f;
      }
      chunk->set_lag_ms(lag);
      std::string got = "prefix";  // appends
      AppendFrameChunkResponse(frames, lag, &got);
      EXPECT_EQ(got, "prefix" + expected.SerializeAsString()) << n << " frames, lag " << lag;
    }
  }
}

TEST(FrameWireTest, SessionFramesResponseIsWhatProtobufWrites) {
  // Slots 0 (left out on the wire), 1 and a large one; an empty range; a range long enough that
  // the chunk's length takes three varint bytes.
  const std::vector<std::pair<uint32_t, int>> slots = {{0, 2}, {1, 0}, {4095, 1}, {7, 300}};
  std::vector<SharedFrame> frames;
  std::vector<SlotRange> ranges;
  v1::StreamMotionResponse expected;
  v1::SessionFrames* sf = expected.mutable_session_frames();
  int64_t index = 0;
  for (const auto& [slot, count] : slots) {
    SlotRange r{slot, slot * 0.5, frames.size(), 0};
    v1::SlotChunk* sc = sf->add_chunks();
    sc->set_slot(slot);
    v1::FrameChunk* chunk = sc->mutable_chunk();
    for (int i = 0; i < count; ++i) {
      const v1::Frame f = MakeFrame(index++, 59);
      frames.push_back(Encode(f));
      *chunk->add_frames() = f;
    }
    chunk->set_lag_ms(r.lag_ms);
    r.end = frames.size();
    ranges.push_back(r);
  }
  std::string got;
  AppendSessionFramesResponse(ranges, frames, &got);
  ASSERT_GT(got.size(), 1u << 14);  // lengths of 2^14 and more take three varint bytes
  EXPECT_EQ(got, expected.SerializeAsString());
  v1::StreamMotionResponse parsed;
  ASSERT_TRUE(parsed.ParseFromString(got));
  EXPECT_EQ(parsed.session_frames().chunks(3).chunk().frames(299).index(), index - 1);
}

TEST(FrameWireTest, AnEmptyFrameAndAnEmptyMessageStillParse) {
  std::vector<SharedFrame> frames = {std::make_shared<EncodedFrame>()};  // index 0: no bytes
  std::string got;
  AppendFrameChunkResponse(frames, 0, &got);
  v1::StreamMotionResponse parsed;
  ASSERT_TRUE(parsed.ParseFromString(got));
  ASSERT_EQ(parsed.frames().frames_size(), 1);
  EXPECT_EQ(parsed.frames().frames(0).index(), 0);
  got.clear();
  AppendSessionFramesResponse({}, {}, &got);
  ASSERT_TRUE(parsed.ParseFromString(got));
  EXPECT_TRUE(parsed.has_session_frames());
  EXPECT_EQ(parsed.session_frames().chunks_size(), 0);
}

TEST(FrameWireTest, DecodeFrameRoundTrips) {
  const v1::Frame f = MakeFrame(42, 59);
  const v1::Frame back = DecodeFrame(*Encode(f));
  EXPECT_EQ(back.SerializeAsString(), f.SerializeAsString());
  EXPECT_EQ(back.joint_angles_deg_size(), 59);
}

}  // namespace
}  // namespace tdbn::server
