#include "core/io/model_file.h"

#include <stdlib.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>

#include "core/io/model_check.h"
#include "core/io/model_proto.h"
#include "core/util/file.h"
#include "core/util/sha256.h"
#include "gmock/gmock.h"
#include "google/protobuf/io/coded_stream.h"
#include "google/protobuf/io/zero_copy_stream_impl_lite.h"
#include "google/protobuf/stubs/logging.h"
#include "gtest/gtest.h"
#include "tdbn/file/v1/model.pb.h"
#include "tests/io/test_model.h"

namespace tdbn::io {
namespace {

using testing::ExpectModelsEqual;
using ::testing::HasSubstr;
using testing::MakeTestModel;
namespace fs = std::filesystem;

class TempDir {
 public:
  TempDir() {
    std::string pattern = ::testing::TempDir() + "tdbn_io_XXXXXX";
    path_ = mkdtemp(pattern.data());
  }
  ~TempDir() {
    std::error_code ec;
    fs::permissions(path_, fs::perms::owner_all, ec);
    fs::remove_all(path_, ec);
  }
  std::string path() const { return path_; }
  std::string File(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::string Bytes(const model::Model& m) {
  absl::StatusOr<std::string> bytes = SerializeModelFile(m);
  EXPECT_TRUE(bytes.ok()) << bytes.status();
  return bytes.ok() ? *bytes : std::string();
}

// A container with a correct header (digest included) around an arbitrary payload.
std::string Wrap(const std::string& payload, uint32_t version = kModelFormatVersion) {
  std::string out(kModelFileMagic);
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((version >> (8 * i)) & 0xff));
  const uint64_t length = payload.size();
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((length >> (8 * i)) & 0xff));
  const auto digest = util::Sha256Digest(payload);
  out.append(reinterpret_cast<const char*>(digest.data()), digest.size());
  return out + payload;
}

std::string ProtoPayload(const model::Model& m) {
  tdbn::file::v1::Model proto;
  ModelToProto(m, &proto);
  std::string out;
  google::protobuf::io::StringOutputStream stream(&out);
  google::protobuf::io::CodedOutputStream coded(&stream);
  coded.SetSerializationDeterministic(true);
  EXPECT_TRUE(proto.SerializeToCodedStream(&coded));
  coded.Trim();
  return out;
}

TEST(ModelFileTest, RoundTripThroughFileKeepsEveryField) {
  TempDir dir;
  const model::Model original = MakeTestModel();
  ASSERT_TRUE(CheckModel(original).ok()) << CheckModel(original);
  const std::string path = dir.File("m.tdbn");
  ASSERT_TRUE(WriteModelFile(original, path).ok());
  absl::StatusOr<model::Model> read = ReadModelFile(path);
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectModelsEqual(original, *read);
  // The skeleton index of every joint channel, a cache the file does not store, is rebuilt.
  const std::vector<mocap::Channel> channels = read->skeleton.Channels();
  ASSERT_EQ(read->layout.channel_index.size(), read->layout.joint_channels.size());
  for (size_t i = 0; i < read->layout.joint_channels.size(); ++i) {
    const int index = read->layout.channel_index[i];
    ASSERT_GE(index, 0) << "channel " << i;
    EXPECT_EQ(channels[index], read->layout.joint_channels[i]) << "channel " << i;
  }
  // Nothing but the file itself is left in the directory (no temporaries).
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 1);
}

TEST(ModelFileTest, RoundTripOfAModelWithoutControlUnits) {
  model::Model m = MakeTestModel();
  m.crbm.num_control = 0;
  m.crbm.num_free_hidden = 0;  // the paper's walk-only model: a pure autoregressive CRBM
  m.crbm.w.resize(m.crbm.w.rows(), 0);
  m.crbm.bp.resize(0, m.crbm.bp.cols());
  m.crbm.c.resize(0);
  m.controls = {{"walk", model::VectorF()}};  // one motion: a control with an empty pattern
  absl::StatusOr<model::Model> read = ParseModelFile(Bytes(m));
  ASSERT_TRUE(read.ok()) << read.status();
  ExpectModelsEqual(m, *read);
}

TEST(ModelFileTest, RecipeTextIsKeptByteForByteButNamesMustBeUtf8) {
  model::Model m = MakeTestModel();
  m.provenance.recipe = "# caf\xe9 (Latin-1 comment)\nname: \"x\"\n";
  absl::StatusOr<model::Model> read = ParseModelFile(Bytes(m));
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->provenance.recipe, m.provenance.recipe);

  const google::protobuf::LogSilencer quiet;
  m.controls[0].name =
      "w\xff"
      "alk";
  absl::StatusOr<std::string> bytes = SerializeModelFile(m);
  EXPECT_EQ(bytes.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bytes.status().message(), HasSubstr("UTF-8"));
}

TEST(ModelFileTest, HeaderIsAsDocumented) {
  const model::Model m = MakeTestModel();
  const std::string bytes = Bytes(m);
  ASSERT_GT(bytes.size(), static_cast<size_t>(kModelHeaderBytes));
  EXPECT_EQ(bytes.substr(0, 8), std::string("TDBNMDL\0", 8));
  EXPECT_EQ(bytes, Wrap(ProtoPayload(m)));
  EXPECT_EQ(Bytes(m), bytes) << "serialisation must be deterministic";
}

TEST(ModelFileTest, RejectsEmptyInput) {
  absl::StatusOr<model::Model> r = ParseModelFile("");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("not a tdbn model file"));
}

TEST(ModelFileTest, RejectsForeignMagic) {
  for (const std::string& foreign :
       {std::string("PK\x03\x04 zip archive with plenty of bytes after it ....................."),
        std::string("HIERARCHY\nROOT Hips\n"), std::string("TDBNMDX\0", 8) + Bytes(MakeTestModel()),
        std::string("X")}) {
    absl::StatusOr<model::Model> r = ParseModelFile(foreign);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << foreign.substr(0, 9);
    EXPECT_THAT(r.status().message(), HasSubstr("not a tdbn model file"));
  }
}

TEST(ModelFileTest, RejectsTruncationAtEveryRegion) {
  const std::string bytes = Bytes(MakeTestModel());
  const size_t header = kModelHeaderBytes;
  for (size_t cut : {size_t{3}, size_t{8}, size_t{11}, size_t{12}, size_t{19}, size_t{30}, header,
                     header + 1, header + (bytes.size() - header) / 2, bytes.size() - 1}) {
    absl::StatusOr<model::Model> r = ParseModelFile(bytes.substr(0, cut));
    EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss) << "cut at " << cut;
    EXPECT_THAT(r.status().message(), HasSubstr("truncated")) << "cut at " << cut;
  }
}

TEST(ModelFileTest, RejectsTrailingBytes) {
  absl::StatusOr<model::Model> r = ParseModelFile(Bytes(MakeTestModel()) + "x");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(r.status().message(), HasSubstr("after the payload"));
}

TEST(ModelFileTest, FlippedPayloadOrDigestByteIsAChecksumError) {
  const std::string bytes = Bytes(MakeTestModel());
  for (size_t at : {static_cast<size_t>(kModelHeaderBytes), bytes.size() / 2, bytes.size() - 1,
                    size_t{20}, size_t{51}}) {
    std::string corrupted = bytes;
    corrupted[at] ^= 0x10;
    absl::StatusOr<model::Model> r = ParseModelFile(corrupted);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss) << "byte " << at;
    EXPECT_THAT(r.status().message(), HasSubstr("checksum mismatch")) << "byte " << at;
  }
}

TEST(ModelFileTest, FutureVersionSaysSo) {
  const std::string payload = ProtoPayload(MakeTestModel());
  absl::StatusOr<model::Model> r = ParseModelFile(Wrap(payload, 2));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(r.status().message(), "model format v2 is newer than this build supports (v1)");
  // Even when the rest of the file is cut short.
  r = ParseModelFile(Wrap(payload, 7).substr(0, 14));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  r = ParseModelFile(Wrap(payload, 0));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ModelFileTest, ValidChecksumOverGarbagePayloadDoesNotParse) {
  const std::string garbage = "\x0f\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff garbage";
  absl::StatusOr<model::Model> r = ParseModelFile(Wrap(garbage));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(r.status().message(), HasSubstr("does not parse"));
}

TEST(ModelFileTest, EmptyPayloadParsesButIsNotAModel) {
  absl::StatusOr<model::Model> r = ParseModelFile(Wrap(""));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(ModelFileTest, AbsurdDeclaredLengthIsRejectedBeforeAnyAllocation) {
  std::string bytes = Bytes(MakeTestModel());
  for (uint64_t length : {uint64_t{1} << 40, ~uint64_t{0}, uint64_t(kMaxModelFileBytes)}) {
    for (int i = 0; i < 8; ++i) bytes[12 + i] = static_cast<char>((length >> (8 * i)) & 0xff);
    absl::StatusOr<model::Model> r = ParseModelFile(bytes);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << length;
    EXPECT_THAT(r.status().message(), HasSubstr("exceeds the limit")) << length;
  }
}

// Tag and length of a length-delimited field, then its bytes.
std::string Field(int number, const std::string& bytes) {
  std::string out(1, static_cast<char>(number << 3 | 2));
  for (uint64_t n = bytes.size();; n >>= 7) {
    out.push_back(static_cast<char>((n & 0x7f) | (n >= 0x80 ? 0x80 : 0)));
    if (n < 0x80) break;
  }
  return out + bytes;
}

int64_t PeakRssKiB() {
  struct rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss;
}

// 16 MB of empty bones (two bytes each) used to become ~1.4 GB of parsed messages before any
// check; such a payload is refused before it is parsed.
TEST(ModelFileTest, APayloadOfMillionsOfTinyElementsIsRefusedBeforeParsing) {
  const int64_t before = PeakRssKiB();
  std::string bones;
  for (int i = 0; i < 8'000'000; ++i) bones += Field(5, "");               // Skeleton.bones
  absl::StatusOr<model::Model> r = ParseModelFile(Wrap(Field(2, bones)));  // Model.skeleton
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("messages, strings and integers"));

  // The same in one packed field: 16M children indices, one byte each.
  std::string children = Field(9, std::string(16'000'000, '\x01'));  // Bone.children
  r = ParseModelFile(Wrap(Field(2, Field(5, children))));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("messages, strings and integers"));
  // The payloads and their files (~100 MB together), not what parsing them would take.
  EXPECT_LT(PeakRssKiB() - before, 200 * 1024);
}

// Each mutation breaks one invariant of a model; the file holding it must be refused on load
// (with a valid checksum, so only the consistency check can catch it) and refused on save.
TEST(ModelFileTest, ShapeInconsistentModelsAreRefusedOnLoadAndSave) {
  struct Case {
    const char* name;
    void (*mutate)(model::Model*);
    const char* message;
  };
  const Case cases[] = {
      {"crbm.a too few columns",
       [](model::Model* m) { m->crbm.a.conservativeResize(Eigen::NoChange, 3); }, "crbm.a is"},
      {"crbm.w wrong hidden", [](model::Model* m) { m->crbm.num_free_hidden = 2; }, "crbm.w is"},
      {"part w rows", [](model::Model* m) { m->parts[1].w.conservativeResize(2, Eigen::NoChange); },
       "part RBM 1 w"},
      {"part c size", [](model::Model* m) { m->parts[4].c.resize(3); }, "part RBM 4 c"},
      {"decoder w cols",
       [](model::Model* m) { m->decoders[1].w.conservativeResize(Eigen::NoChange, 5); },
       "part RBM 1 decoder_w"},
      {"decoder b without w", [](model::Model* m) { m->decoders[2].b = model::VectorF::Ones(1); },
       "part RBM 2 decoder_w"},
      {"decoder NaN", [](model::Model* m) { m->decoders[3].b[0] = std::nanf(""); }, "non-finite"},
      {"normalizer", [](model::Model* m) { m->normalizer.mean.resize(3); }, "normalizer.mean"},
      {"zero stddev", [](model::Model* m) { m->normalizer.stddev[2] = 0; }, "stddev"},
      {"NaN weight", [](model::Model* m) { m->crbm.bp(0, 1) = std::nanf(""); }, "non-finite"},
      {"inf bias",
       [](model::Model* m) { m->parts[0].b[0] = std::numeric_limits<float>::infinity(); },
       "non-finite"},
      {"control size", [](model::Model* m) { m->controls[1].pattern.resize(2); },
       "control \"run\""},
      {"control range", [](model::Model* m) { m->controls[0].pattern[0] = 2; }, "outside [0, 1]"},
      {"duplicate control", [](model::Model* m) { m->controls[1].name = "walk"; }, "duplicate"},
      {"seed clip rows", [](model::Model* m) { m->seed_clips[0].codes.resize(4, 3); }, "seed clip"},
      {"feature in no part", [](model::Model* m) { m->layout.part_features[0].pop_back(); },
       "in no part"},
      {"feature twice", [](model::Model* m) { m->layout.part_features[1].push_back(0); },
       "is in parts"},
      {"feature out of range", [](model::Model* m) { m->layout.part_features[2] = {99}; },
       "names feature 99"},
      {"feature names", [](model::Model* m) { m->layout.feature_names.pop_back(); },
       "feature names"},
      {"channel dof", [](model::Model* m) { m->layout.joint_channels[6].dof = mocap::Dof::kRz; },
       "joint channel 6"},
      {"bone parent",
       [](model::Model* m) {
         m->skeleton.bones[2].parent = 17;
         m->skeleton.bones[1].children = {3};
       },
       "bone 2 (lhumerus) has parent 17"},
      {"bone cycle",
       [](model::Model* m) {
         m->skeleton.bones[1].parent = 2;
         m->skeleton.bones[0].children = {4, 5};
         m->skeleton.bones[1].children = {3};
         m->skeleton.bones[2].children = {1};
       },
       "cycle"},
      {"child listed twice",
       [](model::Model* m) {
         m->skeleton.bones[1].children = {2, 2};
       },
       "bone 2 is listed as a child twice"},
      {"child not listed",
       [](model::Model* m) {
         m->skeleton.bones[0].children = {4, 1};
       },
       "lists 4 children for 5"},
      {"channel twice", [](model::Model* m) { m->layout.joint_channels[1].dof = mocap::Dof::kRx; },
       "joint channel 1 repeats"},
      {"feature name twice",
       [](model::Model* m) { m->layout.feature_names[3] = m->layout.feature_names[2]; },
       "feature 3 has an empty or duplicate name"},
      {"empty feature name", [](model::Model* m) { m->layout.feature_names[0].clear(); },
       "feature 0 has an empty"},
      {"seed clip name twice",
       [](model::Model* m) { m->seed_clips[1].name = m->seed_clips[0].name; },
       "has an empty or duplicate name"},
      {"crbm order", [](model::Model* m) { m->crbm.order = 0; }, "order 0"},
      {"fps", [](model::Model* m) { m->fps = 0; }, "fps"},
      {"fps tiny", [](model::Model* m) { m->fps = 1e-300; }, "fps is 1e-300"},
      {"fps huge", [](model::Model* m) { m->fps = 1e6; }, "must be in [1, 1000]"},
      {"no seed clips", [](model::Model* m) { m->seed_clips.clear(); }, "no seed clips"},
      {"seed clip shorter than the order",
       [](model::Model* m) { m->seed_clips[1].codes.conservativeResize(Eigen::NoChange, 2); },
       "seed clip 13_29"},
  };
  for (const Case& c : cases) {
    model::Model m = MakeTestModel();
    c.mutate(&m);
    absl::StatusOr<model::Model> r = ParseModelFile(Wrap(ProtoPayload(m)));
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_THAT(std::string(r.status().message()), HasSubstr("inconsistent model")) << c.name;
    EXPECT_THAT(std::string(r.status().message()), HasSubstr(c.message)) << c.name;
    EXPECT_FALSE(SerializeModelFile(m).ok()) << c.name;
  }
}

TEST(ModelFileTest, MalformedProtoMessagesAreRefused) {
  tdbn::file::v1::Model proto;
  ModelToProto(MakeTestModel(), &proto);
  {
    tdbn::file::v1::Model p = proto;
    p.mutable_crbm()->mutable_w()->set_rows(p.crbm().w().rows() + 1);  // data no longer fits
    absl::StatusOr<model::Model> r = ParseModelFile(Wrap(p.SerializeAsString()));
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(r.status().message(), HasSubstr("crbm.w: declared"));
  }
  {
    tdbn::file::v1::Model p = proto;
    p.mutable_parts()->RemoveLast();
    absl::StatusOr<model::Model> r = ParseModelFile(Wrap(p.SerializeAsString()));
    EXPECT_THAT(r.status().message(), HasSubstr("4 part RBMs, expected 5"));
  }
  {
    tdbn::file::v1::Model p = proto;
    p.mutable_parts()->SwapElements(0, 1);
    absl::StatusOr<model::Model> r = ParseModelFile(Wrap(p.SerializeAsString()));
    EXPECT_THAT(r.status().message(), HasSubstr("stored as part"));
  }
  {
    tdbn::file::v1::Model p = proto;
    p.mutable_skeleton()->mutable_bones(1)->set_dofs(0, static_cast<tdbn::file::v1::Dof>(42));
    absl::StatusOr<model::Model> r = ParseModelFile(Wrap(p.SerializeAsString()));
    EXPECT_THAT(r.status().message(), HasSubstr("unknown dof value 42"));
  }
  {
    // A huge declared matrix with no data must fail on the size check, not allocate.
    tdbn::file::v1::Model p = proto;
    p.mutable_crbm()->mutable_a()->set_rows(4000000000u);
    p.mutable_crbm()->mutable_a()->set_cols(4000000000u);
    absl::StatusOr<model::Model> r = ParseModelFile(Wrap(p.SerializeAsString()));
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  }
}

// Payload bytes mutated at random and re-wrapped with a valid checksum: whatever the parser makes
// of them, loading must end in a model that passes the checks or a clear error, never a crash.
TEST(ModelFileTest, RandomlyMutatedPayloadsNeverCrash) {
  const std::string payload = ProtoPayload(MakeTestModel());
  const google::protobuf::LogSilencer quiet;  // protobuf logs each invalid UTF-8 string it meets
  std::mt19937 rng(7);
  int refused = 0;
  constexpr int kTrials = 3000;
  for (int trial = 0; trial < kTrials; ++trial) {
    std::string mutated = payload;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int e = 0; e < edits; ++e) {
      const size_t at = rng() % mutated.size();
      switch (rng() % 3) {
        case 0:
          mutated[at] = static_cast<char>(rng());
          break;
        case 1:
          mutated.erase(at, 1 + rng() % 8);
          break;
        default:
          mutated.insert(at, 1, static_cast<char>(rng()));
          break;
      }
      if (mutated.empty()) mutated.push_back('x');
    }
    absl::StatusOr<model::Model> r = ParseModelFile(Wrap(mutated));
    if (!r.ok()) {
      ++refused;
      EXPECT_NE(r.status().code(), absl::StatusCode::kUnknown) << r.status();
      EXPECT_FALSE(r.status().message().empty());
    } else {
      EXPECT_TRUE(CheckModel(*r).ok());
    }
  }
  // Most mutations break a length, a shape or a value; a few land in names or float bits.
  EXPECT_GT(refused, kTrials / 2);
}

TEST(ModelFileTest, OversizedFileIsRefusedWithoutReadingIt) {
  TempDir dir;
  const std::string path = dir.File("huge.tdbn");
  {
    std::ofstream f(path, std::ios::binary);
    f << std::string(kModelFileMagic);
  }
  fs::resize_file(path, static_cast<uintmax_t>(kMaxModelFileBytes) + 1);  // sparse
  absl::StatusOr<model::Model> r = ReadModelFile(path);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("over the limit"));
}

TEST(ModelFileTest, ReadErrorsNameThePath) {
  TempDir dir;
  absl::StatusOr<model::Model> r = ReadModelFile(dir.File("missing.tdbn"));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound);
  const std::string bad = dir.File("bad.tdbn");
  ASSERT_TRUE(util::WriteFileAtomically(bad, "TDBNMDL").ok());
  r = ReadModelFile(bad);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(r.status().message(), HasSubstr(bad + ": truncated"));
}

TEST(ModelFileTest, FailedWritesLeaveNothingBehind) {
  TempDir dir;
  const model::Model m = MakeTestModel();
  // Missing directory.
  EXPECT_FALSE(WriteModelFile(m, dir.File("no/such/dir/m.tdbn")).ok());
  EXPECT_FALSE(fs::exists(dir.File("no")));
  // A place nobody may create files in, even root.
  EXPECT_FALSE(WriteModelFile(m, "/proc/self/tdbn_io_test.tdbn").ok());
  EXPECT_FALSE(fs::exists("/proc/self/tdbn_io_test.tdbn"));
  // A "directory" that is a regular file.
  ASSERT_TRUE(util::WriteFileAtomically(dir.File("plain"), "x").ok());
  EXPECT_FALSE(WriteModelFile(m, dir.File("plain/m.tdbn")).ok());
  // An inconsistent model is never written, and an existing file is left as it was.
  const std::string path = dir.File("keep.tdbn");
  ASSERT_TRUE(WriteModelFile(m, path).ok());
  model::Model broken = m;
  broken.crbm.c.resize(1);
  absl::Status s = WriteModelFile(broken, path);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr(path));
  ASSERT_TRUE(ReadModelFile(path).ok());
  EXPECT_EQ(*util::ReadFile(path), Bytes(m));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 2);
}

TEST(ModelFileTest, UnwritableDirectoryLeavesNothing) {
  if (geteuid() == 0) GTEST_SKIP() << "root ignores directory permissions";
  TempDir dir;
  const std::string locked = dir.File("locked");
  ASSERT_EQ(mkdir(locked.c_str(), 0500), 0);
  absl::Status s = WriteModelFile(MakeTestModel(), locked + "/m.tdbn");
  EXPECT_EQ(s.code(), absl::StatusCode::kPermissionDenied) << s;
  EXPECT_TRUE(fs::is_empty(locked));
}

}  // namespace
}  // namespace tdbn::io
