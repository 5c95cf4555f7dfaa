#include "server/frame_wire.h"

#include <cstring>

namespace tdbn::server {
namespace {

// Wire types (protobuf encoding).
constexpr uint32_t kLengthDelimited = 2;
constexpr uint32_t kFixed64 = 1;
constexpr uint32_t kVarint = 0;

constexpr uint32_t Tag(int field, uint32_t wire_type) {
  return (static_cast<uint32_t>(field) << 3) | wire_type;
}

size_t VarintSize(uint64_t v) {
  size_t n = 1;
  while (v >= 0x80) {
    v >>= 7;
    ++n;
  }
  return n;
}

void AppendVarint(uint64_t v, std::string* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>(v | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}

void AppendDouble(double d, std::string* out) {
  uint64_t bits;
  std::memcpy(&bits, &d, sizeof bits);
  for (int i = 0; i < 8; ++i) out->push_back(static_cast<char>(bits >> (8 * i)));  // little endian
}

// Like the generated code: a double field equal to +0.0 is left out (proto3).
bool HasDouble(double d) {
  uint64_t bits;
  std::memcpy(&bits, &d, sizeof bits);
  return bits != 0;
}

size_t FieldSize(int field, size_t payload) {
  return VarintSize(Tag(field, kLengthDelimited)) + VarintSize(payload) + payload;
}

// FrameChunk{frames, lag_ms}: its size, and the bytes.
size_t FrameChunkSize(absl::Span<const SharedFrame> frames, double lag_ms) {
  size_t size = 0;
  for (const SharedFrame& f : frames)
    size += FieldSize(v1::FrameChunk::kFramesFieldNumber, f->wire.size());
  if (HasDouble(lag_ms)) size += VarintSize(Tag(v1::FrameChunk::kLagMsFieldNumber, kFixed64)) + 8;
  return size;
}

void AppendFrameChunk(absl::Span<const SharedFrame> frames, double lag_ms, std::string* out) {
  for (const SharedFrame& f : frames) {
    AppendVarint(Tag(v1::FrameChunk::kFramesFieldNumber, kLengthDelimited), out);
    AppendVarint(f->wire.size(), out);
    out->append(f->wire);
  }
  if (HasDouble(lag_ms)) {
    AppendVarint(Tag(v1::FrameChunk::kLagMsFieldNumber, kFixed64), out);
    AppendDouble(lag_ms, out);
  }
}

size_t SlotChunkSize(const SlotRange& r, absl::Span<const SharedFrame> frames) {
  size_t size = 0;
  if (r.slot != 0)
    size += VarintSize(Tag(v1::SlotChunk::kSlotFieldNumber, kVarint)) + VarintSize(r.slot);
  // The chunk is a set sub-message: present (even if empty), as the generated code writes it.
  size += FieldSize(v1::SlotChunk::kChunkFieldNumber,
                    FrameChunkSize(frames.subspan(r.begin, r.end - r.begin), r.lag_ms));
  return size;
}

}  // namespace

v1::Frame DecodeFrame(const EncodedFrame& frame) {
  v1::Frame out;
  out.ParseFromString(frame.wire);
  return out;
}

void AppendFrameChunkResponse(absl::Span<const SharedFrame> frames, double lag_ms,
                              std::string* out) {
  const size_t chunk = FrameChunkSize(frames, lag_ms);
  out->reserve(out->size() + FieldSize(v1::StreamMotionResponse::kFramesFieldNumber, chunk));
  AppendVarint(Tag(v1::StreamMotionResponse::kFramesFieldNumber, kLengthDelimited), out);
  AppendVarint(chunk, out);
  AppendFrameChunk(frames, lag_ms, out);
}

void AppendSessionFramesResponse(absl::Span<const SlotRange> slots,
                                 absl::Span<const SharedFrame> frames, std::string* out) {
  size_t session_frames = 0;
  for (const SlotRange& r : slots) {
    session_frames += FieldSize(v1::SessionFrames::kChunksFieldNumber, SlotChunkSize(r, frames));
  }
  out->reserve(out->size() +
               FieldSize(v1::StreamMotionResponse::kSessionFramesFieldNumber, session_frames));
  AppendVarint(Tag(v1::StreamMotionResponse::kSessionFramesFieldNumber, kLengthDelimited), out);
  AppendVarint(session_frames, out);
  for (const SlotRange& r : slots) {
    const absl::Span<const SharedFrame> range = frames.subspan(r.begin, r.end - r.begin);
    AppendVarint(Tag(v1::SessionFrames::kChunksFieldNumber, kLengthDelimited), out);
    AppendVarint(SlotChunkSize(r, frames), out);
    if (r.slot != 0) {
      AppendVarint(Tag(v1::SlotChunk::kSlotFieldNumber, kVarint), out);
      AppendVarint(r.slot, out);
    }
    AppendVarint(Tag(v1::SlotChunk::kChunkFieldNumber, kLengthDelimited), out);
    AppendVarint(FrameChunkSize(range, r.lag_ms), out);
    AppendFrameChunk(range, r.lag_ms, out);
  }
}

}  // namespace tdbn::server
