// bench_main.cpp: prints the transformer_fwd_bwd figure (median ms), for measuring beside the
// PyTorch peer in the same session. Usage: nn_layers_bench [seconds] [gelu]
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "autodiff/thread_pool.h"
#include "nn/bench_layers.h"

int main(int argc, char** argv) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 2.0;
  pony::TransformerBenchConfig c;
  if (argc > 2 && std::strcmp(argv[2], "gelu") == 0) c.activation = pony::Activation::kGelu;
  const double ms = pony::transformer_fwd_bwd_ms(seconds, c);
  std::printf("transformer_fwd_bwd (%s, %d threads): %.3f ms\n", pony::activation_name(c.activation),
              pony::ThreadPool::global().size(), ms);
  return 0;
}
