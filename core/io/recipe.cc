#include "core/io/recipe.h"

#include <cmath>
#include <filesystem>
#include <set>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/io/model_file.h"
#include "core/util/file.h"
#include "core/util/utf8.h"
#include "google/protobuf/io/tokenizer.h"
#include "google/protobuf/text_format.h"
#include "tdbn/file/v1/recipe.pb.h"

namespace tdbn::io {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::TextFormat;

constexpr int64_t kMaxRecipeBytes = int64_t{1} << 20;

class CollectFirstError : public google::protobuf::io::ErrorCollector {
 public:
  explicit CollectFirstError(const std::string& filename) : filename_(filename) {}
  void AddError(int line, google::protobuf::io::ColumnNumber column,
                const std::string& message) override {
    if (error_.empty())
      error_ = absl::StrCat(filename_, ":", line + 1, ":", column + 1, ": ", message);
  }
  void AddWarning(int, google::protobuf::io::ColumnNumber, const std::string&) override {}
  const std::string& error() const { return error_; }

 private:
  const std::string& filename_;
  std::string error_;
};

// Points errors at the text that set a field: "file:line:column", or the enclosing message's
// position when the field was left unset.
class Locator {
 public:
  Locator(const std::string& filename, const TextFormat::ParseInfoTree* tree,
          const Descriptor* descriptor, std::string fallback)
      : filename_(filename), tree_(tree), descriptor_(descriptor), fallback_(std::move(fallback)) {}

  std::string At(const char* field, int index = -1) const {
    const FieldDescriptor* fd = descriptor_->FindFieldByName(field);
    if (tree_ == nullptr || fd == nullptr) return fallback_;
    const TextFormat::ParseLocation loc = tree_->GetLocation(fd, index);
    if (loc.line < 0) return fallback_;
    return absl::StrCat(filename_, ":", loc.line + 1, ":", loc.column + 1);
  }

  Locator Nested(const char* field, int index = -1) const {
    const FieldDescriptor* fd = descriptor_->FindFieldByName(field);
    const TextFormat::ParseInfoTree* nested =
        tree_ == nullptr || fd == nullptr ? nullptr : tree_->GetTreeForNested(fd, index);
    return Locator(filename_, nested, fd == nullptr ? nullptr : fd->message_type(),
                   At(field, index));
  }

 private:
  const std::string& filename_;
  const TextFormat::ParseInfoTree* tree_;
  const Descriptor* descriptor_;
  std::string fallback_;
};

absl::Status Error(const std::string& where, const std::string& message) {
  return absl::InvalidArgumentError(absl::StrCat(where, ": ", message));
}

// Range checks for one optional field: value if set, else the default.
template <typename T>
absl::Status Pick(bool has, T value, T fallback, T min, T max, const Locator& at, const char* field,
                  const std::string& context, T* out) {
  *out = has ? value : fallback;
  if (!(*out >= min && *out <= max)) {  // also false for NaN
    return Error(at.At(field),
                 absl::StrCat(context, field, " is ", *out, ", must be in [", min, ", ", max, "]"));
  }
  return absl::OkStatus();
}

#define TDBN_RETURN_IF_ERROR(expr)                     \
  do {                                                 \
    if (absl::Status _s = (expr); !_s.ok()) return _s; \
  } while (0)

// `conditioned_on_past`: the layer has a past to disturb (the CRBM), so past_noise may be set.
absl::Status ReadSchedule(const tdbn::file::v1::Schedule& s, const Locator& at,
                          const std::string& what, bool conditioned_on_past,
                          model::CdOptions* out) {
  const std::string ctx = what + ".";
  constexpr float kHuge = 1e6f;
  TDBN_RETURN_IF_ERROR(
      Pick(s.has_epochs(), s.epochs(), out->epochs, 1, 1000000, at, "epochs", ctx, &out->epochs));
  TDBN_RETURN_IF_ERROR(Pick(s.has_learning_rate(), s.learning_rate(), out->learning_rate, 1e-12f,
                            kHuge, at, "learning_rate", ctx, &out->learning_rate));
  TDBN_RETURN_IF_ERROR(Pick(s.has_initial_momentum(), s.initial_momentum(), out->initial_momentum,
                            0.f, 0.999f, at, "initial_momentum", ctx, &out->initial_momentum));
  TDBN_RETURN_IF_ERROR(Pick(s.has_momentum(), s.momentum(), out->final_momentum, 0.f, 0.999f, at,
                            "momentum", ctx, &out->final_momentum));
  TDBN_RETURN_IF_ERROR(Pick(s.has_momentum_switch_epoch(), s.momentum_switch_epoch(),
                            out->momentum_switch_epoch, 0, 1000000, at, "momentum_switch_epoch",
                            ctx, &out->momentum_switch_epoch));
  TDBN_RETURN_IF_ERROR(Pick(s.has_weight_decay(), s.weight_decay(), out->weight_decay, 0.f, kHuge,
                            at, "weight_decay", ctx, &out->weight_decay));
  TDBN_RETURN_IF_ERROR(Pick(s.has_batch_size(), s.batch_size(), out->batch_size, 1, 1000000, at,
                            "batch_size", ctx, &out->batch_size));
  TDBN_RETURN_IF_ERROR(
      Pick(s.has_cd_k(), s.cd_k(), out->cd_k, 1, 1000, at, "cd_k", ctx, &out->cd_k));
  TDBN_RETURN_IF_ERROR(Pick(s.has_init_weight_stddev(), s.init_weight_stddev(),
                            out->init_weight_stddev, 1e-9f, 10.f, at, "init_weight_stddev", ctx,
                            &out->init_weight_stddev));
  if (s.has_past_noise() && !conditioned_on_past) {
    return Error(at.At("past_noise"),
                 absl::StrCat(ctx, "past_noise: only the CRBM is conditioned on a past"));
  }
  TDBN_RETURN_IF_ERROR(Pick(s.has_past_noise(), s.past_noise(), out->past_noise, 0.f, 1.f, at,
                            "past_noise", ctx, &out->past_noise));
  return absl::OkStatus();
}

// proto3 strings must be UTF-8; a name that is not could be trained on but never written.
absl::Status CheckUtf8(const std::string& value, const std::string& where, const char* field) {
  if (util::IsValidUtf8(value)) return absl::OkStatus();
  return Error(where, absl::StrCat(field, " is not valid UTF-8"));
}

std::string ResolvePath(const std::string& path, const std::filesystem::path& base) {
  const std::filesystem::path p(path);
  if (p.is_absolute()) return path;
  return (base / p).lexically_normal().string();
}

absl::Status ReadClip(const tdbn::file::v1::Clip& c, const Locator& at,
                      const std::filesystem::path& base, const RecipeOptions& options,
                      RecipeClip* out) {
  if (c.motion().empty()) return Error(at.At("motion"), "clip has no motion (AMC) file");
  if (c.skeleton().empty()) return Error(at.At("skeleton"), "clip has no skeleton (ASF) file");
  if (c.label().empty()) return Error(at.At("label"), "clip has no label");
  TDBN_RETURN_IF_ERROR(CheckUtf8(c.label(), at.At("label"), "label"));
  TDBN_RETURN_IF_ERROR(CheckUtf8(c.name(), at.At("name"), "name"));
  out->label = c.label();
  out->skeleton_path = ResolvePath(c.skeleton(), base);
  out->motion_path = ResolvePath(c.motion(), base);
  if (options.require_files) {
    for (auto [field, path] :
         {std::pair{"skeleton", &out->skeleton_path}, std::pair{"motion", &out->motion_path}}) {
      std::error_code ec;
      if (!std::filesystem::is_regular_file(*path, ec)) {
        return Error(at.At(field), absl::StrCat("clip file ", *path, " does not exist"));
      }
    }
  }
  TDBN_RETURN_IF_ERROR(Pick(c.has_capture_fps(), c.capture_fps(), 120.0, 1.0, 100000.0, at,
                            "capture_fps", "clip ", &out->capture_fps));
  std::string name =
      c.name().empty() ? std::filesystem::path(c.motion()).stem().string() : c.name();
  if (c.has_frames()) {
    const Locator frames = at.Nested("frames");
    const int first = c.frames().first();
    const int last = c.frames().last();
    if (first < 1) {
      return Error(frames.At("first"),
                   absl::StrCat("frames.first is ", first, ": frames are numbered from 1"));
    }
    if (last < first) {
      return Error(frames.At("last"),
                   absl::StrCat("frames.last (", last, ") is before frames.first (", first, ")"));
    }
    out->first_frame = first - 1;
    out->end_frame = last;
    if (c.name().empty()) name = absl::StrCat(name, "[", first, ":", last, "]");
  }
  out->name = std::move(name);
  return absl::OkStatus();
}

// The CRBM's weights alone (W, A and B) must fit in a model file, or training would run for
// hours and then fail to write; a recipe far past that would not even fit in memory.
absl::Status CheckModelSize(const Recipe& r, const Locator& layers, const Locator& control) {
  std::set<std::string> labels;
  for (const RecipeClip& clip : r.clips) labels.insert(clip.label);
  const model::TrainingConfig& t = r.training;
  const int64_t n = static_cast<int64_t>(labels.size());
  const int64_t controls = n == 1   ? 0
                           : n == 2 ? t.gait_control_units
                                    : n * t.control_units_per_motion;
  const int64_t hidden = controls + t.num_free_hidden;
  constexpr int64_t kMaxHidden = 1 << 16;  // Model::Validate's bound
  if (hidden > kMaxHidden) {
    return Error(control.At(n == 2 ? "gait_units" : "units_per_motion"),
                 absl::StrCat(n, " labels make ", controls, " control units and ",
                              t.num_free_hidden, " free ones, over the limit of ", kMaxHidden));
  }
  const int64_t code = int64_t{data::kNumBodyParts} * t.part_hidden;
  const int64_t past = int64_t{t.order} * code;
  const int64_t bytes = int64_t{sizeof(float)} * (code * past + hidden * past + code * hidden);
  const int64_t limit = kMaxModelFileBytes - kModelHeaderBytes;
  if (bytes > limit) {
    return Error(layers.At("order"),
                 absl::StrCat("layers.part_hidden ", t.part_hidden, " and layers.order ", t.order,
                              " make CRBM weights of ", bytes,
                              " bytes, over the model file's limit of ", limit));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Recipe> ParseRecipe(std::string_view text, const std::string& filename,
                                   const RecipeOptions& options) {
  tdbn::file::v1::Recipe proto;
  TextFormat::ParseInfoTree tree;
  CollectFirstError errors(filename);
  TextFormat::Parser parser;
  parser.RecordErrorsTo(&errors);
  parser.WriteLocationsTo(&tree);
  if (!parser.ParseFromString(std::string(text), &proto)) {
    return absl::InvalidArgumentError(errors.error().empty()
                                          ? absl::StrCat(filename, ": cannot parse the recipe")
                                          : errors.error());
  }
  const Locator at(filename, &tree, tdbn::file::v1::Recipe::descriptor(), filename);

  Recipe r;
  r.text = std::string(text);
  r.name = proto.name();
  if (r.name.empty()) return Error(filename, "recipe has no name");
  TDBN_RETURN_IF_ERROR(CheckUtf8(r.name, at.At("name"), "name"));

  TDBN_RETURN_IF_ERROR(
      Pick(proto.has_fps(), proto.fps(), 40.0, 1.0, 1000.0, at, "fps", "", &r.dataset.fps));
  r.dataset.root_motion = proto.has_root_motion() ? proto.root_motion() : true;
  TDBN_RETURN_IF_ERROR(Pick(proto.has_stddev_floor(), proto.stddev_floor(), 0.5f, 1e-6f, 1e6f, at,
                            "stddev_floor", "", &r.dataset.stddev_floor));

  if (proto.clips().empty()) return Error(filename, "recipe has no clips");
  const std::filesystem::path base = !options.data_root.empty()
                                         ? std::filesystem::path(options.data_root)
                                         : std::filesystem::path(filename).parent_path();
  std::set<std::string> names;
  for (int i = 0; i < proto.clips_size(); ++i) {
    const Locator clip_at = at.Nested("clips", i);
    RecipeClip clip;
    TDBN_RETURN_IF_ERROR(ReadClip(proto.clips(i), clip_at, base, options, &clip));
    if (!names.insert(clip.name).second) {
      return Error(at.At("clips", i), absl::StrCat("two clips are named \"", clip.name, "\""));
    }
    if (clip.capture_fps < r.dataset.fps) {
      return Error(at.At("clips", i),
                   absl::StrCat("clip ", clip.name, " is captured at ", clip.capture_fps,
                                " fps, below the model's ", r.dataset.fps, " fps"));
    }
    // data::Resample keeps every k-th frame (after a low-pass), so the rates must divide.
    const double ratio = clip.capture_fps / r.dataset.fps;
    if (std::abs(ratio - std::round(ratio)) > 1e-6 * ratio) {
      return Error(clip_at.At("capture_fps"),
                   absl::StrCat("clip ", clip.name, " is captured at ", clip.capture_fps,
                                " fps, which is not a whole multiple of the model's ",
                                r.dataset.fps, " fps"));
    }
    r.clips.push_back(std::move(clip));
  }

  model::TrainingConfig& t = r.training;
  const Locator layers = at.Nested("layers");
  const tdbn::file::v1::Layers& l = proto.layers();
  // The ranges TrainTdbn accepts, so that a recipe it would refuse is refused here, before any
  // clip is read.
  TDBN_RETURN_IF_ERROR(Pick(l.has_part_hidden(), l.part_hidden(), t.part_hidden, 1, 4096, layers,
                            "part_hidden", "layers.", &t.part_hidden));
  TDBN_RETURN_IF_ERROR(Pick(l.has_free_hidden(), l.free_hidden(), t.num_free_hidden, 0, 4096,
                            layers, "free_hidden", "layers.", &t.num_free_hidden));
  TDBN_RETURN_IF_ERROR(Pick(l.has_order(), l.order(), t.order, 1, model::kMaxOrder, layers, "order",
                            "layers.", &t.order));
  switch (l.part_decoder()) {
    case tdbn::file::v1::PART_DECODER_UNSPECIFIED:
    case tdbn::file::v1::PART_DECODER_TIED:
      t.part_decoder = model::PartDecoder::kTied;
      break;
    case tdbn::file::v1::PART_DECODER_LEAST_SQUARES:
      t.part_decoder = model::PartDecoder::kLeastSquares;
      break;
    default:
      return Error(layers.At("part_decoder"),
                   absl::StrCat("unknown part_decoder value ", l.part_decoder()));
  }
  const Locator control = at.Nested("control");
  const tdbn::file::v1::ControlLayer& c = proto.control();
  TDBN_RETURN_IF_ERROR(Pick(c.has_gait_units(), c.gait_units(), t.gait_control_units, 1, 4096,
                            control, "gait_units", "control.", &t.gait_control_units));
  TDBN_RETURN_IF_ERROR(Pick(c.has_units_per_motion(), c.units_per_motion(),
                            t.control_units_per_motion, 1, 4096, control, "units_per_motion",
                            "control.", &t.control_units_per_motion));
  TDBN_RETURN_IF_ERROR(CheckModelSize(r, layers, control));
  TDBN_RETURN_IF_ERROR(ReadSchedule(proto.part_rbm(), at.Nested("part_rbm"), "part_rbm",
                                    /*conditioned_on_past=*/false, &t.part_rbm));
  TDBN_RETURN_IF_ERROR(ReadSchedule(proto.crbm(), at.Nested("crbm"), "crbm",
                                    /*conditioned_on_past=*/true, &t.crbm));
  t.seed = proto.has_seed() ? proto.seed() : 1;

  const Locator gen = at.Nested("generation");
  const tdbn::file::v1::Generation& g = proto.generation();
  TDBN_RETURN_IF_ERROR(Pick(g.has_feedback_noise(), g.feedback_noise(), r.feedback_noise, 0.f, 10.f,
                            gen, "feedback_noise", "generation.", &r.feedback_noise));
  TDBN_RETURN_IF_ERROR(Pick(g.has_gibbs_steps(), g.gibbs_steps(), r.gibbs_steps, 1, 1000, gen,
                            "gibbs_steps", "generation.", &r.gibbs_steps));
  TDBN_RETURN_IF_ERROR(Pick(g.has_feedback_sampling(), g.feedback_sampling(), r.feedback_sampling,
                            0.f, 1.f, gen, "feedback_sampling", "generation.",
                            &r.feedback_sampling));
  TDBN_RETURN_IF_ERROR(Pick(g.has_control_prior(), g.control_prior(), r.control_prior, 0.f, 100.f,
                            gen, "control_prior", "generation.", &r.control_prior));
  TDBN_RETURN_IF_ERROR(Pick(g.has_transition_halflife_s(), g.transition_halflife_s(),
                            r.transition_halflife_s, 0.f, 10.f, gen, "transition_halflife_s",
                            "generation.", &r.transition_halflife_s));
  return r;
}

absl::StatusOr<Recipe> ReadRecipeFile(const std::string& path, const RecipeOptions& options) {
  absl::StatusOr<std::string> text = util::ReadFile(path, kMaxRecipeBytes);
  if (!text.ok()) return text.status();
  return ParseRecipe(*text, path, options);
}

std::map<std::string, std::string> RecipeHyperParameters(const Recipe& recipe) {
  std::map<std::string, std::string> h;
  const model::TrainingConfig& t = recipe.training;
  h["fps"] = absl::StrCat(recipe.dataset.fps);
  h["root_motion"] = recipe.dataset.root_motion ? "true" : "false";
  h["stddev_floor"] = absl::StrCat(recipe.dataset.stddev_floor);
  h["seed"] = absl::StrCat(t.seed);
  h["layers.part_hidden"] = absl::StrCat(t.part_hidden);
  h["layers.free_hidden"] = absl::StrCat(t.num_free_hidden);
  h["layers.order"] = absl::StrCat(t.order);
  h["layers.part_decoder"] =
      t.part_decoder == model::PartDecoder::kLeastSquares ? "least_squares" : "tied";
  h["control.gait_units"] = absl::StrCat(t.gait_control_units);
  h["control.units_per_motion"] = absl::StrCat(t.control_units_per_motion);
  for (auto [prefix, cd] : {std::pair{"part_rbm.", &t.part_rbm}, std::pair{"crbm.", &t.crbm}}) {
    const std::string p = prefix;
    h[p + "epochs"] = absl::StrCat(cd->epochs);
    h[p + "learning_rate"] = absl::StrCat(cd->learning_rate);
    h[p + "initial_momentum"] = absl::StrCat(cd->initial_momentum);
    h[p + "momentum"] = absl::StrCat(cd->final_momentum);
    h[p + "momentum_switch_epoch"] = absl::StrCat(cd->momentum_switch_epoch);
    h[p + "weight_decay"] = absl::StrCat(cd->weight_decay);
    h[p + "batch_size"] = absl::StrCat(cd->batch_size);
    h[p + "cd_k"] = absl::StrCat(cd->cd_k);
    h[p + "init_weight_stddev"] = absl::StrCat(cd->init_weight_stddev);
    if (cd == &t.crbm) h[p + "past_noise"] = absl::StrCat(cd->past_noise);
  }
  h["generation.feedback_noise"] = absl::StrCat(recipe.feedback_noise);
  h["generation.gibbs_steps"] = absl::StrCat(recipe.gibbs_steps);
  h["generation.feedback_sampling"] = absl::StrCat(recipe.feedback_sampling);
  h["generation.control_prior"] = absl::StrCat(recipe.control_prior);
  h["generation.transition_halflife_s"] = absl::StrCat(recipe.transition_halflife_s);
  return h;
}

}  // namespace tdbn::io
