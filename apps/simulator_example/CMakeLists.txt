# simulator_example: a separate CMake project that embeds the installed Ponymation library, the way
# a C++ simulator would. Build it against an install prefix:
#   cmake --install <ponymation-build> --prefix /tmp/pony
#   cmake -S apps/simulator_example -B /tmp/sim -DCMAKE_PREFIX_PATH=/tmp/pony && cmake --build /tmp/sim
# simulator_example links the float library, simulator_example_f64 its double twin.
cmake_minimum_required(VERSION 3.25)
project(simulator_example LANGUAGES CXX)

find_package(ponymation REQUIRED)

add_executable(simulator_example main.cpp)
target_link_libraries(simulator_example PRIVATE ponymation::ponymation)

add_executable(simulator_example_f64 main.cpp)
target_link_libraries(simulator_example_f64 PRIVATE ponymation::ponymation_f64)
