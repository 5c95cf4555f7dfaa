#include "core/model/model.h"

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace tdbn::model {
namespace {

absl::Status Shape(absl::string_view what, Eigen::Index rows, Eigen::Index cols,
                   Eigen::Index want_rows, Eigen::Index want_cols) {
  if (rows == want_rows && cols == want_cols) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat("model: ", what, " is ", rows, " x ", cols,
                                                 ", expected ", want_rows, " x ", want_cols));
}

template <typename M>
absl::Status Finite(absl::string_view what, const M& m) {
  if (m.allFinite()) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat("model: ", what, " has NaN or Inf values"));
}

#define TDBN_RETURN_IF_ERROR(expr)            \
  do {                                        \
    if (absl::Status _s = (expr); !_s.ok()) { \
      return _s;                              \
    }                                         \
  } while (0)

constexpr const char* kPartNames[data::kNumBodyParts] = {"trunk", "left_arm", "right_arm",
                                                         "left_leg", "right_leg"};

}  // namespace

int Model::code_size() const {
  int size = 0;
  for (const RbmParams& part : parts) size += static_cast<int>(part.c.size());
  return size;
}

absl::Status Model::Validate() const {
  constexpr int kMaxUnits = 1 << 16;
  const int num_features = layout.num_features();
  if (num_features < 1) return absl::InvalidArgumentError("model: the layout has no features");
  if (!(fps > 0 && fps <= 10000)) {
    return absl::InvalidArgumentError(absl::StrCat("model: fps ", fps, " out of range"));
  }
  TDBN_RETURN_IF_ERROR(Shape("normalizer.mean", normalizer.mean.size(), 1, num_features, 1));
  TDBN_RETURN_IF_ERROR(Shape("normalizer.stddev", normalizer.stddev.size(), 1, num_features, 1));
  TDBN_RETURN_IF_ERROR(Finite("normalizer.mean", normalizer.mean));
  TDBN_RETURN_IF_ERROR(Finite("normalizer.stddev", normalizer.stddev));
  if (!(normalizer.stddev.array() > 0).all()) {
    return absl::InvalidArgumentError("model: normalizer.stddev has non-positive entries");
  }
  std::vector<int> seen(num_features, 0);
  for (int p = 0; p < data::kNumBodyParts; ++p) {
    const std::string name = kPartNames[p];
    const RbmParams& rbm = parts[p];
    const auto& features = layout.part_features[p];
    for (int f : features) {
      if (f < 0 || f >= num_features || seen[f]++) {
        return absl::InvalidArgumentError(absl::StrCat("model: layout feature index ", f,
                                                       " of part ", name,
                                                       " is out of range or assigned twice"));
      }
    }
    const int nv = static_cast<int>(features.size());
    const int nh = static_cast<int>(rbm.c.size());
    if (nh < 1 || nh > kMaxUnits) {
      return absl::InvalidArgumentError(
          absl::StrCat("model: part ", name, " has ", nh, " hidden units"));
    }
    TDBN_RETURN_IF_ERROR(Shape(name + ".w", rbm.w.rows(), rbm.w.cols(), nv, nh));
    TDBN_RETURN_IF_ERROR(Shape(name + ".b", rbm.b.size(), 1, nv, 1));
    TDBN_RETURN_IF_ERROR(Finite(name + ".w", rbm.w));
    TDBN_RETURN_IF_ERROR(Finite(name + ".b", rbm.b));
    TDBN_RETURN_IF_ERROR(Finite(name + ".c", rbm.c));
    if (const LinearDecoder& d = decoders[p]; !d.tied() || d.b.size() != 0) {
      TDBN_RETURN_IF_ERROR(Shape(name + ".decoder_w", d.w.rows(), d.w.cols(), nv, nh));
      TDBN_RETURN_IF_ERROR(Shape(name + ".decoder_b", d.b.size(), 1, nv, 1));
      TDBN_RETURN_IF_ERROR(Finite(name + ".decoder_w", d.w));
      TDBN_RETURN_IF_ERROR(Finite(name + ".decoder_b", d.b));
    }
  }
  for (int f = 0; f < num_features; ++f) {
    if (!seen[f]) {
      return absl::InvalidArgumentError(
          absl::StrCat("model: feature ", f, " belongs to no body part"));
    }
  }

  const int nv = code_size();
  const CrbmParams& c = crbm;
  if (c.order < 1 || c.order > kMaxOrder) {
    return absl::InvalidArgumentError(absl::StrCat("model: crbm.order ", c.order, " out of range"));
  }
  if (c.num_control < 0 || c.num_free_hidden < 0 || c.num_control + c.num_free_hidden > kMaxUnits) {
    return absl::InvalidArgumentError("model: crbm hidden unit counts out of range");
  }
  const int nh = c.num_control + c.num_free_hidden;
  TDBN_RETURN_IF_ERROR(Shape("crbm.w", c.w.rows(), c.w.cols(), nv, nh));
  TDBN_RETURN_IF_ERROR(Shape("crbm.a", c.a.rows(), c.a.cols(), nv, c.order * nv));
  TDBN_RETURN_IF_ERROR(Shape("crbm.bp", c.bp.rows(), c.bp.cols(), nh, c.order * nv));
  TDBN_RETURN_IF_ERROR(Shape("crbm.b", c.b.size(), 1, nv, 1));
  TDBN_RETURN_IF_ERROR(Shape("crbm.c", c.c.size(), 1, nh, 1));
  TDBN_RETURN_IF_ERROR(Finite("crbm.w", c.w));
  TDBN_RETURN_IF_ERROR(Finite("crbm.a", c.a));
  TDBN_RETURN_IF_ERROR(Finite("crbm.bp", c.bp));
  TDBN_RETURN_IF_ERROR(Finite("crbm.b", c.b));
  TDBN_RETURN_IF_ERROR(Finite("crbm.c", c.c));

  if (controls.empty()) return absl::InvalidArgumentError("model: no controls");
  for (const ControlDef& control : controls) {
    if (control.name.empty()) return absl::InvalidArgumentError("model: a control has no name");
    TDBN_RETURN_IF_ERROR(
        Shape("control " + control.name, control.pattern.size(), 1, c.num_control, 1));
    TDBN_RETURN_IF_ERROR(Finite("control " + control.name, control.pattern));
  }
  if (seed_clips.empty()) return absl::InvalidArgumentError("model: no seed clips");
  for (const SeedClip& clip : seed_clips) {
    if (clip.codes.rows() != nv || clip.codes.cols() <= c.order) {
      return absl::InvalidArgumentError(
          absl::StrCat("model: seed clip ", clip.name, " is ", clip.codes.rows(), " x ",
                       clip.codes.cols(), ", expected ", nv, " x more than ", c.order, " frames"));
    }
    TDBN_RETURN_IF_ERROR(Finite("seed clip " + clip.name, clip.codes));
  }
  return absl::OkStatus();
}

}  // namespace tdbn::model
