// oneDNN matmuls for CpuEvaluator's blocks. oneDNN (Debian's libdnnl, what PyTorch's bf16 autocast
// uses on CPU) has the AVX512_BF16 GEMM kernels that Eigen lacks, and its fp32 kernels ran 1.4x
// Eigen 3.4's on one Zen 5 core (116 vs 84 GFLOP/s, 256x512x512, thread CPU time). We call it for
// the block GEMMs only, one tile per call, and keep threading in TBB.
//
// Threads: Debian's oneDNN uses OpenMP. Each TBB task runs a GEMM on its own thread, so the OpenMP
// team must be one thread (else 2 TBB workers x N OpenMP threads oversubscribe the cores). The
// primitive is created and executed with omp's nthreads-var set to 1 for the calling thread and
// restored afterwards (a per-thread setting: nothing else in the process is affected).
#include "dnnl_block_gemm.hpp"

#include <omp.h>

#include <unordered_map>

#include <oneapi/dnnl/dnnl.hpp>

namespace swept {
namespace {

class SingleOmpThread {
 public:
  SingleOmpThread() : saved_(omp_get_max_threads()) { omp_set_num_threads(1); }
  ~SingleOmpThread() { omp_set_num_threads(saved_); }
  SingleOmpThread(const SingleOmpThread&) = delete;
  SingleOmpThread& operator=(const SingleOmpThread&) = delete;

 private:
  int saved_;
};

}  // namespace

struct DnnlBlockGemm::Impl {
  dnnl::engine engine{dnnl::engine::kind::cpu, 0};
  dnnl::matmul::primitive_desc pd;
  dnnl::matmul matmul;
  std::vector<dnnl::memory> weights;  // per block, in the primitive's preferred bf16 layout
};

struct DnnlBlockGemm::Context {
  dnnl::stream stream;
  dnnl::memory src, dst, scratchpad;
  std::unordered_map<int, dnnl::memory> args;  // built once: no allocation per GEMM
};

DnnlBlockGemm::DnnlBlockGemm(const std::vector<RowMatrix>& weights_t, int tile_rows, bool bf16)
    : impl_(std::make_unique<Impl>()), bf16_(bf16) {
  if (weights_t.empty()) return;
  using tag = dnnl::memory::format_tag;
  using dt = dnnl::memory::data_type;
  const dnnl::memory::dim m = tile_rows, k = weights_t[0].rows(), n = weights_t[0].cols();
  SingleOmpThread single;
  const dt in_type = bf16 ? dt::bf16 : dt::f32;
  const dnnl::memory::desc src_md({m, k}, in_type, tag::ab);
  const dnnl::memory::desc weights_md({k, n}, in_type, tag::any);
  const dnnl::memory::desc dst_md({m, n}, dt::f32, tag::ab);
  // A user scratchpad per thread: Debian's oneDNN is built without DNNL_ENABLE_CONCURRENT_EXEC, so
  // the library's own scratchpad is global and concurrent executions of one primitive corrupt it
  // (seen: 24 mm errors with 2 threads, none with 1).
  dnnl::primitive_attr attr;
  attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
  impl_->pd = dnnl::matmul::primitive_desc(dnnl::matmul::desc(src_md, weights_md, dst_md), attr, impl_->engine);
  impl_->matmul = dnnl::matmul(impl_->pd);
  dnnl::stream stream(impl_->engine);
  for (const RowMatrix& w : weights_t) {
    // Reorder blocks the layout and, for bf16, converts (round to nearest even) in one step.
    dnnl::memory user({{k, n}, dt::f32, tag::ab}, impl_->engine, const_cast<float*>(w.data()));
    dnnl::memory packed(impl_->pd.weights_desc(), impl_->engine);
    dnnl::reorder(user, packed).execute(stream, user, packed);
    impl_->weights.push_back(packed);
  }
  stream.wait();
}

DnnlBlockGemm::~DnnlBlockGemm() = default;

std::unique_ptr<DnnlBlockGemm::Context, void (*)(DnnlBlockGemm::Context*)> DnnlBlockGemm::makeContext(void* src, float* dst) const {
  auto* c = new Context{dnnl::stream(impl_->engine), dnnl::memory(impl_->pd.src_desc(), impl_->engine, src),
                        dnnl::memory(impl_->pd.dst_desc(), impl_->engine, dst),
                        dnnl::memory(impl_->pd.scratchpad_desc(), impl_->engine), {}};
  c->args = {{DNNL_ARG_SRC, c->src}, {DNNL_ARG_WEIGHTS, impl_->weights[0]}, {DNNL_ARG_DST, c->dst},
             {DNNL_ARG_SCRATCHPAD, c->scratchpad}};
  return {c, [](Context* p) { delete p; }};
}

void DnnlBlockGemm::multiply(Context& c, int block) const {
  SingleOmpThread single;
  c.args.find(DNNL_ARG_WEIGHTS)->second = impl_->weights[block];
  impl_->matmul.execute(c.stream, c.args);
  c.stream.wait();
}

}  // namespace swept
