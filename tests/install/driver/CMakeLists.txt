# A robot driver's side of the contract, outside phomo: the installed message types
# (phomo::lcmtypes) over the system's LCM, nothing else of phomo.
cmake_minimum_required(VERSION 3.20)
project(phomo_driver LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(phomo 0.4 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
add_executable(driver main.cpp)
target_link_libraries(driver PRIVATE phomo::lcmtypes PkgConfig::LCM)
