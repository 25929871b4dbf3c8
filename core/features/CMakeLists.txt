# core/features: DINO ViT features of images and the PCA feat16 maps (pony features, pony prep).
pony_core_add_library(features
  SOURCES vit_features.cpp
  DEPS pony_nn pony_data
  PRIVATE_LIBS Eigen3::Eigen)
