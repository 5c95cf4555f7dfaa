// ReadArena: where a streaming reactor parses its reads, one message at a time, reset before each.
// Parsing into a reused heap message frees and reallocates every frame's sub-messages (proto3's
// Clear() deletes them), which was most of a load client's CPU; on the arena the last message's
// objects go all at once, and the first block is ours and kept across resets.
#ifndef TDBN_CLIENT_READ_ARENA_H_
#define TDBN_CLIENT_READ_ARENA_H_

#include <google/protobuf/arena.h>

#include <cstddef>
#include <memory>

namespace tdbn {

template <typename Message>
class ReadArena {
 public:
  explicit ReadArena(size_t first_block_bytes)
      : first_block_(new char[first_block_bytes]), arena_(Options(first_block_bytes)) {}
  ReadArena(const ReadArena&) = delete;
  ReadArena& operator=(const ReadArena&) = delete;

  // A fresh, empty message; every message Next() returned before is gone.
  Message* Next() {
    arena_.Reset();
    return google::protobuf::Arena::CreateMessage<Message>(&arena_);
  }

 private:
  google::protobuf::ArenaOptions Options(size_t first_block_bytes) const {
    google::protobuf::ArenaOptions o;
    o.initial_block = first_block_.get();
    o.initial_block_size = first_block_bytes;
    o.max_block_size = 1 << 20;
    return o;
  }

  const std::unique_ptr<char[]> first_block_;
  google::protobuf::Arena arena_;
};

}  // namespace tdbn

#endif  // TDBN_CLIENT_READ_ARENA_H_
