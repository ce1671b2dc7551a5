# A project outside phomo that needs only its core: find_package(phomo) against an installed
# prefix (CMAKE_PREFIX_PATH), no GTest, MuJoCo, LCM or OpenCV.
cmake_minimum_required(VERSION 3.20)
project(phomo_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(phomo 0.4 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE phomo::core)
