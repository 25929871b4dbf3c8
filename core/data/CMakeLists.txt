# core/data: the dataset format of DATA.md (feat16 codec, box files, ground truth, the feature
# oracle), the animal rig shared by the asset sources, and the training-data loader.
pony_core_add_library(data
  SOURCES dataset_format.cpp animal_rig.cpp progress.cpp dataset_scan.cpp frame_tensors.cpp clip_loader.cpp
  PUBLIC_LIBS opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json Threads::Threads)
