# Flag parsing every scene shares.
add_library(ige_scene_args scene_args.cpp scene_flags.cpp)
target_include_directories(ige_scene_args PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_scene_args PUBLIC ige_engine ige_llm)
ige_setup_target(ige_scene_args)

ige_add_optional_subdirs(deepsea roman)

# ige_scenes: every scene, and the registry that makes one by name.
add_library(ige_scenes registry.cpp)
target_include_directories(ige_scenes PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_scenes PUBLIC ige_engine ige_scene_args)
foreach(scene deepsea roman)
  if(TARGET ige_scene_${scene})
    target_link_libraries(ige_scenes PUBLIC ige_scene_${scene})
    target_compile_definitions(ige_scenes PRIVATE IGE_HAVE_SCENE_${scene})
  endif()
endforeach()
ige_setup_target(ige_scenes)
