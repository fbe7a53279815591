# ige_render: offscreen frames with OSMesa (Mesa's off-screen OpenGL, llvmpipe) and PNG files with
# libpng. The only user of both in the tree.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
find_package(PNG REQUIRED)

add_library(ige_render camera.cpp renderer.cpp png_writer.cpp)
target_include_directories(ige_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_render PUBLIC ige_engine PRIVATE PkgConfig::OSMESA PNG::PNG Eigen3::Eigen)
ige_setup_target(ige_render)
