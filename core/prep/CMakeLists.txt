# core/prep: `pony prep`, real video + per-frame instance masks -> dataset sequences (REFERENCE 1.1
# preprocessing: overlap and low-motion filtering, smoothed square crops).
pony_core_add_library(prep
  SOURCES video_reader.cpp mask_reader.cpp tracks.cpp box_smoother.cpp motion_filter.cpp crop.cpp prep.cpp
  DEPS pony_data pony_features
  PUBLIC_LIBS opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio opencv_video)
