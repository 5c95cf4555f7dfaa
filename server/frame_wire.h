// Frames serialised once, when generated, and messages assembled from those bytes: a frame sent
// to a stream (or re-sent on resume) is never copied into a message object and serialised again.
// The assembled bytes are exactly what the generated code writes for the same
// tdbn.v1.StreamMotionResponse, so clients see no difference.
#ifndef TDBN_SERVER_FRAME_WIRE_H_
#define TDBN_SERVER_FRAME_WIRE_H_

#include <cstdint>
#include <memory>
#include <string>

#include "absl/types/span.h"
#include "tdbn/v1/motion_service.pb.h"

namespace tdbn::server {

// A generated frame as a session keeps it: its index and its serialised tdbn.v1.Frame.
struct EncodedFrame {
  int64_t index = 0;
  std::string wire;
};

using SharedFrame = std::shared_ptr<const EncodedFrame>;

// Parses an EncodedFrame back into a message (tests, tools; the server never needs to).
v1::Frame DecodeFrame(const EncodedFrame& frame);

// Appends StreamMotionResponse{frames: FrameChunk{frames, lag_ms}} to `out`.
void AppendFrameChunkResponse(absl::Span<const SharedFrame> frames, double lag_ms,
                              std::string* out);

// One slot's part of an attach_many message: frames[begin, end) of the span given alongside.
struct SlotRange {
  uint32_t slot = 0;
  double lag_ms = 0;
  size_t begin = 0;
  size_t end = 0;
};

// Appends StreamMotionResponse{session_frames: SessionFrames{chunks: one SlotChunk per range}}.
void AppendSessionFramesResponse(absl::Span<const SlotRange> slots,
                                 absl::Span<const SharedFrame> frames, std::string* out);

}  // namespace tdbn::server

#endif  // TDBN_SERVER_FRAME_WIRE_H_
