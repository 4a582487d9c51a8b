# The C and C++ clients of lumped, built against an installed library:
#
#   scripts/install.sh /opt/lumped
#   cmake -S c_examples -B build -DCMAKE_PREFIX_PATH=/opt/lumped
#   cmake --build build
#
# The library is found through the CMake package scripts/install.sh writes
# (PREFIX/lib/cmake/lumped/lumpedConfig.cmake: the imported target lumped::lumped).
cmake_minimum_required(VERSION 3.16)
project(lumped_examples C CXX)

set(CMAKE_C_STANDARD 99)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(lumped REQUIRED CONFIG)

if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  add_compile_options(-Wall -Wextra -Werror)
endif()

add_executable(track_sequence track_sequence.c)
target_link_libraries(track_sequence PRIVATE lumped::lumped m)

add_executable(track_sequence_cpp track_sequence.cpp)
target_link_libraries(track_sequence_cpp PRIVATE lumped::lumped)

find_package(Threads REQUIRED)
add_executable(control_loop control_loop.cpp)
target_link_libraries(control_loop PRIVATE lumped::lumped Threads::Threads)

# The ViSP client and the OpenCV pipeline, where those libraries are installed
# (Debian: libvisp-dev, libopencv-dev).
find_package(VISP QUIET)
if(VISP_FOUND)
  add_executable(visp_tracker visp_tracker.cpp)
  target_include_directories(visp_tracker PRIVATE ${VISP_INCLUDE_DIRS})
  target_link_libraries(visp_tracker PRIVATE lumped::lumped ${VISP_LIBRARIES})
endif()
find_package(OpenCV QUIET COMPONENTS core imgproc imgcodecs)
if(OpenCV_FOUND)
  add_executable(opencv_pipeline opencv_pipeline.cpp)
  target_link_libraries(opencv_pipeline PRIVATE lumped::lumped ${OpenCV_LIBS})
endif()
