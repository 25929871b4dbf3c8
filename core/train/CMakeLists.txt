# core/train: what `pony train` runs on: FrameBatch stacking, the run directory (config, log,
# checkpoints with checksummed sidecars, plots, vis), the generic phase driver, and the
# assembled Ponymation model as the driver's StepModel (ponymation_step.h). Float only.
pony_core_add_library(train
  SOURCES stack_clips.cpp run_dir.cpp checkpoints.cpp loss_plot.cpp image_grid.cpp phase_driver.cpp ponymation_step.cpp predict_frames.cpp
  DEPS pony_model pony_data pony_config pony_nn pony_eval
  PUBLIC_LIBS opencv_core opencv_imgproc nlohmann_json::nlohmann_json)
