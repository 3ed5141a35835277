// CpuEvaluator: the network of swept/network.hpp over points x motions on all cores.
//
// Work layout. Every (motion k, point i) pair is one row r = k * N + i (motion-major, so the
// all-distances output is written in place). Rows are cut into tiles of `tile_rows` rows; a tile is
// one task. Per tile, a row-major activation matrix H (tile_rows x width) goes through the blocks:
//     A = H * W_h^T                       (GEMM, the only O(width^2) work)
//     H += s .* ReLU(A + C_b[k] + W_x x_i) (epilogue: C_b[k] = W_q q_k + b is per motion,
//                                          computed once per call; W_x x_i is 3 FMAs per element)
// so the input concatenation of the jump connections costs nothing per point beyond those 3 FMAs.
// The GEMM is oneDNN's (fp32, or bf16 on AVX512_BF16 CPUs; see dnnl_block_gemm.cpp for why not
// Eigen's), or Eigen's when SWEPT_CPU_GEMM=eigen (fp32 only; an independent path kept for
// cross-checks). bf16: the GEMM takes a bf16 copy of H (written by the epilogue) and bf16 weights,
// accumulates in fp32; H itself, the skip sums and everything else stay fp32.
// Tiles are sized so H and A stay in L2 while the GEMM streams the weights.
//
// Culling (EvaluateOptions::bounds): the surviving (point, motion) pairs are compacted, still
// motion-major, into a list of row numbers k * N + i, and the tiles run over that list, so every
// tile is full of pairs the network must see and a motion whose points are all culled costs nothing.
// A network with a bound input (Network::bound_input) always runs over such a list, with each
// pair's b = min(LB, clamp) beside it: b is a fourth per-point column of the input layer and of
// every block (one more FMA per element), and with `base` the output adds b.
//
// The per-motion minimum is merged across tiles with an atomic 64-bit minimum of
// (order-preserving bits of the distance, point index): the smallest distance wins and ties go to
// the smallest point index, whatever order the tasks ran in, so results are deterministic.
#include "swept/cpu_evaluator.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cpuid.h>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include "dnnl_block_gemm.hpp"
#include "swept/error.hpp"
#include "swept/swept_bound.hpp"

namespace swept {
namespace {

using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Maps a float to an unsigned key with the same order (negative floats reversed); NaN maps above
// +infinity so that it never wins a minimum.
uint32_t orderedBits(float d) {
  if (std::isnan(d)) return 0xffffffffu;
  uint32_t bits;
  std::memcpy(&bits, &d, 4);
  return (bits & 0x80000000u) ? ~bits : (bits | 0x80000000u);
}

float fromOrderedBits(uint32_t key) {
  if (key == 0xffffffffu) return std::numeric_limits<float>::quiet_NaN();
  const uint32_t bits = (key & 0x80000000u) ? (key & 0x7fffffffu) : ~key;
  float d;
  std::memcpy(&d, &bits, 4);
  return d;
}

// A motion's answer from its running minimum key (ordered distance bits << 32 | point): no key is
// no point; at or beyond `cap` (culling, +infinity otherwise) it is {cap, -1}; without the bound a
// bound-input network needs, -infinity.
MotionClearance decodeBest(uint64_t key, float cap, bool no_bound) {
  if (no_bound) return {-std::numeric_limits<float>::infinity(), -1};
  const uint32_t bits = static_cast<uint32_t>(key >> 32);
  MotionClearance c{fromOrderedBits(bits), bits == 0xffffffffu ? -1 : static_cast<int32_t>(key & 0xffffffffu)};
  if (!(c.distance < cap)) c = {cap, -1};
  return c;
}

void atomicMin(std::atomic<uint64_t>& target, uint64_t value) {
  uint64_t current = target.load(std::memory_order_relaxed);
  while (value < current && !target.compare_exchange_weak(current, value, std::memory_order_relaxed)) {
  }
}

// Rows per tile: H and A (2 x rows x width floats) within about 1 MiB (256 rows at width 512, the
// fastest of 64..512 on Zen 5 with oneDNN's fp32 GEMM; bf16 was insensitive). A multiple of 16.
// SWEPT_CPU_TILE_ROWS overrides it, for tuning on another CPU.
int tileRowsFor(int width) {
  if (const char* env = std::getenv("SWEPT_CPU_TILE_ROWS")) {
    const int rows = std::atoi(env);
    if (rows >= 16 && rows <= 8192 && rows % 16 == 0) return rows;
  }
  const int rows = (1024 * 1024) / (2 * 4 * std::max(width, 1));
  return std::clamp(rows / 16 * 16, 32, 512);
}

std::string describeRow(const char* what, Eigen::Index row, const float* values, Eigen::Index count) {
  std::ostringstream os;
  os.precision(9);
  os << what << " row " << row << " has a non-finite value: (";
  for (Eigen::Index j = 0; j < count; ++j) os << (j ? ", " : "") << values[j];
  os << ")";
  return os.str();
}

}  // namespace

bool CpuEvaluator::bf16Supported() {
  // AVX512_BF16 is CPUID leaf 7, sub-leaf 1, EAX bit 5; __builtin_cpu_supports("avx512f") also
  // checks that the OS saves the AVX-512 state.
  unsigned eax = 0, ebx = 0, ecx = 0, edx = 0;
  if (!__builtin_cpu_supports("avx512f")) return false;
  if (!__get_cpuid_count(7, 1, &eax, &ebx, &ecx, &edx)) return false;
  return (eax >> 5) & 1u;
}

struct CpuEvaluator::Impl {
  Network net;
  Precision precision;
  int threads;
  int tile_rows;
  tbb::task_arena arena;

  // Split weights (see the file comment); W_h^T row-major is the K x N operand both GEMMs take.
  std::vector<RowMatrix> block_hidden_t;  ///< W_h^T per block, width x width
  int point_inputs;                       ///< 3 (x) or 4 (x, b)
  RowMatrix point_weights;                ///< (blocks + 1) x point_inputs rows of width: W_x^T (and W_b^T)
  RowMatrix motion_weights_t;             ///< 2 dof x ((blocks + 1) width): W_q^T of input then blocks
  Eigen::RowVectorXf motion_bias;         ///< (blocks + 1) width: b_in then b_i
  Eigen::VectorXf scale_all;              ///< blocks x width, the folded BatchNorm signs
  Eigen::VectorXf output_weight;
  float output_bias;

  struct Scratch {
    RowMatrix h, a;
    Eigen::VectorXf out;
    std::vector<uint16_t> h_bf16;  // bf16 copy of h, the GEMM's input on the bf16 path
    std::unique_ptr<DnnlBlockGemm::Context, void (*)(DnnlBlockGemm::Context*)> gemm{nullptr, nullptr};
    std::unique_ptr<DnnlBlockGemm::Context, void (*)(DnnlBlockGemm::Context*)> gemm_small{nullptr, nullptr};
  };
  tbb::enumerable_thread_specific<Scratch> scratch;
  std::unique_ptr<DnnlBlockGemm> gemm;  ///< null: the Eigen GEMM (SWEPT_CPU_GEMM=eigen, fp32 only)
  /// The same GEMMs for tiles of at most kSmallRows rows (null when tiles are that small anyway):
  /// culling leaves a single-motion call a few dozen pairs, and a full tile's GEMM (512 rows at
  /// width 128) would cost several times the work those rows need.
  static constexpr int kSmallRows = 64;
  std::unique_ptr<DnnlBlockGemm> gemm_small;

  Impl(Network n, Precision p, int t)
      : net(std::move(n)),
        precision(p),
        threads(t > 0 ? t : tbb::info::default_concurrency()),
        tile_rows(tileRowsFor(net.width)),
        arena(threads) {
    const int w = net.width, nq = 2 * net.dof, nb = net.blocks;
    point_inputs = net.pointInputs();
    const int pi = point_inputs;
    point_weights.resize(pi * (nb + 1), w);
    motion_weights_t.resize(nq, (nb + 1) * w);
    motion_bias.resize((nb + 1) * w);
    point_weights.topRows(pi) = net.input.weight.leftCols(pi).transpose();
    motion_weights_t.leftCols(w) = net.input.weight.rightCols(nq).transpose();
    motion_bias.head(w) = net.input.bias.transpose();
    scale_all.resize(static_cast<Eigen::Index>(nb) * w);
    for (int b = 0; b < nb; ++b) {
      const Eigen::MatrixXf& W = net.block[b].weight;  // w x (w + in): [h | x (b) | q]
      block_hidden_t.push_back(W.leftCols(w).transpose());
      point_weights.middleRows(pi * (b + 1), pi) = W.middleCols(w, pi).transpose();
      motion_weights_t.middleCols((b + 1) * w, w) = W.rightCols(nq).transpose();
      motion_bias.segment((b + 1) * w, w) = net.block[b].bias.transpose();
      scale_all.segment(static_cast<Eigen::Index>(b) * w, w) = net.block_scale[b];
    }
    output_weight = net.output.weight.row(0).transpose();
    output_bias = net.output.bias[0];
    const char* choice = std::getenv("SWEPT_CPU_GEMM");
    const bool eigen = precision == Precision::Fp32 && choice && std::string(choice) == "eigen";
    if (!eigen && net.blocks > 0) {
      gemm = std::make_unique<DnnlBlockGemm>(block_hidden_t, tile_rows, precision == Precision::Bf16);
      if (tile_rows > kSmallRows)
        gemm_small = std::make_unique<DnnlBlockGemm>(block_hidden_t, kSmallRows, precision == Precision::Bf16);
    }
  }

  EvaluateResult evaluateSettling(const PointCloud& points, const RowMatrix& x_norm, const RowMatrix& motion_terms,
                                  const EvaluateOptions& options);

  // Runs one tile: rows [row_begin, row_end) of the flattened (motion, point) grid.
  // `rows` (may be null: the identity) maps tile positions to rows k * N + i; `row_bound` (null
  // unless the network takes the bound) holds each position's b in metres.
  void runTile(Scratch& s, int64_t row_begin, int64_t row_end, int64_t num_points, const RowMatrix& x_norm,
               const RowMatrix& motion_terms, float* all, std::vector<std::atomic<uint64_t>>& best,
               const int64_t* rows_index, const float* row_bound) {
    const int pi = point_inputs;
    const float b_offset = row_bound ? net.input_offset[3] : 0.0f, b_scale = row_bound ? net.input_scale[3] : 0.0f;
    const bool base = row_bound && net.bound_input->base;
    const int w = net.width;
    const int rows = static_cast<int>(row_end - row_begin);
    if (s.h.rows() != tile_rows || s.h.cols() != w) {  // first use on this thread only
      s.h.setZero(tile_rows, w);
      s.a.setZero(tile_rows, w);
      s.out.setZero(tile_rows);
      if (gemm) {
        // The oneDNN GEMM always runs on full tiles (one primitive); rows past a partial tile's
        // end hold stale finite values whose results are never read.
        if (gemm->bf16()) s.h_bf16.assign(static_cast<size_t>(tile_rows) * w, 0);
        s.gemm = gemm->makeContext(gemm->bf16() ? static_cast<void*>(s.h_bf16.data()) : s.h.data(), s.a.data());
        // The small GEMM reads and writes the first kSmallRows rows of the same buffers.
        if (gemm_small)
          s.gemm_small = gemm_small->makeContext(gemm->bf16() ? static_cast<void*>(s.h_bf16.data()) : s.h.data(), s.a.data());
      }
    }
    uint16_t* h_bf16 = gemm && gemm->bf16() ? s.h_bf16.data() : nullptr;
    // Input layer: h = W_in,x x + (W_in,q q + b_in).
    for (int r = 0; r < rows; ++r) {
      const int64_t row = rows_index ? rows_index[row_begin + r] : row_begin + r;
      const int64_t k = row / num_points, i = row % num_points;
      const float x0 = x_norm(i, 0), x1 = x_norm(i, 1), x2 = x_norm(i, 2);
      const float* c = &motion_terms(k, 0);
      const float *w0 = &point_weights(0, 0), *w1 = &point_weights(1, 0), *w2 = &point_weights(2, 0);
      float* h = &s.h(r, 0);
      if (row_bound) {
        const float bn = (row_bound[row_begin + r] - b_offset) * b_scale;
        const float* w3 = &point_weights(3, 0);
        for (int j = 0; j < w; ++j) h[j] = c[j] + x0 * w0[j] + x1 * w1[j] + x2 * w2[j] + bn * w3[j];
      } else {
        for (int j = 0; j < w; ++j) h[j] = c[j] + x0 * w0[j] + x1 * w1[j] + x2 * w2[j];
      }
      if (h_bf16) {
        uint16_t* hb = h_bf16 + static_cast<int64_t>(r) * w;
        for (int j = 0; j < w; ++j) hb[j] = toBf16(h[j]);
      }
    }
    for (int b = 0; b < net.blocks; ++b) {
      if (gemm) {
        if (gemm_small && rows <= kSmallRows) gemm_small->multiply(*s.gemm_small, b);
        else gemm->multiply(*s.gemm, b);
      } else {
        Eigen::Map<RowMatrix> h(s.h.data(), rows, w), a(s.a.data(), rows, w);
        a.noalias() = h * block_hidden_t[b];
      }
      const float* sc = scale_all.data() + static_cast<int64_t>(b) * w;
      const float *w0 = &point_weights(pi * (b + 1), 0), *w1 = &point_weights(pi * (b + 1) + 1, 0),
                  *w2 = &point_weights(pi * (b + 1) + 2, 0);
      const float* w3 = row_bound ? &point_weights(pi * (b + 1) + 3, 0) : nullptr;
      for (int r = 0; r < rows; ++r) {
        const int64_t row = rows_index ? rows_index[row_begin + r] : row_begin + r;
        const int64_t k = row / num_points, i = row % num_points;
        const float x0 = x_norm(i, 0), x1 = x_norm(i, 1), x2 = x_norm(i, 2);
        const float* c = &motion_terms(k, (b + 1) * w);
        const float* a = &s.a(r, 0);
        float* h = &s.h(r, 0);
        if (w3) {
          const float bn = (row_bound[row_begin + r] - b_offset) * b_scale;
          for (int j = 0; j < w; ++j) {
            const float pre = a[j] + c[j] + x0 * w0[j] + x1 * w1[j] + x2 * w2[j] + bn * w3[j];
            h[j] += sc[j] * std::max(pre, 0.0f);
          }
        } else {
          for (int j = 0; j < w; ++j) {
            const float pre = a[j] + c[j] + x0 * w0[j] + x1 * w1[j] + x2 * w2[j];
            h[j] += sc[j] * std::max(pre, 0.0f);
          }
        }
        if (h_bf16 && b + 1 < net.blocks) {
          uint16_t* hb = h_bf16 + static_cast<int64_t>(r) * w;
          for (int j = 0; j < w; ++j) hb[j] = toBf16(h[j]);
        }
      }
    }
    Eigen::Map<RowMatrix> h(s.h.data(), rows, w);
    s.out.head(rows).noalias() = h * output_weight;
    const float out_scale = net.output_scale;
    int64_t segment_motion = -1;
    uint64_t segment_best = std::numeric_limits<uint64_t>::max();
    for (int r = 0; r < rows; ++r) {
      const int64_t row = rows_index ? rows_index[row_begin + r] : row_begin + r;
      const int64_t k = row / num_points, i = row % num_points;
      const float d = (s.out[r] + output_bias) * out_scale + (base ? row_bound[row_begin + r] : 0.0f);
      if (all) all[row] = d;
      if (k != segment_motion) {
        if (segment_motion >= 0) atomicMin(best[segment_motion], segment_best);
        segment_motion = k;
        segment_best = std::numeric_limits<uint64_t>::max();
      }
      const uint64_t key = (static_cast<uint64_t>(orderedBits(d)) << 32) | static_cast<uint32_t>(i);
      segment_best = std::min(segment_best, key);
    }
    if (segment_motion >= 0) atomicMin(best[segment_motion], segment_best);
  }
};

CpuEvaluator::CpuEvaluator(Network net, Precision precision, int threads) {
  net.validate();
  if (threads < 0) throw std::invalid_argument("CpuEvaluator: threads must be >= 0 (0: all cores), got " + std::to_string(threads));
  if (precision == Precision::Bf16 && !bf16Supported()) {
    throw std::invalid_argument("CpuEvaluator: bf16 needs a CPU with AVX512_BF16, and this one has none; use Fp32");
  }
  impl_ = std::make_unique<Impl>(std::move(net), precision, threads);
}

// EvaluateOptions::settle_below: per motion (motions in parallel), its cells nearest first
// (SweptBound::cellsByDistance), each cell's points culled as in the batch path, and the network
// run on every kSmallRows kept pairs as they come, until a prediction at or below settle_below.
// A motion in collision usually has such a point in its first cells, so most of its bound tests
// and network work is never done; a motion that stays above runs its every kept pair, as before.
EvaluateResult CpuEvaluator::Impl::evaluateSettling(const PointCloud& points, const RowMatrix& x_norm,
                                                    const RowMatrix& motion_terms, const EvaluateOptions& options) {
  const int64_t num_points = points.rows(), num_motions = motion_terms.rows();
  const CloudIndex& index = *options.cloud_index;
  if (!index.describes(points))
    throw std::invalid_argument("CpuEvaluator::evaluate: EvaluateOptions::cloud_index was not built from these points (" +
                                std::to_string(index.points()) + " indexed, " + std::to_string(num_points) + " given)");
  const bool bound_input = net.bound_input.has_value();
  const float clamp = bound_input ? static_cast<float>(net.bound_input->clamp) : 0.0f;
  const float cap = options.cap, settle = options.settle_below;
  std::vector<std::atomic<uint64_t>> best(static_cast<size_t>(num_motions));
  for (auto& b : best) b.store(std::numeric_limits<uint64_t>::max(), std::memory_order_relaxed);
  std::atomic<int64_t> pairs{0};
  std::vector<double> cull_seconds(static_cast<size_t>(num_motions), 0.0);
  std::vector<char> no_bound(static_cast<size_t>(num_motions), 0);
  arena.execute([&] {
    tbb::parallel_for(int64_t{0}, num_motions, [&](int64_t k) {
      const SweptBoundMotion& bound = (*options.bounds)[k];
      if (bound_input && bound.empty()) {  // a bound-input network cannot run without its bound
        no_bound[k] = 1;
        return;
      }
      Scratch& s = scratch.local();
      std::vector<std::pair<float, int>> cells;
      std::vector<int32_t> kept;
      std::vector<float> values;
      std::vector<int64_t> rows;
      std::vector<float> row_bound;
      const auto t0 = std::chrono::steady_clock::now();
      SweptBound::cellsByDistance(bound, index, cap, cells);
      double network = 0;
      // Runs the network on the kept pairs; true once the motion is settled.
      const auto flush = [&] {
        const auto t = std::chrono::steady_clock::now();
        for (size_t j0 = 0; j0 < kept.size(); j0 += kSmallRows) {
          const size_t j1 = std::min(kept.size(), j0 + kSmallRows);
          rows.clear();
          row_bound.clear();
          for (size_t j = j0; j < j1; ++j) {
            rows.push_back(k * num_points + kept[j]);
            if (bound_input) row_bound.push_back(std::min(values[j], clamp));
          }
          runTile(s, 0, static_cast<int64_t>(rows.size()), num_points, x_norm, motion_terms, nullptr, best, rows.data(),
                  bound_input ? row_bound.data() : nullptr);
          pairs += static_cast<int64_t>(rows.size());
        }
        kept.clear();
        values.clear();
        network += std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
        return fromOrderedBits(static_cast<uint32_t>(best[k].load(std::memory_order_relaxed) >> 32)) <= settle;
      };
      // The first batches are small (a motion in collision is usually settled by its nearest
      // points), then they grow to the small GEMM's rows.
      bool settled = false;
      size_t batch = 8;
      for (const auto& [lower, c] : cells) {
        // A bound prepared on demand is refined where this cell's points reach, just before they are
        // queried: a motion settled by its first cells never pays for the rest.
        SweptBound::refineCells(bound, index, c, c + 1);
        SweptBound::cullCells(bound, points, index, c, c + 1, cap, kept, bound_input ? &values : nullptr, cap);
        if (kept.size() < batch) continue;
        if ((settled = flush())) break;
        batch = std::min<size_t>(2 * batch, kSmallRows);
      }
      if (!settled && !kept.empty()) flush();
      cull_seconds[k] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() - network;
    });
  });
  EvaluateResult result;
  result.network_pairs = pairs.load();
  for (double c : cull_seconds) result.cull_seconds += c;
  result.motions.resize(static_cast<size_t>(num_motions));
  for (int64_t k = 0; k < num_motions; ++k)
    result.motions[k] = decodeBest(best[k].load(std::memory_order_relaxed), cap, no_bound[k]);
  return result;
}

CpuEvaluator::~CpuEvaluator() = default;

const Network& CpuEvaluator::network() const { return impl_->net; }

std::string CpuEvaluator::name() const {
  return std::string("cpu ") + (impl_->precision == Precision::Bf16 ? "bf16" : "fp32") + " (" +
         std::to_string(impl_->threads) + (impl_->threads == 1 ? " thread)" : " threads)");
}

EvaluateResult CpuEvaluator::evaluate(const PointCloud& points, const MotionBatch& motions,
                                      const EvaluateOptions& options) {
  Impl& m = *impl_;
  const Network& net = m.net;
  const int nq = 2 * net.dof;
  if (points.rows() == 0) throw std::invalid_argument("CpuEvaluator::evaluate: expected at least one point, got an empty cloud");
  if (motions.rows() == 0) throw std::invalid_argument("CpuEvaluator::evaluate: expected at least one motion, got an empty batch");
  if (motions.cols() != nq) {
    throw std::invalid_argument("CpuEvaluator::evaluate: expected motion rows of " + std::to_string(nq) +
                                " values (q0[" + std::to_string(net.dof) + "], q1[" + std::to_string(net.dof) +
                                "]), got " + std::to_string(motions.cols()));
  }
  if (points.rows() > std::numeric_limits<int32_t>::max()) {
    throw std::invalid_argument("CpuEvaluator::evaluate: at most 2^31-1 points per call, got " + std::to_string(points.rows()));
  }
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (!points.row(i).allFinite()) throw std::invalid_argument(describeRow("CpuEvaluator::evaluate: point", i, &points(i, 0), 3));
  }
  for (Eigen::Index k = 0; k < motions.rows(); ++k) {
    if (!motions.row(k).allFinite()) throw std::invalid_argument(describeRow("CpuEvaluator::evaluate: motion", k, &motions(k, 0), nq));
  }

  const int64_t num_points = points.rows(), num_motions = motions.rows();
  RowMatrix x_norm = (points.rowwise() - net.input_offset.head(3).transpose()).array().rowwise() *
                     net.input_scale.head(3).transpose().array();
  const RowMatrix q_norm = (motions.rowwise() - net.input_offset.tail(nq).transpose()).array().rowwise() *
                           net.input_scale.tail(nq).transpose().array();
  RowMatrix motion_terms = q_norm * m.motion_weights_t;
  motion_terms.rowwise() += m.motion_bias;

  EvaluateResult result;
  const bool bound_input = net.bound_input.has_value();
  const bool culling = SweptBound::checkCulling(options, num_motions, "CpuEvaluator::evaluate", bound_input);
  if (options.all_distances) result.all.assign(static_cast<size_t>(num_points * num_motions), culling ? options.cap : 0.0f);
  if (std::isnan(options.settle_below))
    throw std::invalid_argument("CpuEvaluator::evaluate: expected a settle_below that is a number (-infinity: off), got NaN");
  if (culling && options.cloud_index && !options.all_distances &&
      options.settle_below > -std::numeric_limits<float>::infinity())
    return m.evaluateSettling(points, x_norm, motion_terms, options);
  std::vector<int64_t> surviving;
  std::vector<float> surviving_bound;  // b of each surviving pair (bound-input networks)
  std::vector<char> no_bound;          // per motion: a bound-input network without its bound
  if (culling || bound_input) {
    // The surviving pairs, compacted: with culling those whose bound is below the cap; for a
    // bound-input network also each one's b = min(LB, clamp), from the same query (up to the cap
    // when culling: lowerBound is exact below its argument, so a kept pair's value is its LB; else
    // up to the clamp). Tasks of (motion, block of points), so that a single-motion call uses
    // every core too.
    const auto t0 = std::chrono::steady_clock::now();
    const float clamp = bound_input ? static_cast<float>(net.bound_input->clamp) : 0.0f;
    const float cap = culling ? options.cap : std::numeric_limits<float>::infinity();
    const float query_cap = culling ? cap : clamp;
    constexpr int64_t kBlock = 512;
    const int64_t blocks = (num_points + kBlock - 1) / kBlock;
    std::vector<std::vector<int32_t>> kept(static_cast<size_t>(num_motions * blocks));
    std::vector<std::vector<float>> kept_bound(bound_input ? kept.size() : 0);
    no_bound.assign(static_cast<size_t>(num_motions), 0);
    if (bound_input)
      for (int64_t k = 0; k < num_motions; ++k) no_bound[k] = (*options.bounds)[k].empty();
    // With the cloud's index the tasks are (motion, block of cells) instead: a cell's ball settles
    // once which nodes of the bound its points can reach (SweptBound::cullCells, the same answers);
    // each motion's kept points are then put in ascending order, as without the index.
    const CloudIndex* index = culling ? options.cloud_index : nullptr;
    if (index && !index->describes(points))
      throw std::invalid_argument("CpuEvaluator::evaluate: EvaluateOptions::cloud_index was not built from these points (" +
                                  std::to_string(index->points()) + " indexed, " + std::to_string(num_points) + " given)");
    // Bounds prepared on demand are refined in full before the tasks below share them.
    m.arena.execute([&] {
      tbb::parallel_for(int64_t{0}, num_motions, [&](int64_t k) { SweptBound::complete((*options.bounds)[k], index); });
    });
    if (index) {
      constexpr int kCellBlock = 64;
      const int64_t cell_blocks = (index->cells() + kCellBlock - 1) / kCellBlock;
      std::vector<std::vector<int32_t>> cell_kept(static_cast<size_t>(num_motions * cell_blocks));
      std::vector<std::vector<float>> cell_bound(bound_input ? cell_kept.size() : 0);
      m.arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<int64_t>(0, num_motions * cell_blocks, 1), [&](const tbb::blocked_range<int64_t>& range) {
          for (int64_t task = range.begin(); task < range.end(); ++task) {
            const int64_t k = task / cell_blocks;
            if (no_bound[k]) continue;
            const int c0 = static_cast<int>((task % cell_blocks) * kCellBlock);
            const int c1 = std::min(index->cells(), c0 + kCellBlock);
            SweptBound::cullCells((*options.bounds)[k], points, *index, c0, c1, cap, cell_kept[task],
                                  bound_input ? &cell_bound[task] : nullptr, query_cap);
          }
        });
        // Per motion, into the first block of points of `kept` (the merge below reads them in
        // task order): its cell blocks' points in ascending order.
        tbb::parallel_for(int64_t{0}, num_motions, [&](int64_t k) {
          std::vector<std::pair<int32_t, float>> all;
          for (int64_t b = 0; b < cell_blocks; ++b) {
            const size_t task = static_cast<size_t>(k * cell_blocks + b);
            for (size_t j = 0; j < cell_kept[task].size(); ++j)
              all.emplace_back(cell_kept[task][j], bound_input ? std::min(cell_bound[task][j], clamp) : 0.0f);
          }
          std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
          const size_t out = static_cast<size_t>(k * blocks);
          for (const auto& [i, v] : all) {
            kept[out].push_back(i);
            if (bound_input) kept_bound[out].push_back(v);
          }
        });
      });
    } else {
      m.arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<int64_t>(0, num_motions * blocks, 1), [&](const tbb::blocked_range<int64_t>& range) {
          for (int64_t task = range.begin(); task < range.end(); ++task) {
            const int64_t k = task / blocks, i0 = (task % blocks) * kBlock, i1 = std::min(num_points, i0 + kBlock);
            if (no_bound[k]) continue;
            const SweptBoundMotion& bound = (*options.bounds)[k];
            for (int64_t i = i0; i < i1; ++i) {
              if (!bound_input) {
                if (!SweptBound::beyond(bound, &points(i, 0), cap)) kept[task].push_back(static_cast<int32_t>(i));
                continue;
              }
              const float v = SweptBound::lowerBound(bound, &points(i, 0), query_cap);
              if (v >= cap) continue;
              kept[task].push_back(static_cast<int32_t>(i));
              kept_bound[task].push_back(std::min(v, clamp));
            }
          }
        });
      });
    }
    size_t total = 0;
    for (const auto& v : kept) total += v.size();
    surviving.reserve(total);
    surviving_bound.reserve(bound_input ? total : 0);
    for (int64_t task = 0; task < num_motions * blocks; ++task) {
      for (int32_t i : kept[task]) surviving.push_back((task / blocks) * num_points + i);
      if (bound_input) surviving_bound.insert(surviving_bound.end(), kept_bound[task].begin(), kept_bound[task].end());
    }
    if (options.all_distances)
      for (int64_t k = 0; k < num_motions; ++k)
        if (no_bound[k])
          std::fill_n(result.all.begin() + k * num_points, num_points, -std::numeric_limits<float>::infinity());
    result.cull_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  std::vector<std::atomic<uint64_t>> best(static_cast<size_t>(num_motions));
  for (auto& b : best) b.store(std::numeric_limits<uint64_t>::max(), std::memory_order_relaxed);

  const bool listed = culling || bound_input;
  const int64_t total_rows = listed ? static_cast<int64_t>(surviving.size()) : num_points * num_motions;
  const int64_t* rows_index = listed ? surviving.data() : nullptr;
  const float* row_bound = bound_input ? surviving_bound.data() : nullptr;
  result.network_pairs = total_rows;
  const int64_t tiles = (total_rows + m.tile_rows - 1) / m.tile_rows;
  float* all = options.all_distances ? result.all.data() : nullptr;
  m.arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<int64_t>(0, tiles, 1), [&](const tbb::blocked_range<int64_t>& range) {
      Impl::Scratch& s = m.scratch.local();
      for (int64_t t = range.begin(); t < range.end(); ++t) {
        const int64_t begin = t * m.tile_rows;
        m.runTile(s, begin, std::min(begin + m.tile_rows, total_rows), num_points, x_norm, motion_terms, all, best,
                  rows_index, row_bound);
      }
    });
  });

  result.motions.resize(static_cast<size_t>(num_motions));
  for (int64_t k = 0; k < num_motions; ++k)
    result.motions[k] = decodeBest(best[k].load(std::memory_order_relaxed),
                                   culling ? options.cap : std::numeric_limits<float>::infinity(),
                                   !no_bound.empty() && no_bound[k]);
  return result;
}

}  // namespace swept
