# Plain structs only: a header-only layer over engine/ types.
add_library(ige_components INTERFACE)
target_link_libraries(ige_components INTERFACE ige_engine)
