// libFuzzer: arbitrary bytes as a script of tdbn.v1 requests run through the server's plain
// session logic (server/session.h, server/convert.h) without gRPC, against the shipped default
// model. The script is records [kind: 1 byte][length: 2 bytes LE][serialized message]:
//   kind % 3 == 0  CreateSessionRequest  (replaces the current session)
//   kind % 3 == 1  StreamMotionRequest   (attach or attach_many first, then controls or
//                                         steer_many, as MotionService does; the one session is
//                                         named "s")
//   kind % 3 == 2  UpdateControlRequest
// After each accepted request the session generates and hands out a couple of frames, so the
// controls and perturbations really reach the generator, and the frames are assembled into the
// stream's messages (server/frame_wire.h), which must parse back with every frame in them.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/io/model_file.h"
#include "google/protobuf/stubs/logging.h"
#include "server/convert.h"
#include "server/frame_wire.h"
#include "server/session.h"
#include "server/stream_request.h"
#include "tdbn/v1/motion_service.pb.h"
#include "tests/fuzz/fuzz_util.h"

namespace {

using tdbn::server::Session;

const std::shared_ptr<const tdbn::model::Model>& Model() {
  static const auto* model = [] {
    auto m = tdbn::io::ReadModelFile(tdbn::fuzz::SourcePath("models/default.tdbn"));
    if (!m.ok()) tdbn::fuzz::Die("models/default.tdbn", m.status());
    return new std::shared_ptr<const tdbn::model::Model>(
        std::make_shared<const tdbn::model::Model>(*std::move(m)));
  }();
  return *model;
}

class NullSink : public tdbn::server::StreamSink {
 public:
  void OnFramesReady() override {}
  void OnSessionEnded(const absl::Status&) override {}
};

// Generates up to `n` frames the way the pacing loop does, then lets the stream take them and
// writes them as both kinds of frames message.
void Generate(Session* session, const NullSink* sink, int64_t* now_ns, int n) {
  for (int i = 0; i < n; ++i) {
    *now_ns += 25'000'000;
    tdbn::model::Generator* generator = nullptr;
    const tdbn::model::VectorF* control = nullptr;
    if (!session->BeginStep(*now_ns, &generator, &control)) break;
    tdbn::model::Frame frame;
    const absl::Status status = generator->Step(*control, &frame);
    if (!status.ok()) tdbn::fuzz::Die("Generator::Step", status);
    session->EndStep(frame, *now_ns, *now_ns);
  }
  const std::vector<tdbn::server::SharedFrame> frames = session->TakeFrames(sink, 64);
  std::string single, many;
  tdbn::server::AppendFrameChunkResponse(frames, session->last_lag_ms(), &single);
  const tdbn::server::SlotRange range{0, session->last_lag_ms(), 0, frames.size()};
  tdbn::server::AppendSessionFramesResponse({&range, 1}, frames, &many);
  tdbn::v1::StreamMotionResponse parsed;
  if (!parsed.ParseFromString(single) ||
      parsed.frames().frames_size() != static_cast<int>(frames.size())) {
    tdbn::fuzz::Die("AppendFrameChunkResponse", absl::InternalError("does not parse back"));
  }
  if (!parsed.ParseFromString(many) || parsed.session_frames().chunks_size() != 1 ||
      parsed.session_frames().chunks(0).chunk().frames_size() != static_cast<int>(frames.size())) {
    tdbn::fuzz::Die("AppendSessionFramesResponse", absl::InternalError("does not parse back"));
  }
  for (size_t i = 0; i < frames.size(); ++i) {
    if (parsed.session_frames().chunks(0).chunk().frames(static_cast<int>(i)).index() !=
        frames[i]->index) {
      tdbn::fuzz::Die("AppendSessionFramesResponse", absl::InternalError("frame index changed"));
    }
  }
}

// MotionService::StreamMotion's handling of one message, minus the transport.
absl::Status HandleStream(const tdbn::v1::StreamMotionRequest& request, Session* session,
                          const std::shared_ptr<NullSink>& sink, bool* attached, int64_t now_ns) {
  using Request = tdbn::v1::StreamMotionRequest;
  if (!*attached) {
    if (absl::Status s = tdbn::server::ValidateAttachMessage(request); !s.ok()) return s;
    // The registry knows one session, "s": an attach_many naming it alone attaches it as slot 0.
    const bool many = request.kind_case() == Request::kAttachMany;
    if (many && request.attach_many().sessions_size() != 1) {
      return absl::NotFoundError("attach_many.sessions[1]: no such session");
    }
    const tdbn::v1::Attach& attach = many ? request.attach_many().sessions(0) : request.attach();
    if (attach.session_id() != "s") return absl::NotFoundError("attach.session_id");
    Session::AttachOptions options;
    if (attach.has_from_frame()) options.from_frame = attach.from_frame();
    options.pacing = attach.pacing();
    options.steering_id = attach.steering_id();
    options.max_frames_per_chunk =
        static_cast<int>(std::min<uint32_t>(attach.max_frames_per_chunk(), 1 << 20));
    auto attachment = session->Attach(sink, options, now_ns);
    if (!attachment.ok()) return attachment.status();
    *attached = true;
    return absl::OkStatus();
  }
  std::vector<const tdbn::v1::StreamMotionRequest*> steering;
  if (absl::Status s = tdbn::server::SteeringRequests(request, &steering); !s.ok()) return s;
  for (size_t i = 0; i < steering.size(); ++i) {
    const Request& r = *steering[i];
    const int index = static_cast<int>(i);
    if (r.slot() != 0) {  // the one session is slot 0
      return tdbn::server::WithSteeringField(request, index,
                                             absl::InvalidArgumentError("slot: must be 0"));
    }
    if (!session->ClaimSteering(r.sequence())) continue;  // a resend: acknowledged only
    absl::Status s;
    const std::optional<int64_t> at_frame = tdbn::server::AtFrame(r);
    switch (r.kind_case()) {
      case Request::kSetControl:
        s = session->SetControl(r.set_control(), "set_control", now_ns, at_frame).status();
        break;
      case Request::kPerturb:
        s = session->Perturb(r.perturb(), "perturb", now_ns, at_frame).status();
        break;
      case Request::kPause:
        session->Pause(now_ns);
        break;
      case Request::kResume:
        session->Resume(now_ns);
        break;
      default:
        tdbn::fuzz::Die("SteeringRequests", absl::InternalError("let a non-steering kind through"));
    }
    if (!s.ok()) return tdbn::server::WithSteeringField(request, index, s);
  }
  return absl::OkStatus();
}

void IgnoreProtobufLog(google::protobuf::LogLevel, const char*, int, const std::string&) {}

}  // namespace

// Protobuf logs every string field with invalid UTF-8 (a rejected parse, which is all the harness
// needs): writing those lines was a large part of each execution.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(&IgnoreProtobufLog);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto& model = Model();
  std::unique_ptr<Session> session;
  auto sink = std::make_shared<NullSink>();
  bool attached = false;
  int64_t now_ns = 1'000'000'000;
  size_t pos = 0;
  for (int records = 0; records < 32 && pos + 3 <= size; ++records) {
    const int kind = data[pos] % 3;
    const size_t length = std::min<size_t>(data[pos + 1] | (data[pos + 2] << 8), size - pos - 3);
    const auto* bytes = data + pos + 3;
    pos += 3 + length;
    absl::Status status;
    if (kind == 0) {
      tdbn::v1::CreateSessionRequest request;
      if (!request.ParseFromArray(bytes, static_cast<int>(length))) continue;
      auto created =
          Session::Create("s", "default", model, request, request.seed() + 1, {}, now_ns);
      status = created.status();
      if (created.ok()) {
        if (session != nullptr) session->Close();
        session = *std::move(created);
        attached = false;
      }
    } else if (session == nullptr) {
      continue;
    } else if (kind == 1) {
      tdbn::v1::StreamMotionRequest request;
      if (!request.ParseFromArray(bytes, static_cast<int>(length))) continue;
      status = HandleStream(request, session.get(), sink, &attached, now_ns);
    } else {
      tdbn::v1::UpdateControlRequest request;
      if (!request.ParseFromArray(bytes, static_cast<int>(length))) continue;
      status = request.has_control() ? session
                                           ->SetControl(request.control(), "control", now_ns,
                                                        tdbn::server::AtFrame(request))
                                           .status()
                                     : absl::InvalidArgumentError("control");
    }
    tdbn::fuzz::CheckRejection(status);
    if (session != nullptr) {
      Generate(session.get(), sink.get(), &now_ns, 2);
      session->Info(now_ns);
    }
  }
  if (session != nullptr) session->Close();
  return 0;
}
