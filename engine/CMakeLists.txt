add_library(ige_engine
  error.cpp component.cpp access.cpp table.cpp world.cpp executor.cpp schedule.cpp
  vecenv.cpp batch_env.cpp durable_file.cpp comm.cpp distributed_env.cpp shape_mesh.cpp
  camera.cpp)
target_include_directories(ige_engine PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_engine PUBLIC TBB::tbb Eigen3::Eigen Threads::Threads)
# MPI (optional): engine/comm.cpp talks to it; every other layer sees only ige::Comm.
if(IGE_MPI)
  target_link_libraries(ige_engine PRIVATE MPI::MPI_C)
  target_compile_definitions(ige_engine PRIVATE IGE_HAVE_MPI)
endif()
ige_setup_target(ige_engine)
