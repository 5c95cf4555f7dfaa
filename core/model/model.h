// A trained Temporal DBN with everything needed to generate and export motion: weights of the five
// part RBMs and the CRBM, the feature layout and normalisation, the skeleton, the named controls.
#ifndef TDBN_CORE_MODEL_MODEL_H_
#define TDBN_CORE_MODEL_MODEL_H_

#include <Eigen/Core>
#include <array>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/data/dataset.h"
#include "core/mocap/skeleton.h"

namespace tdbn::model {

using MatrixF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor>;
using VectorF = Eigen::VectorXf;

// Gaussian (unit variance) visible, Bernoulli hidden. v | h ~ N(W h + b, I); h | v ~ σ(Wᵀ v + c).
struct RbmParams {
  MatrixF w;  // visible x hidden
  VectorF b;  // visible bias
  VectorF c;  // hidden bias
};

// How a part's code becomes its standardised features in generation: features = w code + b. Empty
// (the paper's, and the default for hand-made models) = the RBM's own mean E[v | h] = W h + b; a
// refit decoder is the least-squares readout of the real frames from their mean-field codes,
// which keeps the range of motion the unit-variance RBM's mean shrinks (see TrainingConfig).
struct LinearDecoder {
  MatrixF w;  // visible x hidden; empty = tied to the part RBM
  VectorF b;  // visible

  bool tied() const { return w.size() == 0; }
};

// The longest past a CRBM may condition on (frames).
inline constexpr int kMaxOrder = 64;

// Binary visible (the parts' codes), `order` past-visible layers with directed edges to the visible
// (A) and hidden (B) layers. Hidden = control units (clamped to a pattern) then free units.
struct CrbmParams {
  int order = 3;
  int num_control = 0;
  int num_free_hidden = 0;
  MatrixF w;   // visible x hidden
  MatrixF a;   // visible x (order * visible); past column block k-1 holds frame t-k
  MatrixF bp;  // hidden x (order * visible)
  VectorF b;   // visible bias
  VectorF c;   // hidden bias
};

// A named motion the control layer was trained on, and its clamped pattern.
struct ControlDef {
  std::string name;  // "walk"
  VectorF pattern;   // num_control values in [0, 1]
};

struct Provenance {
  std::map<std::string, std::string> data_sha256;  // file name -> hex digest
  uint64_t seed = 0;
  std::string library_version;
  std::string recipe;                // the recipe text the model was trained from
  int64_t created_unix_seconds = 0;  // when training finished (UTC); 0 = unknown
};

struct Model {
  std::string name;
  mocap::Skeleton skeleton;  // for export (BVH) and for clients to rig
  data::ChannelLayout layout;
  data::Normalizer normalizer;
  double fps = 40.0;
  std::array<RbmParams, data::kNumBodyParts> parts;
  std::array<LinearDecoder, data::kNumBodyParts> decoders;  // per part; tied unless refit
  CrbmParams crbm;
  std::vector<ControlDef> controls;
  // Encoded (mean-field) training sequences, per clip, to seed generators and replay parts.
  struct SeedClip {
    std::string name;
    std::string label;
    MatrixF codes;  // code_size x frames
  };
  std::vector<SeedClip> seed_clips;
  std::map<std::string, std::string> hyper_parameters;  // as trained, for the record
  Provenance provenance;

  int code_size() const;  // Σ part hidden sizes (150)
  // The matrix and bias that decode part p's code (the refit decoder, or the RBM's own).
  const MatrixF& decoder_w(int p) const { return decoders[p].tied() ? parts[p].w : decoders[p].w; }
  const VectorF& decoder_b(int p) const { return decoders[p].tied() ? parts[p].b : decoders[p].b; }
  absl::Status Validate() const;  // every shape consistent; run once on load
};

}  // namespace tdbn::model

#endif  // TDBN_CORE_MODEL_MODEL_H_
