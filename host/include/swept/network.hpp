#pragma once
// Network: the paper's residual MLP (section V-A) in its inference form, plus its file format.
//
// Inputs u = (x, y, z, q0[dof], q1[dof]) in SI units (metres, radians); the network sees
// u_n = (u - input_offset) .* input_scale. With width n and B blocks:
//     h_0 = W_in u_n + b_in                                   (W_in: n x in_dim)
//     h_i = h_{i-1} + s_i .* ReLU(W_i [h_{i-1}; u_n] + b_i)    i = 1..B  (W_i: n x (n + in_dim))
//     out = w_out . h_B + b_out;   signed distance (m) = out * output_scale
// so every block sees the network input concatenated to the previous block's output (the paper's
// jump connections, DeepSDF-style) and adds its result to that output (the skip connection).
// Training has Linear -> ReLU -> BatchNorm in each block. At export BatchNorm's affine map
// a*r + t is folded: |a| into W_i and b_i (ReLU commutes with a positive scale), sign(a) into s_i
// (+-1), and the shift t, which only accumulates along the skip path, into the biases of every
// later layer. tools/train/export.py documents and tests the fold.
//
// File: safetensors (8-byte little-endian header length, JSON header, raw little-endian tensors).
// Tensors (F32 or F16; F16 files are "16-bit variants"): input_offset [in_dim], input_scale
// [in_dim], input.weight [n, in_dim], input.bias [n], blocks.I.weight [n, n + in_dim],
// blocks.I.bias [n], blocks.I.scale [n], output.weight [1, n], output.bias [1].
// __metadata__ (string values): format = "swept-net", format_version = "1", robot, robot_hash,
// motion_type ("linear" | "spline"), dof, blocks, width, input_layout ("x,y,z,q0[dof],q1[dof]"),
// output_unit ("mm" | "m"), output_scale (metres per output unit), training (JSON text).
//
// Bound input (format_version "2", issue 12): the network also takes b = min(LB(x), clamp), the
// certified swept-sphere lower bound of swept/swept_bound.hpp for the row's motion, as a fourth
// per-point input right after x: u = (x, y, z, b, q0[dof], q1[dof]), input_layout
// "x,y,z,b,q0[dof],q1[dof]", and __metadata__ bound_input = JSON {"sphere_cell", "max_step",
// "chunk", "clamp_m", "base"} says which bound (the SweptBound that boundFor in swept_bound.hpp
// builds from it). With base, the network predicts the bound's correction:
//     signed distance (m) = b + out * output_scale.
// A reader that only knows version 1 refuses such a file by its version, not by a shape.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace swept {

/// The bound a network takes as input (see the file comment). Plain numbers, so that this header
/// does not depend on the bound's.
struct BoundInput {
  double sphere_cell = 0.07;  ///< SphereModelOptions::cell (m)
  double max_step = 0.1;      ///< SweptBoundOptions::max_step (m)
  int chunk = 8;              ///< SweptBoundOptions::chunk
  double clamp = 1.0;         ///< b = min(LB, clamp) (m), > 0
  bool base = true;           ///< the output corrects b (else b is only an input)
  bool operator==(const BoundInput&) const = default;
  /// The metadata text ({"sphere_cell": ..., ...}).
  std::string json() const;
  /// What is out of range, naming the field and the range expected, or "" when every field is
  /// in it: sphere_cell and max_step in [1 mm, 10 m] (a finer cover or step would take minutes and
  /// gigabytes per motion), chunk in [1, 4096], clamp_m in (0, 100 m], all finite.
  std::string problem() const;
};

struct DenseLayer {
  Eigen::MatrixXf weight;  ///< out x in, row-major semantics as in PyTorch (y = W x + b)
  Eigen::VectorXf bias;
};

struct NetworkInfo {
  std::string robot;        ///< robot name the model was trained for
  std::string robot_hash;   ///< RobotModel::urdfHash() of that robot
  std::string motion_type;  ///< "linear" or "spline"
  std::string output_unit = "mm";
  std::string training;     ///< JSON text: dataset, command, epochs, measured MAE ...
  bool fp16_weights = false;  ///< the file stored F16 tensors (a 16-bit variant)
};

struct Network {
  NetworkInfo info;
  int dof = 0;
  int width = 0;
  int blocks = 0;
  Eigen::VectorXf input_offset, input_scale;  ///< in_dim each
  DenseLayer input;                           ///< width x in_dim
  std::vector<DenseLayer> block;              ///< blocks x (width x (width + in_dim))
  std::vector<Eigen::VectorXf> block_scale;   ///< blocks x width, the folded BatchNorm sign
  DenseLayer output;                          ///< 1 x width
  float output_scale = 0.001f;                ///< metres per output unit
  std::optional<BoundInput> bound_input;      ///< set: the input holds b after x (file comment)

  /// 3 + 2 dof, plus one for the bound input.
  int inputDim() const { return 3 + 2 * dof + (bound_input ? 1 : 0); }
  /// Per-point input columns ahead of q0: 3 (x) or 4 (x, b).
  int pointInputs() const { return bound_input ? 4 : 3; }
  /// Multiply-adds per point and motion, for GFLOP/s figures (2 flops each).
  double flopsPerEvaluation() const;
  /// Throws std::invalid_argument naming the first tensor whose shape or values are wrong.
  void validate() const;

  /// Random weights (He-like scale, scales of +-1, a realistic normalization) for tests and
  /// benches. Deterministic in `seed`. With `bound`, a network with that bound input.
  static Network random(int dof, int width, int blocks, uint64_t seed, std::optional<BoundInput> bound = std::nullopt);

  /// Loads a safetensors file. Throws std::invalid_argument naming the file and what is wrong:
  /// unreadable, truncated, corrupt header, wrong format/version, missing or mis-shaped tensor.
  static Network load(const std::string& path);
  /// Writes a safetensors file (F32, or F16 when `fp16` is set).
  void save(const std::string& path, bool fp16 = false) const;

  /// Throws std::invalid_argument when the file was trained for another robot or motion type.
  void requireCompatible(const std::string& robot_hash, const std::string& motion_type) const;
};

/// The oracle: one evaluation in double precision, straight from the equations above. Returns the
/// signed distance in metres. Slow; every fast backend is tested against it.
double evaluateReference(const Network& net, const Eigen::Vector3d& p_WQ,
                         const Eigen::VectorXd& q0, const Eigen::VectorXd& q1);
/// The same for a network with a bound input: `bound` is b = min(LB(x), clamp) of the row's
/// motion. Throws std::invalid_argument when the network has no bound input (and the overload
/// above throws when it has one).
double evaluateReference(const Network& net, const Eigen::Vector3d& p_WQ, double bound,
                         const Eigen::VectorXd& q0, const Eigen::VectorXd& q1);

/// The measured mean absolute error (m) recorded in a network file's training JSON (NetworkInfo::
/// training), or -1 when it records none.
double measuredMae(const std::string& training_json);
/// The measured p99 absolute error (m) recorded there, or -1: the allowance sweptd and the benches
/// cull with (cap = margin + p99).
double measuredP99(const std::string& training_json);
/// The first-loop slack (m, GccOptions::first_loop_slack) the record says this network was tuned
/// for (first_loop_slack_m, else first_loop_slack_mm converted), or -1 when it names none. The
/// slack belongs to the network: a network that predicts low near the surface puts more free
/// motions just below the margin, and its first loop must check further below it
/// (assets/models/kr6r900_linear_bound_q20.md). sweptd and the benches use it unless told a slack.
double recordedFirstLoopSlack(const std::string& training_json);

}  // namespace swept
