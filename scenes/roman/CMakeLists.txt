# ige_scene_roman: the ROMAN lab (Panda, skills, gating env) on top of the physics system.
add_library(ige_scene_roman arm.cpp config.cpp controller.cpp geometry.cpp lab.cpp perception.cpp roman_env.cpp
                            skills.cpp systems.cpp task.cpp)
target_include_directories(ige_scene_roman PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_scene_roman PUBLIC ige_engine ige_components ige_scene_args ige_physics
                      Eigen3::Eigen)
target_compile_definitions(ige_scene_roman
                           PRIVATE IGE_PANDA_URDF="${PROJECT_SOURCE_DIR}/assets/panda/panda.urdf")
if(TARGET ige_vision)
  target_link_libraries(ige_scene_roman PUBLIC ige_vision)
  target_compile_definitions(ige_scene_roman PRIVATE IGE_ROMAN_VISION)
endif()
ige_setup_target(ige_scene_roman)
