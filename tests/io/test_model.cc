#include "tests/io/test_model.h"

#include <random>
#include <string>

#include "gtest/gtest.h"

namespace tdbn::io::testing {
namespace {

using mocap::Dof;
using model::MatrixF;
using model::VectorF;

struct Filler {
  std::mt19937 rng{1234};
  std::normal_distribution<float> normal{0.f, 1.f};
  MatrixF Matrix(int rows, int cols) {
    MatrixF m(rows, cols);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = normal(rng);
    return m;
  }
  VectorF Vector(int size) { return Matrix(size, 1); }
};

mocap::Bone MakeBone(std::string name, int id, int parent, std::vector<Dof> dofs, double length) {
  mocap::Bone b;
  b.name = std::move(name);
  b.id = id;
  b.direction = Eigen::Vector3d(0.1 * id, -0.9, 0.3).normalized();
  b.length = length;
  b.axis_deg = Eigen::Vector3d(1.5 * id, -20.25, 7.125);
  b.axis_order = "XYZ";
  b.dofs = std::move(dofs);
  b.parent = parent;
  return b;
}

}  // namespace

model::Model MakeTestModel() {
  Filler fill;
  model::Model m;
  m.name = "test-model";
  m.fps = 40;

  mocap::Skeleton& s = m.skeleton;
  s.name = "tiny";
  s.mass = 1.0;
  s.length_unit = 0.45;
  s.degrees = true;
  s.bones.push_back(
      MakeBone("root", 0, -1, {Dof::kTx, Dof::kTy, Dof::kTz, Dof::kRx, Dof::kRy, Dof::kRz}, 0));
  s.bones[0].axis_deg.setZero();
  s.bones.push_back(MakeBone("lowerback", 11, 0, {Dof::kRx, Dof::kRy, Dof::kRz}, 2.0));
  s.bones.push_back(MakeBone("lhumerus", 18, 1, {Dof::kRx}, 5.5));
  s.bones.push_back(MakeBone("rhumerus", 25, 1, {Dof::kRz}, 5.25));
  s.bones.push_back(MakeBone("lfemur", 2, 0, {Dof::kRy}, 7.0));
  s.bones.push_back(MakeBone("rfemur", 7, 0, {Dof::kRx}, 7.5));
  s.bones[0].children = {4, 5, 1};  // hierarchy order, not index order
  s.bones[1].children = {2, 3};
  s.root_position = Eigen::Vector3d(1, 2, 3);
  s.root_orientation_deg = Eigen::Vector3d(0, 90, -4.5);

  data::ChannelLayout& l = m.layout;
  l.joint_channels = {{0, Dof::kRx}, {0, Dof::kRy}, {0, Dof::kRz}, {1, Dof::kRx}, {1, Dof::kRy},
                      {1, Dof::kRz}, {2, Dof::kRx}, {3, Dof::kRz}, {4, Dof::kRy}, {5, Dof::kRx}};
  l.feature_names = {"root.rx",
                     "root.ry",
                     "root.rz",
                     "lowerback.rx",
                     "lowerback.ry",
                     "lowerback.rz",
                     "lhumerus.rx",
                     "rhumerus.rz",
                     "lfemur.ry",
                     "rfemur.rx",
                     "root.forward_velocity",
                     "root.lateral_velocity",
                     "root.heading_rate",
                     "root.height"};
  l.root_motion = true;
  l.part_features = {{{0, 1, 2, 3, 4, 5, 10, 11, 12, 13}, {6}, {7}, {8}, {9}}};
  const int num_features = l.num_features();
  m.normalizer.mean = fill.Vector(num_features);
  m.normalizer.stddev = fill.Vector(num_features).cwiseAbs().array() + 0.5f;

  const int hidden[data::kNumBodyParts] = {3, 2, 2, 2, 1};
  int code_size = 0;
  for (int p = 0; p < data::kNumBodyParts; ++p) {
    const int visible = static_cast<int>(l.part_features[p].size());
    m.parts[p] = {fill.Matrix(visible, hidden[p]), fill.Vector(visible), fill.Vector(hidden[p])};
    // Parts 1 and 3 carry a refit decoder; the others decode with their RBM (tied).
    if (p == 1 || p == 3) m.decoders[p] = {fill.Matrix(visible, hidden[p]), fill.Vector(visible)};
    code_size += hidden[p];
  }

  model::CrbmParams& c = m.crbm;
  c.order = 2;
  c.num_control = 4;
  c.num_free_hidden = 1;
  const int h = c.num_control + c.num_free_hidden;
  c.w = fill.Matrix(code_size, h);
  c.a = fill.Matrix(code_size, c.order * code_size);
  c.bp = fill.Matrix(h, c.order * code_size);
  c.b = fill.Vector(code_size);
  c.c = fill.Vector(h);

  m.controls.push_back({"walk", VectorF::Zero(4)});
  m.controls.push_back({"run", VectorF::Ones(4)});
  m.controls.push_back({"half", VectorF::Constant(4, 0.5f)});

  m.seed_clips.push_back({"35_01", "walk", fill.Matrix(code_size, 7)});
  m.seed_clips.push_back({"13_29[1921:2700]", "bend", fill.Matrix(code_size, 5)});
  m.hyper_parameters = {{"part_rbm.epochs", "300"}, {"crbm.learning_rate", "0.001"}};

  m.provenance.data_sha256 = {{"35.asf", std::string(64, 'a')},
                              {"35_01.amc", std::string(64, 'b')}};
  m.provenance.seed = 0xfeedfacecafebeefULL;
  m.provenance.library_version = "0.1.0";
  m.provenance.recipe = "name: \"test\"\nclips { label: \"walk\" }\n";
  m.provenance.created_unix_seconds = 1765000000;
  return m;
}

namespace {

void ExpectMatrixEq(const MatrixF& e, const MatrixF& a, const std::string& what) {
  ASSERT_EQ(e.rows(), a.rows()) << what;
  ASSERT_EQ(e.cols(), a.cols()) << what;
  for (Eigen::Index i = 0; i < e.size(); ++i) {
    ASSERT_EQ(e.data()[i], a.data()[i]) << what << " element " << i;
  }
}

void ExpectVectorEq(const VectorF& e, const VectorF& a, const std::string& what) {
  ExpectMatrixEq(e, a, what);
}

}  // namespace

void ExpectModelsEqual(const model::Model& e, const model::Model& a) {
  EXPECT_EQ(e.name, a.name);
  EXPECT_EQ(e.fps, a.fps);
  EXPECT_EQ(e.skeleton.name, a.skeleton.name);
  EXPECT_EQ(e.skeleton.mass, a.skeleton.mass);
  EXPECT_EQ(e.skeleton.length_unit, a.skeleton.length_unit);
  EXPECT_EQ(e.skeleton.degrees, a.skeleton.degrees);
  EXPECT_EQ(e.skeleton.root_position, a.skeleton.root_position);
  EXPECT_EQ(e.skeleton.root_orientation_deg, a.skeleton.root_orientation_deg);
  ASSERT_EQ(e.skeleton.bones.size(), a.skeleton.bones.size());
  for (size_t i = 0; i < e.skeleton.bones.size(); ++i) {
    const mocap::Bone& eb = e.skeleton.bones[i];
    const mocap::Bone& ab = a.skeleton.bones[i];
    EXPECT_EQ(eb.name, ab.name) << i;
    EXPECT_EQ(eb.id, ab.id) << i;
    EXPECT_EQ(eb.direction, ab.direction) << i;
    EXPECT_EQ(eb.length, ab.length) << i;
    EXPECT_EQ(eb.axis_deg, ab.axis_deg) << i;
    EXPECT_EQ(eb.axis_order, ab.axis_order) << i;
    EXPECT_EQ(eb.dofs, ab.dofs) << i;
    EXPECT_EQ(eb.parent, ab.parent) << i;
    EXPECT_EQ(eb.children, ab.children) << i;
  }
  EXPECT_EQ(e.layout.joint_channels, a.layout.joint_channels);
  EXPECT_EQ(e.layout.feature_names, a.layout.feature_names);
  EXPECT_EQ(e.layout.root_motion, a.layout.root_motion);
  EXPECT_EQ(e.layout.part_features, a.layout.part_features);
  ExpectVectorEq(e.normalizer.mean, a.normalizer.mean, "normalizer.mean");
  ExpectVectorEq(e.normalizer.stddev, a.normalizer.stddev, "normalizer.stddev");
  for (int p = 0; p < data::kNumBodyParts; ++p) {
    ExpectMatrixEq(e.parts[p].w, a.parts[p].w, "part w " + std::to_string(p));
    ExpectVectorEq(e.parts[p].b, a.parts[p].b, "part b " + std::to_string(p));
    ExpectVectorEq(e.parts[p].c, a.parts[p].c, "part c " + std::to_string(p));
    EXPECT_EQ(e.decoders[p].tied(), a.decoders[p].tied()) << "part " << p;
    ExpectMatrixEq(e.decoders[p].w, a.decoders[p].w, "decoder w " + std::to_string(p));
    ExpectVectorEq(e.decoders[p].b, a.decoders[p].b, "decoder b " + std::to_string(p));
  }
  EXPECT_EQ(e.crbm.order, a.crbm.order);
  EXPECT_EQ(e.crbm.num_control, a.crbm.num_control);
  EXPECT_EQ(e.crbm.num_free_hidden, a.crbm.num_free_hidden);
  ExpectMatrixEq(e.crbm.w, a.crbm.w, "crbm.w");
  ExpectMatrixEq(e.crbm.a, a.crbm.a, "crbm.a");
  ExpectMatrixEq(e.crbm.bp, a.crbm.bp, "crbm.bp");
  ExpectVectorEq(e.crbm.b, a.crbm.b, "crbm.b");
  ExpectVectorEq(e.crbm.c, a.crbm.c, "crbm.c");
  ASSERT_EQ(e.controls.size(), a.controls.size());
  for (size_t i = 0; i < e.controls.size(); ++i) {
    EXPECT_EQ(e.controls[i].name, a.controls[i].name);
    ExpectVectorEq(e.controls[i].pattern, a.controls[i].pattern, "control " + e.controls[i].name);
  }
  ASSERT_EQ(e.seed_clips.size(), a.seed_clips.size());
  for (size_t i = 0; i < e.seed_clips.size(); ++i) {
    EXPECT_EQ(e.seed_clips[i].name, a.seed_clips[i].name);
    EXPECT_EQ(e.seed_clips[i].label, a.seed_clips[i].label);
    ExpectMatrixEq(e.seed_clips[i].codes, a.seed_clips[i].codes, "seed " + e.seed_clips[i].name);
  }
  EXPECT_EQ(e.hyper_parameters, a.hyper_parameters);
  EXPECT_EQ(e.provenance.data_sha256, a.provenance.data_sha256);
  EXPECT_EQ(e.provenance.seed, a.provenance.seed);
  EXPECT_EQ(e.provenance.library_version, a.provenance.library_version);
  EXPECT_EQ(e.provenance.recipe, a.provenance.recipe);
  EXPECT_EQ(e.provenance.created_unix_seconds, a.provenance.created_unix_seconds);
}

}  // namespace tdbn::io::testing
