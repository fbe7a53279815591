# Vision: per-env cameras over the scene's shapes with Embree rays; the only Embree user.
find_package(embree 3 REQUIRED)
add_library(ige_vision vision.cpp embree_scenes.cpp embree_shapes.cpp ray_cast.cpp id_colours.cpp)
target_include_directories(ige_vision PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_vision PUBLIC ige_engine PRIVATE embree)
ige_setup_target(ige_vision)
