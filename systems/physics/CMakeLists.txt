# ige_physics: the only user of Bullet (multibody worlds) and urdfdom (the Panda's URDF).
find_package(PkgConfig REQUIRED)
pkg_check_modules(IGE_BULLET REQUIRED IMPORTED_TARGET bullet)
pkg_check_modules(IGE_URDFDOM REQUIRED IMPORTED_TARGET urdfdom)
add_library(ige_physics world.cpp kinematic.cpp step.cpp grasp.cpp contacts.cpp
                        physics_systems.cpp urdf.cpp)
target_include_directories(ige_physics PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_physics PUBLIC ige_engine ige_components
                      PRIVATE PkgConfig::IGE_BULLET PkgConfig::IGE_URDFDOM)
ige_setup_target(ige_physics)
