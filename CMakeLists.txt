cmake_minimum_required(VERSION 3.20)
project(phomo VERSION 0.4.0 LANGUAGES CXX C)
add_compile_definitions(PHOMO_VERSION="${PROJECT_VERSION}")

include(GNUInstallDirs)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(PHOMO_WERROR "Treat warnings as errors" OFF)
# The target CPU. The default, x86-64-v2 (SSE4.2, POPCNT: every x86-64 CPU since 2009), runs
# on any robot PC; its hot kernels (PHOMO_HOT in simd.hpp) are also compiled for x86-64-v3
# (AVX2, FMA) and x86-64-v4 (AVX-512) and picked at load time by the CPU present, so the
# portable build loses nothing where the CPU is newer. "native" builds for the machine it is
# built on (the kernels compiled once for it); empty: the compiler's own default.
set(PHOMO_ARCH_BASELINE "x86-64-v2")
set(PHOMO_ARCH "${PHOMO_ARCH_BASELINE}" CACHE STRING "value for -march (empty: compiler default)")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# -Wno-psabi: simd.hpp's blocks are wider than the baseline's registers; they never cross a
# translation unit or the library's interface (static inline helpers), so the ABI note is moot.
add_compile_options(-Wall -Wextra -Wno-psabi)
if(PHOMO_WERROR)
  add_compile_options(-Werror)
endif()
if(PHOMO_ARCH)
  add_compile_options(-march=${PHOMO_ARCH} -mprefer-vector-width=512)
endif()
if(PHOMO_ARCH STREQUAL PHOMO_ARCH_BASELINE AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_compile_definitions(PHOMO_DISPATCH=1)
endif()
# make fuzz: everything instrumented for libFuzzer (clang), the fuzz target added below
option(PHOMO_FUZZ "Build the libFuzzer targets (clang only)" OFF)
if(PHOMO_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
# make test-sanitize: the C++ tests under AddressSanitizer and UndefinedBehaviorSanitizer
option(PHOMO_SANITIZE "Build with -fsanitize=address,undefined" OFF)
if(PHOMO_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
# Release flags: -O3 without -ffast-math, and no contraction of a * b + c into one FMA (GCC's
# default, which only the x86-64-v3 and -v4 kernels could do): every instruction set rounds the
# same operations the same way, so a log recorded on the robot's CPU replays bit for bit on
# another (tests/tools/test_portable.py, under emulated CPUs).
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
add_compile_options(-ffp-contract=off)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs imgproc videoio calib3d)
find_package(GTest REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 2.1 CONFIG REQUIRED)  # every binary's command line (firmware/app/cli.hpp)

# Pure computation: no I/O, no clocks, no allocation after init.
add_library(phomo_core STATIC
  firmware/core/camera.cpp
  firmware/core/weights.cpp
  firmware/core/moments.cpp
  firmware/core/interaction.cpp
  firmware/core/pose.cpp
  firmware/core/features.cpp
  firmware/core/control.cpp
  firmware/core/moment_features.cpp
  firmware/core/luminance.cpp
  firmware/core/homography.cpp
  firmware/core/patch.cpp
  firmware/core/remap.cpp
  firmware/core/plane_estimate.cpp
  firmware/core/servo.cpp
  firmware/core/tune.cpp)
# Installed as phomo::core (include <phomo/servo.hpp>); in the build tree its headers are
# found by name ("servo.hpp") as the code has always included them.
target_include_directories(phomo_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/firmware/core>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(phomo_core PUBLIC Eigen3::Eigen)
set_target_properties(phomo_core PROPERTIES EXPORT_NAME core)
add_library(phomo::core ALIAS phomo_core)

# I/O at the edges, shared by the controller, the simulator and the tools: calibration and
# configuration files (yaml-cpp, tinyxml2), PNG (libpng), the event log, results written aside, the
# command line (CLI11). No OpenCV: the controller links only what it uses (docs/validation.md,
# footprint).
find_package(PNG REQUIRED)
find_package(tinyxml2 CONFIG REQUIRED)  # OpenCV calibration XML
add_library(phomo_io STATIC
  firmware/app/camera_file.cpp
  firmware/app/png_file.cpp
  firmware/app/event_log.cpp
  firmware/app/atomic_file.cpp
  firmware/app/config.cpp)
target_include_directories(phomo_io PUBLIC firmware/app)
target_link_libraries(phomo_io PUBLIC phomo_core yaml-cpp CLI11::CLI11 PNG::PNG tinyxml2::tinyxml2)
# Images in any format OpenCV reads (PNG through phomo_io's reader), for the offline tools
# and the simulator.
add_library(phomo_images STATIC firmware/app/image_file.cpp)
target_link_libraries(phomo_images PUBLIC phomo_io ${OpenCV_LIBS})
target_compile_definitions(phomo_images PUBLIC PHOMO_WITH_OPENCV)

# Counts heap allocations by replacing malloc for a whole executable (phomo-ctl, tests).
add_library(phomo_alloccount STATIC firmware/app/alloc_counter.cpp)
target_include_directories(phomo_alloccount PUBLIC firmware/app)
if(PHOMO_SANITIZE OR PHOMO_FUZZ)  # the sanitizers own malloc: no replacement, no counts
  target_compile_definitions(phomo_alloccount PRIVATE PHOMO_NO_MALLOC_HOOK)
endif()

add_executable(phomo-moments tools/phomo_moments.cpp)
target_link_libraries(phomo-moments PRIVATE phomo_images)
add_executable(phomo-tune tools/phomo_tune.cpp)
target_link_libraries(phomo-tune PRIVATE phomo_images)
add_executable(phomo-bench tools/phomo_bench.cpp)
target_link_libraries(phomo-bench PRIVATE phomo_images phomo_app)
# make bench-compare: phomo's alignment against ViSP's template trackers and OpenCV's ECC
# (tools/phomo_compare.cpp). A benchmark, never a dependency of the product: off by default.
option(PHOMO_COMPARE "Build phomo-compare (needs libvisp-dev: make setup-compare)" OFF)
if(PHOMO_COMPARE)
  find_package(VISP REQUIRED COMPONENTS visp_core visp_tt)
  find_package(OpenCV REQUIRED COMPONENTS video)
  add_executable(phomo-compare tools/phomo_compare.cpp)
  target_include_directories(phomo-compare PRIVATE firmware/app ${VISP_INCLUDE_DIRS})
  target_link_libraries(phomo-compare PRIVATE phomo_core ${VISP_LIBRARIES} ${OpenCV_LIBS} CLI11::CLI11)
endif()

# Message contracts: firmware/lcmtypes/*.lcm generated for C++ and Python into build/.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
find_program(LCM_GEN lcm-gen REQUIRED)
file(GLOB PHOMO_LCM_FILES ${CMAKE_SOURCE_DIR}/firmware/lcmtypes/*.lcm)
set(PHOMO_LCM_CPP ${CMAKE_BINARY_DIR}/lcmtypes)
set(PHOMO_LCM_PY ${CMAKE_BINARY_DIR}/python)
set(PHOMO_LCM_STAMP ${CMAKE_BINARY_DIR}/lcmtypes.stamp)
add_custom_command(
  OUTPUT ${PHOMO_LCM_STAMP}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${PHOMO_LCM_CPP} ${PHOMO_LCM_PY}
  COMMAND ${LCM_GEN} --cpp --cpp-hpath ${PHOMO_LCM_CPP} ${PHOMO_LCM_FILES}
  COMMAND ${LCM_GEN} --python --ppath ${PHOMO_LCM_PY} ${PHOMO_LCM_FILES}
  # the core under the package's name too (import phomo; phomo.moments): docs/tools.md
  COMMAND ${CMAKE_COMMAND} -DTAIL=${CMAKE_SOURCE_DIR}/firmware/python/phomo_init_tail.py
          -DINIT=${PHOMO_LCM_PY}/phomo/__init__.py -P ${CMAKE_SOURCE_DIR}/firmware/python/append_core_hook.cmake
  COMMAND ${CMAKE_COMMAND} -E touch ${PHOMO_LCM_STAMP}
  DEPENDS ${PHOMO_LCM_FILES} ${CMAKE_SOURCE_DIR}/firmware/python/phomo_init_tail.py
          ${CMAKE_SOURCE_DIR}/firmware/python/append_core_hook.cmake
  COMMENT "lcm-gen: C++ and Python message types")
add_custom_target(phomo_lcmgen DEPENDS ${PHOMO_LCM_STAMP})
add_library(phomo_lcmtypes INTERFACE)
add_dependencies(phomo_lcmtypes phomo_lcmgen)
target_include_directories(phomo_lcmtypes SYSTEM INTERFACE ${PHOMO_LCM_CPP})
target_link_libraries(phomo_lcmtypes INTERFACE PkgConfig::LCM)
# lcm-gen's decode leaves a local that GCC 12 flags as maybe-uninitialized (it is written
# before it is read); generated code is not ours to edit.
target_compile_options(phomo_lcmtypes INTERFACE -Wno-maybe-uninitialized)

# lcm-spy with phomo's types (make lcm-spy-types; not part of the default build): lcm-gen's
# Java classes compiled against Debian's lcm.jar into build/java/phomo_lcmtypes.jar.
find_program(PHOMO_JAVAC javac)
find_program(PHOMO_JAR jar)
set(PHOMO_LCM_JAR_DEP /usr/share/java/lcm.jar CACHE FILEPATH "lcm.jar (Debian: liblcm-java)")
if(PHOMO_JAVAC AND PHOMO_JAR)
  set(PHOMO_JAVA_DIR ${CMAKE_BINARY_DIR}/java)
  add_custom_command(
    OUTPUT ${PHOMO_JAVA_DIR}/phomo_lcmtypes.jar
    COMMAND ${CMAKE_SOURCE_DIR}/tools/lcm_java.sh ${LCM_GEN} ${PHOMO_LCM_JAR_DEP} ${PHOMO_JAVA_DIR} ${PHOMO_LCM_FILES}
    DEPENDS ${PHOMO_LCM_FILES} ${CMAKE_SOURCE_DIR}/tools/lcm_java.sh
    COMMENT "lcm-gen --java: phomo_lcmtypes.jar for lcm-spy")
  add_custom_target(phomo_lcm_java DEPENDS ${PHOMO_JAVA_DIR}/phomo_lcmtypes.jar)
endif()

# The controller process.
add_library(phomo_app STATIC firmware/app/controller.cpp firmware/app/acquirer.cpp)
target_include_directories(phomo_app PUBLIC firmware/app)
find_package(Threads REQUIRED)
target_link_libraries(phomo_app PUBLIC phomo_io phomo_lcmtypes Threads::Threads)
add_executable(phomo-latency tools/phomo_latency.cpp)
target_link_libraries(phomo-latency PRIVATE phomo_images phomo_lcmtypes)
# A camera (V4L2, GStreamer, a video file or an image directory) to PHOMO_IMAGE.
add_executable(phomo-camera tools/phomo_camera.cpp)
target_link_libraries(phomo-camera PRIVATE phomo_images phomo_lcmtypes)
add_executable(phomo-ctl firmware/app/phomo_ctl.cpp)
target_link_libraries(phomo-ctl PRIVATE phomo_app phomo_alloccount)
# the unit's text inside phomo-ctl (--print-systemd-unit: the unit for wherever it runs from)
file(READ ${CMAKE_SOURCE_DIR}/firmware/install/phomo-ctl.service.in PHOMO_UNIT_TEXT)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/firmware/install/phomo-ctl.service.in)
configure_file(firmware/install/systemd_unit.hpp.in ${CMAKE_BINARY_DIR}/generated/systemd_unit.hpp @ONLY)
target_include_directories(phomo-ctl PRIVATE ${CMAKE_BINARY_DIR}/generated)

# The plant: MuJoCo 2.2 (Debian's libmujoco-dev), offscreen through OSMesa.
add_library(phomo_sim STATIC sim/scene.cpp sim/textures.cpp sim/world.cpp sim/arm.cpp)
target_include_directories(phomo_sim PUBLIC sim)
target_link_libraries(phomo_sim PUBLIC phomo_images yaml-cpp mujoco OSMesa GL)
add_executable(phomo-sim sim/phomo_sim.cpp sim/bridge.cpp)
add_executable(phomo-study tools/phomo_study.cpp)
target_link_libraries(phomo-study PRIVATE phomo_sim phomo_io)
target_link_libraries(phomo-sim PRIVATE phomo_sim phomo_lcmtypes)

if(PHOMO_FUZZ)
  add_executable(fuzz_image tests/fuzz/fuzz_image.cpp)
  target_link_libraries(fuzz_image PRIVATE phomo_app)
  target_link_options(fuzz_image PRIVATE -fsanitize=fuzzer)
  add_executable(fuzz_log tests/fuzz/fuzz_log.cpp)
  target_link_libraries(fuzz_log PRIVATE phomo_images)
  target_link_options(fuzz_log PRIVATE -fsanitize=fuzzer)
endif()

# make install PREFIX=...: the tools, the core library with its headers, a CMake package
# (find_package(phomo) -> phomo::core, phomo::lcmtypes), a pkg-config file, the message
# definitions and generated C++ types, the simulator's assets and a systemd unit. Nothing
# installed names the build tree: phomo-sim finds its assets relative to its executable.
install(TARGETS phomo-ctl phomo-camera phomo-moments phomo-tune phomo-bench phomo-latency phomo-study phomo-sim
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS phomo_core EXPORT phomoTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
file(GLOB PHOMO_CORE_HEADERS ${CMAKE_SOURCE_DIR}/firmware/core/*.hpp)
install(FILES ${PHOMO_CORE_HEADERS} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/phomo)
# The message types for a driver that speaks to phomo-ctl: header-only over liblcm (the
# consumer links lcm itself: pkg-config lcm).
add_library(phomo_lcmtypes_installed INTERFACE)
set_target_properties(phomo_lcmtypes_installed PROPERTIES EXPORT_NAME lcmtypes)
target_include_directories(phomo_lcmtypes_installed INTERFACE
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/phomo/lcmtypes>)
install(TARGETS phomo_lcmtypes_installed EXPORT phomoTargets)
install(DIRECTORY ${PHOMO_LCM_CPP}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/phomo/lcmtypes FILES_MATCHING PATTERN "*.hpp")
install(FILES ${PHOMO_LCM_FILES} DESTINATION ${CMAKE_INSTALL_DATADIR}/phomo/lcmtypes)
install(EXPORT phomoTargets NAMESPACE phomo:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/phomo)
include(CMakePackageConfigHelpers)
configure_package_config_file(firmware/install/phomoConfig.cmake.in ${CMAKE_BINARY_DIR}/phomoConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/phomo)
write_basic_package_version_file(${CMAKE_BINARY_DIR}/phomoConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/phomoConfig.cmake ${CMAKE_BINARY_DIR}/phomoConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/phomo)
configure_file(firmware/install/phomo.pc.in ${CMAKE_BINARY_DIR}/phomo.pc @ONLY)
install(FILES ${CMAKE_BINARY_DIR}/phomo.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
# The unit names the prefix given at install time (cmake --install --prefix), not at configure.
install(CODE "
  set(PREFIX \"\${CMAKE_INSTALL_PREFIX}\")
  configure_file(${CMAKE_SOURCE_DIR}/firmware/install/phomo-ctl.service.in
    \"\$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/lib/systemd/system/phomo-ctl.service\" @ONLY)
  message(STATUS \"Installing: \$ENV{DESTDIR}\${CMAKE_INSTALL_PREFIX}/lib/systemd/system/phomo-ctl.service\")")
install(DIRECTORY ${CMAKE_BINARY_DIR}/assets/ DESTINATION ${CMAKE_INSTALL_DATADIR}/phomo/assets OPTIONAL)

enable_testing()
# The core from Python (firmware/python/phomo_core.cpp, pybind11): a module beside the LCM types
# in build/python (make build points the venv at it). A shared module needs position-independent
# code: the core (and the configuration reader) compiled again for it, so the static libraries
# the controller links stay as they are. pybind11 and the interpreter are the venv's (make passes
# them); without them the module is not built, and said so.
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET)
if(pybind11_FOUND)
  get_target_property(PHOMO_CORE_SOURCES phomo_core SOURCES)
  pybind11_add_module(phomo_core_py MODULE firmware/python/phomo_core.cpp ${PHOMO_CORE_SOURCES}
                      firmware/app/config.cpp firmware/app/atomic_file.cpp)
  set_target_properties(phomo_core_py PROPERTIES OUTPUT_NAME phomo_core LIBRARY_OUTPUT_DIRECTORY ${PHOMO_LCM_PY})
  target_include_directories(phomo_core_py PRIVATE firmware/core firmware/app)
  target_link_libraries(phomo_core_py PRIVATE Eigen3::Eigen yaml-cpp)
  # pybind11 links with LTO: the ABI note of the compile options above is emitted again at the link
  target_link_options(phomo_core_py PRIVATE -Wno-psabi)
  message(STATUS "phomo_core (Python): built with ${Python_EXECUTABLE}")
else()
  message(STATUS "phomo_core (Python): not built (no pybind11: make setup installs it into the venv)")
endif()

add_subdirectory(tests)
