# Sources of the nn layers (linear, MLPs, embeddings, norms, convs, attention, transformer blocks,
# their fused ops and the transformer benchmark body), appended to PONY_NN_LAYER_SOURCES, which
# nn/CMakeLists.txt passes to pony_add_library(nn ...). Paths are relative to nn/.
list(APPEND PONY_NN_LAYER_SOURCES
  fused_linear.cpp fused_attention.cpp fused_harmonic.cpp fused_norm.cpp
  linear.cpp mlp.cpp embedding.cpp norm.cpp conv.cpp attention.cpp transformer.cpp
  vit.cpp vit_weights.cpp
  bench_layers.cpp)
