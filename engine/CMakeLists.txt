add_library(ige_engine
  error.cpp component.cpp access.cpp entity.cpp table.cpp world.cpp executor.cpp schedule.cpp
  vecenv.cpp batch_env.cpp durable_file.cpp)
target_include_directories(ige_engine PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ige_engine PUBLIC TBB::tbb Eigen3::Eigen Threads::Threads)
ige_setup_target(ige_engine)
