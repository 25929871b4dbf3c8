# core/train: what `pony train` runs on: FrameBatch stacking, the run directory (config, log,
# checkpoints with checksummed sidecars, plots, vis), the generic phase driver, and the
# assembled Ponymation model as the driver's StepModel (ponymation_step.h; stage 2's VAE
# model on cached inputs in stage2_model.h). Float only.
pony_core_add_library(train
  SOURCES stack_clips.cpp run_dir.cpp checkpoints.cpp loss_plot.cpp image_grid.cpp phase_driver.cpp ponymation_step.cpp predict_frames.cpp stage2_model.cpp step_bench.cpp communicator.cpp
  DEPS pony_model pony_data pony_config pony_nn pony_eval
  PUBLIC_LIBS opencv_core opencv_imgproc nlohmann_json::nlohmann_json)
# MPI is private to the library: only communicator_mpi.cpp includes <mpi.h>.
if(PONY_HAVE_MPI)
  target_sources(pony_train PRIVATE communicator_mpi.cpp)
  target_compile_definitions(pony_train PRIVATE PONY_HAVE_MPI)
  target_link_libraries(pony_train PRIVATE MPI::MPI_CXX)
endif()
