# Test support: a renderer that needs no OpenGL (exact homography of a textured plane).
add_library(phomo_testsupport STATIC support/plane_render.cpp)
target_include_directories(phomo_testsupport PUBLIC support)
target_link_libraries(phomo_testsupport PUBLIC phomo_core)

function(phomo_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE phomo_testsupport phomo_io GTest::gtest GTest::gtest_main)
  add_test(NAME ${name} COMMAND ${name})
endfunction()

phomo_test(test_moments core/test_moments.cpp)
phomo_test(test_interaction core/test_interaction.cpp)
phomo_test(test_allocation core/test_allocation.cpp)
# replaces malloc for the whole executable: only the allocation test links it
add_library(phomo_alloccount STATIC support/alloc_counter.cpp)
target_include_directories(phomo_alloccount PUBLIC support)
target_link_libraries(test_allocation PRIVATE phomo_alloccount)
phomo_test(test_render support/test_plane_render.cpp)
phomo_test(test_camera_file core/test_camera_file.cpp)
