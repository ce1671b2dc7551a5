# Test support: a renderer that needs no OpenGL (exact homography of a textured plane).
add_library(phomo_testsupport STATIC support/plane_render.cpp support/patch_probe.cpp)
target_include_directories(phomo_testsupport PUBLIC support)
target_link_libraries(phomo_testsupport PUBLIC phomo_core)

function(phomo_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE phomo_testsupport phomo_images GTest::gtest GTest::gtest_main)
  add_test(NAME ${name} COMMAND ${name})
endfunction()

phomo_test(test_moments core/test_moments.cpp)
phomo_test(test_interaction core/test_interaction.cpp)
# The allocation tests replace malloc for the whole executable (only they and phomo-ctl
# link the counter); under the sanitizers, which own malloc, they cannot count and are not
# built: they run in every normal build (make test).
if(NOT PHOMO_SANITIZE)
  phomo_test(test_allocation core/test_allocation.cpp)
  target_link_libraries(test_allocation PRIVATE phomo_alloccount)
else()
  message(STATUS "sanitizer build: test_allocation and test_ctl_allocation run in the normal build only")
endif()
phomo_test(test_render support/test_plane_render.cpp)
phomo_test(test_camera_file core/test_camera_file.cpp)
phomo_test(test_undistort app/test_undistort.cpp)
phomo_test(test_png_file app/test_png_file.cpp)
target_link_libraries(test_undistort PRIVATE phomo_app)
phomo_test(test_pose core/test_pose.cpp)
phomo_test(test_features core/test_features.cpp)
phomo_test(test_servo core/test_servo.cpp)
phomo_test(test_luminance core/test_luminance.cpp)
phomo_test(test_tune core/test_tune.cpp)
phomo_test(test_control core/test_control.cpp)
phomo_test(test_homography core/test_homography.cpp)
phomo_test(test_patch core/test_patch.cpp)
phomo_test(test_atomic_file app/test_atomic_file.cpp)

# The same moment tests against a core built for the x86-64 baseline (SSE2, no AVX) and without
# the kernels for newer CPUs: proves the portable path of the kernel, which a CPU with AVX2 never
# runs in the default build (its dispatch picks the x86-64-v3 kernel).
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_library(phomo_core_portable STATIC
    ../firmware/core/camera.cpp ../firmware/core/weights.cpp ../firmware/core/moments.cpp
    ../firmware/core/interaction.cpp ../firmware/core/pose.cpp)
  target_include_directories(phomo_core_portable PUBLIC ../firmware/core)
  target_compile_options(phomo_core_portable PRIVATE -march=x86-64 -mtune=generic -Wno-psabi -UPHOMO_DISPATCH)
  target_link_libraries(phomo_core_portable PUBLIC Eigen3::Eigen)
  add_executable(test_moments_portable core/test_moments.cpp support/plane_render.cpp)
  target_include_directories(test_moments_portable PRIVATE support)
  target_link_libraries(test_moments_portable PRIVATE phomo_core_portable GTest::gtest GTest::gtest_main)
  add_test(NAME test_moments_portable COMMAND test_moments_portable)
endif()

add_executable(test_world sim/test_world.cpp)
target_link_libraries(test_world PRIVATE phomo_sim phomo_app GTest::gtest GTest::gtest_main)
add_test(NAME test_world COMMAND test_world)
add_executable(test_arm sim/test_arm.cpp)
target_link_libraries(test_arm PRIVATE phomo_sim GTest::gtest GTest::gtest_main)
add_test(NAME test_arm COMMAND test_arm)

add_executable(test_controller app/test_controller.cpp)
target_link_libraries(test_controller PRIVATE phomo_app GTest::gtest GTest::gtest_main)
add_test(NAME test_controller COMMAND test_controller)
add_executable(test_event_log app/test_event_log.cpp)
target_link_libraries(test_event_log PRIVATE phomo_io PkgConfig::LCM GTest::gtest GTest::gtest_main)
add_test(NAME test_event_log COMMAND test_event_log)
if(NOT PHOMO_SANITIZE)
  add_executable(test_ctl_allocation app/test_ctl_allocation.cpp)
  target_link_libraries(test_ctl_allocation PRIVATE phomo_app phomo_alloccount GTest::gtest GTest::gtest_main)
  add_test(NAME test_ctl_allocation COMMAND test_ctl_allocation)
endif()

# phomo-zeros (tools/phomo_zeros.cpp): the patch's wrong-zero search on the shipped scenes'
# textures, on the exact renderer of these tests; a study from the source tree (make
# study-zeros), built with the tests so that it does not rot, never installed.
add_executable(phomo-zeros ${CMAKE_SOURCE_DIR}/tools/phomo_zeros.cpp)
target_link_libraries(phomo-zeros PRIVATE phomo_testsupport phomo_sim phomo_app)
