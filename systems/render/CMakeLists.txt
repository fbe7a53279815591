# ige_render: offscreen frames with OSMesa (Mesa's off-screen OpenGL, llvmpipe), PNG files with
# libpng, the HUD's text with FreeType (Debian's DejaVu fonts), videos with libavcodec /
# libavformat / libswscale (MP4, H.264) and giflib (GIF). The only user of each in the tree.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavcodec libavformat libavutil libswscale)
find_package(PNG REQUIRED)
find_package(Freetype REQUIRED)
find_package(GIF REQUIRED)

add_library(ige_render view.cpp renderer.cpp png_writer.cpp hud.cpp video.cpp)
target_include_directories(ige_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_render PUBLIC ige_engine PRIVATE PkgConfig::OSMESA PkgConfig::LIBAV PNG::PNG
                      Freetype::Freetype GIF::GIF Eigen3::Eigen)
ige_setup_target(ige_render)
