# tests/render_aa: antialias (analytic coverage, gradient signs, topology, determinism), the MSAA
# resampling ops, and the silhouette-fitting comparison of antialias with the SoftRas silhouette.
# The gradient checks of these ops run in the `gradcheck` test (render/cases/antialias_cases.cpp).
pony_add_gtest(test_render_aa SOURCES test_antialias.cpp test_downsample.cpp test_fit.cpp LIBS pony_render)
