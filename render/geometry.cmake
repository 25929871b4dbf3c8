# Sources of the geometry half of render/ (DMTet, skeleton, skinning, exporters), listed here so
# that they can grow without touching the rasterizer's build lines.
set(PONY_GEOMETRY_SOURCES "")
