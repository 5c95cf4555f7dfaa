// Writes the binary seed corpora that cannot be cut from shipped files by hand: a small model file
// (tests/io's test model, as a whole file and as a bare payload) and request scripts for
// server_request_fuzz. Usage: tdbn_fuzz_make_seeds <tests/fuzz/corpus dir>
#include <cstdio>
#include <string>
#include <vector>

#include "core/io/model_file.h"
#include "core/util/file.h"
#include "tdbn/v1/motion_service.pb.h"
#include "tests/io/test_model.h"

namespace {

void Write(const std::string& path, const std::string& bytes) {
  const absl::Status status = tdbn::util::WriteFileAtomically(path, bytes);
  if (!status.ok()) {
    std::fprintf(stderr, "%s\n", status.ToString().c_str());
    std::exit(1);
  }
}

// One record of the server_request_fuzz script format.
void Add(int kind, const google::protobuf::Message& message, std::string* script) {
  const std::string bytes = message.SerializeAsString();
  script->push_back(static_cast<char>(kind));
  script->push_back(static_cast<char>(bytes.size() & 0xff));
  script->push_back(static_cast<char>(bytes.size() >> 8));
  script->append(bytes);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s <corpus dir>\n", argv[0]);
    return 2;
  }
  const std::string dir = argv[1];
  namespace v1 = tdbn::v1;

  auto file = tdbn::io::SerializeModelFile(tdbn::io::testing::MakeTestModel());
  if (!file.ok()) {
    std::fprintf(stderr, "%s\n", file.status().ToString().c_str());
    return 1;
  }
  // model_file_fuzz: first byte odd = the rest is a payload to wrap in a valid header.
  Write(dir + "/model_file/test_model_file", std::string(1, '\0') + *file);
  Write(dir + "/model_file/test_model_payload",
        std::string(1, '\1') + file->substr(tdbn::io::kModelHeaderBytes));

  v1::CreateSessionRequest create;
  create.set_model("default");
  create.set_seed(7);
  v1::StreamMotionRequest attach;
  attach.mutable_attach()->set_session_id("s");
  attach.mutable_attach()->set_pacing(v1::PACING_AS_FAST_AS_READ);
  attach.mutable_attach()->set_max_frames_per_chunk(4);

  std::string walk_run;
  Add(0, create, &walk_run);
  Add(1, attach, &walk_run);
  v1::StreamMotionRequest run;
  run.mutable_set_control()->set_named("run");
  run.set_sequence(1);
  Add(1, run, &walk_run);
  v1::UpdateControlRequest gait;
  gait.set_session_id("s");
  gait.mutable_control()->set_gait(0.5f);
  Add(2, gait, &walk_run);
  Write(dir + "/server_request/walk_run_gait", walk_run);

  std::string perturb_pause;
  v1::CreateSessionRequest create_run = create;
  create_run.mutable_initial_control()->set_named("run");
  create_run.set_start_frame(20);
  create_run.set_init_noise(0.1f);
  create_run.set_feedback_noise(0.02f);
  Add(0, create_run, &perturb_pause);
  Add(1, attach, &perturb_pause);
  v1::StreamMotionRequest perturb;
  perturb.mutable_perturb()->set_part(v1::BODY_PART_LEFT_ARM);
  perturb.mutable_perturb()->set_delay_frames(10);
  perturb.mutable_perturb()->set_duration_frames(20);
  Add(1, perturb, &perturb_pause);
  v1::StreamMotionRequest pause;
  pause.mutable_pause();
  Add(1, pause, &perturb_pause);
  v1::StreamMotionRequest resume;
  resume.mutable_resume();
  Add(1, resume, &perturb_pause);
  Write(dir + "/server_request/perturb_pause", perturb_pause);

  std::string mix;
  Add(0, create, &mix);
  v1::UpdateControlRequest update;
  update.set_session_id("s");
  auto* weights = update.mutable_control()->mutable_mix();
  auto* w = weights->add_weights();
  w->set_name("walk");
  w->set_weight(0.3f);
  w = weights->add_weights();
  w->set_name("run");
  w->set_weight(0.7f);
  Add(2, update, &mix);
  v1::StreamMotionRequest resume_attach = attach;
  resume_attach.mutable_attach()->set_from_frame(1);
  resume_attach.mutable_attach()->set_pacing(v1::PACING_REALTIME);
  Add(1, resume_attach, &mix);
  Write(dir + "/server_request/mix_resume", mix);

  std::string scheduled;
  Add(0, create, &scheduled);
  v1::UpdateControlRequest run_later;
  run_later.set_session_id("s");
  run_later.mutable_control()->set_named("run");
  run_later.set_at_frame(3);
  Add(2, run_later, &scheduled);
  Add(1, attach, &scheduled);
  v1::StreamMotionRequest walk_later;
  walk_later.mutable_set_control()->set_named("walk");
  walk_later.set_at_frame(7);
  Add(1, walk_later, &scheduled);
  v1::StreamMotionRequest perturb_later = perturb;
  perturb_later.set_at_frame(5);
  Add(1, perturb_later, &scheduled);
  Write(dir + "/server_request/scheduled", scheduled);

  // A series of steering messages (Attach.steering_id) with a resend in it.
  std::string series;
  Add(0, create, &series);
  v1::StreamMotionRequest series_attach = attach;
  series_attach.mutable_attach()->set_steering_id(77);
  Add(1, series_attach, &series);
  v1::StreamMotionRequest run_at = walk_later;
  run_at.mutable_set_control()->set_named("run");
  run_at.set_sequence(1);
  Add(1, run_at, &series);
  Add(1, run_at, &series);
  v1::StreamMotionRequest perturb_next = perturb;
  perturb_next.set_sequence(2);
  Add(1, perturb_next, &series);
  Write(dir + "/server_request/steering_series", series);

  std::string many;
  Add(0, create, &many);
  v1::StreamMotionRequest attach_many;
  *attach_many.mutable_attach_many()->add_sessions() = attach.attach();
  Add(1, attach_many, &many);
  v1::StreamMotionRequest slot_run = run;
  slot_run.set_slot(0);
  Add(1, slot_run, &many);
  v1::StreamMotionRequest bad_slot = run;
  bad_slot.set_slot(1);
  Add(1, bad_slot, &many);
  Write(dir + "/server_request/attach_many_slot", many);

  std::string steer;
  Add(0, create, &steer);
  v1::StreamMotionRequest attach_packed = attach_many;
  attach_packed.mutable_attach_many()->set_pack_acks(true);
  Add(1, attach_packed, &steer);
  v1::StreamMotionRequest steer_many;
  *steer_many.mutable_steer_many()->add_requests() = slot_run;
  *steer_many.mutable_steer_many()->add_requests() = perturb;
  *steer_many.mutable_steer_many()->add_requests() = pause;
  *steer_many.mutable_steer_many()->add_requests() = resume;
  Add(1, steer_many, &steer);
  v1::StreamMotionRequest nested = steer_many;
  *nested.mutable_steer_many()->add_requests() = steer_many;
  Add(1, nested, &steer);
  Write(dir + "/server_request/steer_many", steer);
  std::printf("seeds written under %s\n", dir.c_str());
  return 0;
}
